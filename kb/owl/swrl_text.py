"""SWRL rule files in the human-readable syntax, as KnowRob writes them.

A file is a sequence of statements, each ending with `.`:

    :- namespace('http://knowrob.org/kb/swrl_test#').
    :- defined(Adult/1).
    % a comment
    :- { label: 'Adult' }, Person(?p), hasAge(?p, ?a), greaterThan(?a, 17) -> Adult(?p).
    Person(?x) -> Human(?x).

Atoms are class atoms `C(?x)`, class-expression atoms `(Man or (p some C))(?x)`,
property atoms `p(?x, ?y)` and built-ins `greaterThan(?a, 17)`.  Each head atom
becomes one Prolog term text in exactly the format `tracekb.kb.owl.swrl` produces for
rules embedded in OWL files:

    rule("Label", triple(S, P, O), [Body...])

A directive `:- defined(Name/Arity, ...)` declares heads whose rules are their
completion (QUERY_LANGUAGE.md section 6): Arity 1 names a class (atoms `C(?x)`),
Arity 2 a property (atoms `p(?x, ?y)`).  Each becomes `defined(IRI, Arity)`.

Every name that is not a variable, literal or built-in is passed to
`resolve(name, namespace)`: bare names (`Person`) and prefixed names
(`dul:Person`) as written, quoted atoms (`'http://...#X'`) by their text, and
full IRIs `<http://...#X>` without the angle brackets.  A rule with a syntax
error, an unknown built-in or a name that does not resolve is skipped with a
warning; the rest of the file is still read.

`parse_rules` is the entry point; the tokenizer, the recursive-descent parser
(text to syntax tree) and the compiler (syntax tree to Prolog text) follow it.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Union

from tracekb.kb import prolog_text
from tracekb.kb.errors import QueryError

Resolve = Callable[[str, Union[str, None]], str]

RDF_TYPE = "http://www.w3.org/1999/02/22-rdf-syntax-ns#type"
OWL_THING = "http://www.w3.org/2002/07/owl#Thing"
XSD_BOOLEAN = "http://www.w3.org/2001/XMLSchema#boolean"

BUILTINS = frozenset({
    "equal", "notEqual", "lessThan", "lessThanOrEqual", "greaterThan", "greaterThanOrEqual",
    "add", "subtract", "multiply", "divide", "mod", "pow", "abs", "booleanNot",
    "stringConcat", "stringLength", "upperCase", "lowerCase", "contains", "startsWith",
    "endsWith", "makeOWLIndividual",
})
#: TraceKB's own built-ins, written bare: `worldState(?s, ?a)`, the world state of ?a's run
#: (QUERY_LANGUAGE.md section 6).
EXTENSIONS = frozenset({"worldState"})
BUILTIN_PREFIX = "swrlb:"


def parse_rules(text: str, resolve: Resolve) -> tuple[list[str], list[str]]:
    """The `rule(...)` texts of a SWRL rule file, and a warning per skipped rule or head."""
    texts: list[str] = []
    warnings: list[str] = []
    namespace: str | None = None
    position = 0
    for statement in _Parser(_tokenize(text)).statements():
        if isinstance(statement, _Broken):
            position += 1
            warnings.append(f"line {statement.line}: syntax error: {statement.message}; rule skipped")
            continue
        if statement.head is None:
            namespace = _directive(statement, namespace, resolve, texts, warnings)
            continue
        position += 1
        label = statement.label if statement.label is not None else f"rule {position}"
        texts += _compile_rule(statement, label, resolve, namespace, warnings)
    return texts, warnings


# --- tokens -------------------------------------------------------------------------------

_TOKEN = re.compile(r"""
      (?P<SPACE>\s+ | %[^\n]* | /\*.*?\*/)
    | (?P<IMPLIES>:-)
    | (?P<ARROW>->)
    | (?P<NUMBER>-?\d+(?:\.\d+)?(?:[eE][+-]?\d+)?)
    | (?P<VAR>\?[A-Za-z_]\w*(?:-\w+)*)
    | (?P<NAME>[A-Za-z_]\w*(?:-\w+)*(?::\w+(?:-\w+)*)?)
    | (?P<IRI><[^<>\s]*>)
    | (?P<QATOM>'(?:[^'\\\n]|\\.|'')*')
    | (?P<STRING>"(?:[^"\\\n]|\\.|"")*")
    | (?P<PUNCT>[(){},:./])
    | (?P<ERROR>.)
""", re.VERBOSE | re.DOTALL)

_UNESCAPE = {"n": "\n", "t": "\t", "r": "\r", "\\": "\\", "'": "'", '"': '"', "`": "`"}


@dataclass(frozen=True)
class _Token:
    kind: str  # NUMBER VAR NAME IRI QATOM STRING ERROR EOF, or the text of punctuation
    text: str
    line: int


def _tokenize(text: str) -> list[_Token]:
    """The tokens of a rule file, comments dropped, ending with an EOF token."""
    tokens: list[_Token] = []
    line = 1
    for match in _TOKEN.finditer(text):
        kind, value = match.lastgroup or "ERROR", match.group()
        if kind != "SPACE":
            if kind in ("IMPLIES", "ARROW", "PUNCT"):
                kind = value
            tokens.append(_Token(kind, value, line))
        line += value.count("\n")
    tokens.append(_Token("EOF", "end of file", line))
    return tokens


def _unquote(text: str) -> str:
    """The content of a quoted atom or string token, escapes resolved."""
    quote, body, out, i = text[0], text[1:-1], [], 0
    while i < len(body):
        char = body[i]
        if char == "\\" and i + 1 < len(body):
            out.append(_UNESCAPE.get(body[i + 1], body[i + 1]))
            i += 2
        elif char == quote and body[i:i + 2] == quote * 2:
            out.append(quote)
            i += 2
        else:
            out.append(char)
            i += 1
    return "".join(out)


# --- syntax tree --------------------------------------------------------------------------

@dataclass(frozen=True)
class _Var:
    name: str


@dataclass(frozen=True)
class _Name:
    text: str      # what resolve receives
    bare: bool     # written as a plain identifier (so it may name a built-in)


@dataclass(frozen=True)
class _Lit:
    value: bool | int | float | str


@dataclass(frozen=True)
class _Indicator:
    name: _Name    # Name/Arity, in a `defined` directive
    arity: int


_Arg = Union[_Var, _Name, _Lit, _Indicator]


@dataclass(frozen=True)
class _And:
    items: tuple[_Class, ...]


@dataclass(frozen=True)
class _Or:
    items: tuple[_Class, ...]


@dataclass(frozen=True)
class _Not:
    item: _Class


@dataclass(frozen=True)
class _Quantified:
    kind: str      # some | only
    prop: _Name
    filler: _Class


@dataclass(frozen=True)
class _Value:
    prop: _Name
    value: _Arg


@dataclass(frozen=True)
class _Cardinality:
    kind: str      # min | max | exactly
    count: int
    prop: _Name
    filler: _Class | None


_Class = Union[_Name, _And, _Or, _Not, _Quantified, _Value, _Cardinality]


@dataclass(frozen=True)
class _Predicate:
    name: _Name
    args: tuple[_Arg, ...]


@dataclass(frozen=True)
class _ClassAtom:
    expr: _Class
    arg: _Arg


_Atom = Union[_Predicate, _ClassAtom]


@dataclass
class _Statement:
    line: int
    label: str | None
    body: list[_Atom]
    head: list[_Atom] | None = None   # None: a directive such as namespace(...)


@dataclass(frozen=True)
class _Broken:
    line: int
    message: str


class _SyntaxError(Exception):
    def __init__(self, token: _Token, expected: str) -> None:
        super().__init__(f"expected {expected} but found {token.text!r}")
        self.token = token


# --- parser -------------------------------------------------------------------------------

_RESTRICTIONS = ("some", "only", "value", "min", "max", "exactly")
_KEYWORDS = frozenset(_RESTRICTIONS + ("and", "or", "not"))


@dataclass
class _Parser:
    """Recursive descent over the tokens; one statement at a time, recovering at `.`."""

    tokens: list[_Token]
    pos: int = field(default=0)

    def statements(self) -> Iterator[_Statement | _Broken]:
        """Each statement of the file, or a `_Broken` for one with a syntax error."""
        while self._peek().kind != "EOF":
            start = self.pos
            try:
                yield self._statement()
            except _SyntaxError as exc:
                yield _Broken(exc.token.line, str(exc))
                self._recover(start)

    def _recover(self, start: int) -> None:
        """Skips past the broken statement: to after its `.` or to the next `:-`."""
        while (token := self._peek()).kind != "EOF":
            if token.kind == ".":
                self.pos += 1
                return
            if token.kind == ":-" and self.pos > start:
                return
            self.pos += 1

    # statement := [':-'] ['{' label '}' [',']] [atoms] ['->' atoms] ('.' | EOF)
    def _statement(self) -> _Statement:
        line = self._peek().line
        self._accept(":-")
        label = self._label() if self._peek().kind == "{" else None
        body = [] if self._peek().kind == "->" else self._atoms()
        statement = _Statement(line, label, body)
        if self._accept("->"):
            statement.head = self._atoms()
        if not self._accept(".") and self._peek().kind != "EOF":
            raise _SyntaxError(self._peek(), "',', '->' or '.'")
        return statement

    def _label(self) -> str | None:
        self._expect("{", "'{'")
        label = None
        while True:
            key = self._expect("NAME", "a key such as label").text
            self._expect(":", "':'")
            value = self._text_value()
            if key == "label":
                label = value
            if not self._accept(","):
                break
        self._expect("}", "'}'")
        self._accept(",")
        return label

    def _text_value(self) -> str:
        token = self._peek()
        if token.kind in ("QATOM", "STRING"):
            self.pos += 1
            return _unquote(token.text)
        if token.kind == "NAME":
            self.pos += 1
            return token.text
        raise _SyntaxError(token, "a quoted label")

    def _atoms(self) -> list[_Atom]:
        atoms = [self._atom()]
        while self._accept(","):
            atoms.append(self._atom())
        return atoms

    # atom := '(' class ')' '(' arg ')' | name '(' arg {',' arg} ')'
    def _atom(self) -> _Atom:
        if self._accept("("):
            expr = self._class()
            self._expect(")", "')'")
            self._expect("(", "'(' before the atom's argument")
            arg = self._arg()
            self._expect(")", "')'")
            return _ClassAtom(expr, arg)
        name = self._name("an atom")
        self._expect("(", "'('")
        args = [self._arg()]
        while self._accept(","):
            args.append(self._arg())
        self._expect(")", "',' or ')'")
        return _Predicate(name, tuple(args))

    def _arg(self) -> _Arg:
        token = self._peek()
        if token.kind == "VAR":
            self.pos += 1
            return _Var(token.text[1:])
        if token.kind == "STRING":
            self.pos += 1
            return _Lit(_unquote(token.text))
        if token.kind == "NUMBER":
            self.pos += 1
            return _Lit(_number(token.text))
        if token.kind == "NAME" and token.text in ("true", "false"):
            self.pos += 1
            return _Lit(token.text == "true")
        name = self._name("an argument")
        if self._accept("/"):
            arity = self._expect("NUMBER", "an arity after '/'")
            if not arity.text.isdigit():
                raise _SyntaxError(arity, "a non-negative integer arity")
            return _Indicator(name, int(arity.text))
        return name

    def _name(self, expected: str) -> _Name:
        token = self._peek()
        if token.kind == "NAME" and token.text not in _KEYWORDS:
            self.pos += 1
            return _Name(token.text, bare=":" not in token.text)
        if token.kind in ("QATOM", "IRI"):
            self.pos += 1
            text = _unquote(token.text) if token.kind == "QATOM" else token.text[1:-1]
            return _Name(text, bare=False)
        raise _SyntaxError(token, expected)

    # class := conjunction {'or' conjunction}
    def _class(self) -> _Class:
        items = [self._conjunction()]
        while self._keyword("or"):
            items.append(self._conjunction())
        return items[0] if len(items) == 1 else _Or(tuple(items))

    # conjunction := unary {'and' unary}
    def _conjunction(self) -> _Class:
        items = [self._unary()]
        while self._keyword("and"):
            items.append(self._unary())
        return items[0] if len(items) == 1 else _And(tuple(items))

    # unary := 'not' unary | '(' class ')' | name [restriction]
    def _unary(self) -> _Class:
        if self._keyword("not"):
            return _Not(self._unary())
        if self._accept("("):
            expr = self._class()
            self._expect(")", "')'")
            return expr
        name = self._name("a class expression")
        token = self._peek()
        if token.kind == "NAME" and token.text in _RESTRICTIONS:
            self.pos += 1
            return self._restriction(name, token.text)
        return name

    # restriction := ('some'|'only') unary | 'value' arg | ('min'|'max'|'exactly') N [unary]
    def _restriction(self, prop: _Name, kind: str) -> _Class:
        if kind in ("some", "only"):
            return _Quantified(kind, prop, self._unary())
        if kind == "value":
            return _Value(prop, self._arg())
        token = self._expect("NUMBER", "a cardinality")
        if not token.text.isdigit():
            raise _SyntaxError(token, "a non-negative integer cardinality")
        filler = self._unary() if self._starts_class() else None
        return _Cardinality(kind, int(token.text), prop, filler)

    def _starts_class(self) -> bool:
        token = self._peek()
        if token.kind == "NAME":
            return token.text == "not" or token.text not in _KEYWORDS
        return token.kind in ("(", "QATOM", "IRI")

    def _peek(self) -> _Token:
        return self.tokens[self.pos]

    def _accept(self, kind: str) -> bool:
        if self._peek().kind == kind:
            self.pos += 1
            return True
        return False

    def _keyword(self, word: str) -> bool:
        token = self._peek()
        if token.kind == "NAME" and token.text == word:
            self.pos += 1
            return True
        return False

    def _expect(self, kind: str, expected: str) -> _Token:
        token = self._peek()
        if token.kind != kind:
            raise _SyntaxError(token, expected)
        self.pos += 1
        return token


def _number(text: str) -> int | float:
    return int(text) if text.lstrip("-").isdigit() else float(text)


# --- compiler -----------------------------------------------------------------------------

class _Skip(Exception):
    """A rule this module does not translate; it is skipped with the message."""


def _directive(statement: _Statement, namespace: str | None, resolve: Resolve, texts: list[str],
               warnings: list[str]) -> str | None:
    """Applies a `:- namespace('...')` directive or adds the `defined(IRI, Arity)` texts of a
    `:- defined(Name/Arity, ...)` one; returns the namespace now in effect."""
    atoms = statement.body
    directive = atoms[0] if len(atoms) == 1 and isinstance(atoms[0], _Predicate) else None
    if (directive is not None and directive.name.text == "namespace"
            and len(directive.args) == 1 and isinstance(directive.args[0], _Name)):
        return directive.args[0].text
    if directive is not None and directive.name.text == "defined":
        for arg in directive.args:
            if not isinstance(arg, _Indicator) or arg.arity not in (1, 2):
                warnings.append(f"line {statement.line}: defined/1 takes Name/1 (a class) or "
                                "Name/2 (a property); skipped")
                continue
            try:
                iri = resolve(arg.name.text, namespace)
            except QueryError as exc:
                warnings.append(f"line {statement.line}: defined {arg.name.text}/{arg.arity} "
                                f"skipped: {exc.message}")
                continue
            texts.append(f"defined({prolog_text.atom(iri)},{arg.arity})")
        return namespace
    warnings.append(f"line {statement.line}: statement without '->' is not a rule or a known "
                    "directive; skipped")
    return namespace


def _compile_rule(statement: _Statement, label: str, resolve: Resolve,
                  namespace: str | None, warnings: list[str]) -> list[str]:
    """One `rule(...)` text per head atom that is a fact; warnings for what is skipped."""
    where = f"line {statement.line}: rule {label!r}"
    compiler = _Compiler(resolve, namespace)
    try:
        body = [compiler.atom(a) for a in statement.body]
        body_variables = set(compiler.variables)
        heads = [compiler.atom(a) for a in statement.head or []]
    except _Skip as exc:
        warnings.append(f"{where} skipped: {exc}")
        return []
    except QueryError as exc:
        warnings.append(f"{where} skipped: {exc.message}")
        return []
    unsafe = sorted(set(compiler.variables) - body_variables)
    if unsafe:
        warnings.append(f"{where} skipped: head variable ?{unsafe[0]} does not occur in the body")
        return []
    texts = []
    for head in heads:
        if not head.startswith("triple("):
            warnings.append(f"{where}: head {head} is not a fact; skipped")
            continue
        texts.append(f"rule({prolog_text.string(label)},{head},[{','.join(body)}])")
    return texts


@dataclass
class _Compiler:
    """Syntax tree to Prolog text for one rule; SWRL variables become V0, V1, ..."""

    resolve: Resolve
    namespace: str | None
    variables: dict[str, str] = field(default_factory=dict)

    def atom(self, atom: _Atom) -> str:
        if isinstance(atom, _ClassAtom):
            subject = self.arg(atom.arg)
            if isinstance(atom.expr, _Name):
                return f"triple({subject},{prolog_text.atom(RDF_TYPE)},{self.iri(atom.expr)})"
            return f"has_type({subject},{self.cls(atom.expr)})"
        builtin = _builtin_name(atom.name)
        if builtin is not None:
            return f"builtin({builtin},[{','.join(self.arg(a) for a in atom.args)}])"
        args = [self.arg(a) for a in atom.args]
        if len(args) == 1:
            return f"triple({args[0]},{prolog_text.atom(RDF_TYPE)},{self.iri(atom.name)})"
        if len(args) == 2 and atom.name.bare and atom.name.text == "sameAs":
            return f"same_as({args[0]},{args[1]})"
        if len(args) == 2 and atom.name.bare and atom.name.text == "differentFrom":
            return f"builtin(notEqual,[{args[0]},{args[1]}])"
        if len(args) == 2:
            return f"triple({args[0]},{self.iri(atom.name)},{args[1]})"
        raise _Skip(f"unknown built-in {atom.name.text}/{len(args)}")

    def arg(self, arg: _Arg) -> str:
        if isinstance(arg, _Var):
            return self.variables.setdefault(arg.name, f"V{len(self.variables)}")
        if isinstance(arg, _Name):
            return self.iri(arg)
        if isinstance(arg, _Indicator):
            raise _Skip(f"{arg.name.text}/{arg.arity} is not an argument")
        return _literal(arg.value)

    def iri(self, name: _Name) -> str:
        return prolog_text.atom(self.resolve(name.text, self.namespace))

    def cls(self, expr: _Class) -> str:
        if isinstance(expr, _Name):
            return self.iri(expr)
        if isinstance(expr, (_And, _Or)):
            functor = "and" if isinstance(expr, _And) else "or"
            return f"{functor}([{','.join(self.cls(c) for c in expr.items)}])"
        if isinstance(expr, _Not):
            return f"not({self.cls(expr.item)})"
        if isinstance(expr, _Quantified):
            return f"{expr.kind}({self.iri(expr.prop)},{self.cls(expr.filler)})"
        if isinstance(expr, _Value):
            return f"value({self.iri(expr.prop)},{self.arg(expr.value)})"
        filler = self.cls(expr.filler) if expr.filler is not None else prolog_text.atom(OWL_THING)
        return f"{expr.kind}({expr.count},{self.iri(expr.prop)},{filler})"


def _builtin_name(name: _Name) -> str | None:
    """The built-in's local name if the atom names one; `_Skip` for an unknown `swrlb:` one."""
    if name.bare:
        return name.text if name.text in BUILTINS or name.text in EXTENSIONS else None
    if name.text.startswith(BUILTIN_PREFIX):
        local = name.text[len(BUILTIN_PREFIX):]
        if local not in BUILTINS:
            raise _Skip(f"unknown built-in {name.text}")
        return local
    return None


def _literal(value: bool | int | float | str) -> str:
    if isinstance(value, bool):
        return f"{prolog_text.atom('true' if value else 'false')}^^{prolog_text.atom(XSD_BOOLEAN)}"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return prolog_text.number(value)
    return prolog_text.string(value)
