"""rosprolog's JSON encoding of bindings, from the HTTP API's value encoding.

The engine gives values as HTTP_API.md encodes them: `{"@id": IRI}`, plain strings,
numbers, booleans, `{"@value", "@type"}`, arrays, and `{"term": "<Prolog text>"}` for any
other term.  rosprolog encodes atoms as JSON strings, numbers as numbers, strings as their
quoted text, lists as arrays, compound terms as `{"term": [Functor, Arg...]}` and unbound
values as `"_"`.  A compound term needs its structure, so its text (written by `~q`) is read
back here with Prolog's standard operators and the query language's own.  Reading the text
keeps one value encoding in the engine and the HTTP API, and works alike over `--data` and
`--url`.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from typing import Any

__all__ = ["encode_solution", "encode_value", "query_variables", "read_term", "TermSyntaxError"]


class TermSyntaxError(ValueError):
    """A term text this reader cannot read."""


@dataclass(frozen=True)
class Var:
    name: str


@dataclass(frozen=True)
class Str:
    text: str


@dataclass(frozen=True)
class Compound:
    functor: str
    args: tuple[Any, ...]


# Prolog's default operators (SWI-Prolog) and the query language's (kb_syntax.pl).
_INFIX: dict[str, tuple[int, str]] = {
    ":-": (1200, "xfx"), "-->": (1200, "xfx"), ";": (1100, "xfy"), "|": (1100, "xfy"),
    "->": (1050, "xfy"), "*->": (1050, "xfy"), ",": (1000, "xfy"), ":=": (990, "xfx"),
    "during": (800, "xfx"), "since": (800, "xfx"), "until": (800, "xfx"), "^^": (650, "xfx"),
    **{op: (700, "xfx") for op in ("=", "\\=", "==", "\\==", "@<", "@>", "@=<", "@>=", "=..", "is",
                                   "=:=", "=\\=", "<", ">", "=<", ">=", ">:<", ":<", "as")},
    ":": (200, "xfy"), **{op: (500, "yfx") for op in ("+", "-", "/\\", "\\/", "xor")},
    **{op: (400, "yfx") for op in ("*", "/", "//", "rdiv", "<<", ">>", "mod", "rem", "div", "divmod")},
    "**": (200, "xfx"), "^": (200, "xfy"),
}
_INFIX[":"] = (200, "xfy")  # SWI: module qualification binds tightly
_PREFIX: dict[str, tuple[int, str]] = {
    ":-": (1200, "fx"), "?-": (1200, "fx"), "\\+": (900, "fy"), "?": (500, "fx"),
    "-": (200, "fy"), "+": (200, "fy"), "\\": (200, "fy"), "$": (1, "fx"), "dynamic": (1150, "fx"),
}

_TOKEN = re.compile(r"""
    (?P<ws>\s+)
  | (?P<num>\d+\.\d+(?:[eE][+-]?\d+)?(?:Inf|NaN)?|\d+[eE][+-]?\d+|0'(?:\\.|.)|0[xob][0-9a-fA-F]+|\d+)
  | (?P<var>[A-Z_][A-Za-z0-9_]*)
  | (?P<name>[a-z][A-Za-z0-9_]*)
  | (?P<qatom>'(?:[^'\\]|\\.|'')*')
  | (?P<str>"(?:[^"\\]|\\.|"")*")
  | (?P<sym>[#$&*+\-./:<=>?@^~\\]+)
  | (?P<solo>[!;,|])
  | (?P<punct>[()\[\]{}])
""", re.VERBOSE | re.DOTALL)
_ESCAPES = {"n": "\n", "t": "\t", "r": "\r", "a": "\a", "b": "\b", "f": "\f", "v": "\v", "0": "\0",
            "\\": "\\", "'": "'", '"': '"', "`": "`", "e": "\x1b", "s": " "}


def _unquote(body: str, quote: str) -> str:
    out, i = [], 0
    while i < len(body):
        c = body[i]
        if c == quote:  # a doubled quote
            out.append(quote)
            i += 2
        elif c == "\\":
            nxt = body[i + 1]
            if nxt == "x":
                end = body.index("\\", i + 2)
                out.append(chr(int(body[i + 2:end], 16)))
                i = end + 1
            elif nxt.isdigit():
                end = body.index("\\", i + 1)
                out.append(chr(int(body[i + 1:end], 8)))
                i = end + 1
            elif nxt == "\n":
                i += 2
            else:
                out.append(_ESCAPES.get(nxt, nxt))
                i += 2
        else:
            out.append(c)
            i += 1
    return "".join(out)


def _number(text: str) -> int | float:
    if text.startswith("0'"):
        body = text[2:]
        return ord(_unquote(body, "'")) if body.startswith("\\") else ord(body)
    if text[:2] in ("0x", "0o", "0b"):
        return int(text, 0)
    if text.endswith("Inf"):
        return float("inf")
    if text.endswith("NaN"):
        return float("nan")
    return float(text) if any(c in text for c in ".eE") else int(text)


class _Reader:
    def __init__(self, text: str) -> None:
        self.tokens: list[tuple[str, str, bool]] = []  # (kind, text, preceded by layout)
        pos, layout = 0, False
        while pos < len(text):
            m = _TOKEN.match(text, pos)
            if not m:
                raise TermSyntaxError(f"cannot read the term at {text[pos:pos + 20]!r}")
            pos = m.end()
            if m.lastgroup == "ws":
                layout = True
                continue
            self.tokens.append((m.lastgroup or "", m.group(), layout))
            layout = False
        self.i = 0

    def peek(self) -> tuple[str, str, bool] | None:
        return self.tokens[self.i] if self.i < len(self.tokens) else None

    def take(self, text: str | None = None) -> tuple[str, str, bool]:
        token = self.peek()
        if token is None or (text is not None and token[1] != text):
            raise TermSyntaxError(f"expected {text or 'a term'}, found {token[1] if token else 'the end'}")
        self.i += 1
        return token

    def read(self) -> Any:
        term = self.term(1200)
        if self.peek() is not None:
            raise TermSyntaxError(f"unexpected {self.peek()[1]!r}")
        return term

    def args(self, close: str) -> list[Any]:
        # SWI writes f(a;b) without brackets: an argument may hold any operator but ',' and '|'.
        items = [self.term(1200, arg=True)]
        while self.peek() and self.peek()[1] == ",":
            self.take(",")
            items.append(self.term(1200, arg=True))
        return items

    def primary(self, max_prec: int) -> tuple[Any, int]:
        kind, text, _ = self.take()
        if kind == "num":
            return _number(text), 0
        if kind == "var":
            return Var(text), 0
        if kind == "str":
            return Str(_unquote(text[1:-1], '"')), 0
        if text == "(":
            term = self.term(1200)
            self.take(")")
            return term, 0
        if text == "[":
            if self.peek() and self.peek()[1] == "]":
                self.take("]")
                return self.after_name("[]", max_prec)
            items = self.args("]")
            tail: Any = []
            if self.peek() and self.peek()[1] == "|":
                self.take("|")
                tail = self.term(1200, arg=True)
            self.take("]")
            if tail == []:
                return items, 0
            for item in reversed(items):  # a partial list: '[|]'(Head, Tail) cells
                tail = Compound("[|]", (item, tail))
            return tail, 0
        if text == "{":
            if self.peek() and self.peek()[1] == "}":
                self.take("}")
                return self.after_name("{}", max_prec)
            term = self.term(1200)
            self.take("}")
            return Compound("{}", (term,)), 0
        if kind in ("name", "sym", "solo", "qatom"):
            name = _unquote(text[1:-1], "'") if kind == "qatom" else text
            return self.after_name(name, max_prec, quoted=kind == "qatom")
        raise TermSyntaxError(f"unexpected {text!r}")

    def after_name(self, name: str, max_prec: int, quoted: bool = False) -> tuple[Any, int]:
        nxt = self.peek()
        if nxt and nxt[1] == "(" and not nxt[2]:  # functional notation
            self.take("(")
            args = self.args(")")
            self.take(")")
            return Compound(name, tuple(args)), 0
        if name == "-" and nxt and nxt[0] == "num" and not nxt[2] and not quoted:
            self.take()
            return -_number(nxt[1]), 0
        if not quoted and name in _PREFIX and nxt and not self.ends_term(nxt):
            prec, kind = _PREFIX[name]
            if prec > max_prec:
                prec = 999
            arg = self.term(prec if kind == "fy" else prec - 1)
            return Compound(name, (arg,)), prec
        return name, (1201 if name in _INFIX or name in _PREFIX else 0) if not quoted else 0

    @staticmethod
    def ends_term(token: tuple[str, str, bool]) -> bool:
        return token[1] in (")", "]", "}", ",", "|") or (token[1] in _INFIX and token[1] not in _PREFIX)

    def term(self, max_prec: int, arg: bool = False) -> Any:
        left, left_prec = self.primary(max_prec)
        if left_prec > max_prec:
            left_prec = 0  # an operator as an atom
        while (token := self.peek()) is not None:
            op = token[1] if token[0] != "qatom" else None
            if op is None or op not in _INFIX or (arg and op in (",", "|")):
                break
            prec, kind = _INFIX[op]
            left_max = prec if kind == "yfx" else prec - 1
            right_max = prec if kind == "xfy" else prec - 1
            if prec > max_prec or left_prec > left_max:
                break
            self.take()
            right = self.term(right_max)
            left, left_prec = Compound(op, (left, right)), prec
        return left


def read_term(text: str) -> Any:
    """The term that `~q` wrote as `text`: atoms as str, `Var`, `Str`, numbers, lists, `Compound`."""
    return _Reader(text).read()


def _rosprolog(term: Any) -> Any:
    if isinstance(term, Var):
        return "_"
    if isinstance(term, Str):
        return json.dumps(term.text, ensure_ascii=False)  # rosprolog: a string as its quoted text
    if isinstance(term, list):
        return [_rosprolog(t) for t in term]
    if isinstance(term, Compound):
        return {"term": [term.functor, *(_rosprolog(a) for a in term.args)]}
    return term


def encode_value(value: Any) -> Any:
    """One binding in rosprolog's encoding, from its HTTP API encoding."""
    if isinstance(value, bool):
        return "true" if value else "false"  # the atoms rosprolog gives for xsd:boolean values
    if isinstance(value, (int, float)):
        return value
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, list):
        return [encode_value(v) for v in value]
    if isinstance(value, dict):
        if "@id" in value:
            return value["@id"]
        if "@value" in value:
            return {"term": ["^^", value["@value"], value["@type"]]}
        if "term" in value:
            return _rosprolog(read_term(value["term"]))
    raise TypeError(f"not a value of the HTTP API: {value!r}")


def query_variables(query: str) -> list[str]:
    """The named variables of a query text (not `_...`), in order; [] for text this reader cannot take."""
    try:
        tokens = _Reader(query).tokens
    except TermSyntaxError:
        return []
    return list(dict.fromkeys(t for kind, t, _ in tokens if kind == "var" and not t.startswith("_")))


def encode_solution(solution: dict[str, Any], variables: list[str] = ()) -> str:
    """A solution as rosprolog's JSON object, leaving out variables named `_...`.

    The engine leaves out variables a solution does not bind; rosprolog gives them as `"_"`,
    so each of `variables` missing from the solution is added so.
    """
    encoded = {name: encode_value(v) for name, v in solution.items() if not name.startswith("_")}
    for name in variables:
        encoded.setdefault(name, "_")
    return json.dumps(encoded, ensure_ascii=False)
