"""Reading ontology files with rdflib into facts for the store."""

from __future__ import annotations

import hashlib
import json
import logging
import os
from pathlib import Path

import rdflib
from rdflib.term import BNode, Literal, URIRef

from tracekb.client import values
from tracekb.kb import prolog_text
from tracekb.kb.errors import QueryError
from tracekb.kb.files import write_durably

from . import owl_xml, swrl

log = logging.getLogger("tracekb.rdf")

# The compile cache's folder; set to "" to switch the cache off.
CACHE_ENV = "TRACEKB_CACHE_DIR"

_FORMATS = {
    ".owl": "xml",
    ".rdf": "xml",
    ".xml": "xml",
    ".ttl": "turtle",
    ".nt": "nt",
    ".n3": "n3",
    ".jsonld": "json-ld",
}


def file_digest(data: bytes) -> str:
    """The SHA-256 that identifies an ontology file's content."""
    return hashlib.sha256(data).hexdigest()


def load_terms(data: bytes, path: Path) -> tuple[str, list[str], list[str]]:
    """`compile_terms`, once per file content: the result is kept in the compile cache
    (`cache_dir`), keyed by the file's SHA-256 and by this compiler's own source, so a
    restart or a new store reading the same file does not parse it again."""
    cache = cache_file(data)
    if cache is not None:
        try:
            cached = json.loads(cache.read_text(encoding="utf-8"))
            return cached["terms"], cached["warnings"], cached["imports"]
        except (OSError, ValueError, KeyError, TypeError):
            pass  # absent or damaged: compile again and rewrite it
    terms, warnings, imported = compile_terms(data, path)
    if cache is not None:
        _write_atomically(cache, json.dumps({"terms": terms, "warnings": warnings, "imports": imported}))
    return terms, warnings, imported


def cache_dir() -> Path | None:
    """The compile cache: $TRACEKB_CACHE_DIR, else $XDG_CACHE_HOME/tracekb, else
    ~/.cache/tracekb; None when $TRACEKB_CACHE_DIR is empty."""
    configured = os.environ.get(CACHE_ENV)
    if configured is not None:
        return Path(configured) if configured else None
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "tracekb"


def cache_file(data: bytes) -> Path | None:
    """Where the compiled form of data is cached (None: no cache)."""
    folder = cache_dir()
    if folder is None:
        return None
    return folder / "ontologies" / f"{file_digest(data)}-{_compiler_digest()[:16]}.json"


_compiler: list[str] = []


def _compiler_digest() -> str:
    """SHA-256 of the modules that compile an ontology: a change to them invalidates the cache."""
    if not _compiler:
        digest = hashlib.sha256()
        here = Path(__file__).parent
        for module in (here / "rdf.py", here / "swrl.py", here / "owl_xml.py", here.parent / "prolog_text.py",
                       Path(values.__file__)):
            digest.update(module.read_bytes())
        _compiler.append(digest.hexdigest())
    return _compiler[0]


def _write_atomically(file: Path, text: str) -> None:
    """Writes file whole or not at all; a cache that cannot be written is only a slower start."""
    try:
        file.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
        write_durably(file, text.encode("utf-8"), mode=0o600)
    except OSError as exc:
        log.debug("compile cache not written: %s", exc)


def compile_terms(data: bytes, path: Path) -> tuple[str, list[str], list[str]]:
    """Parses an ontology file's bytes; returns the Prolog text of its content and warnings.

    The text is a list of `prefix(P, NS)`, `t(S, P, O)`, `rule(Label, Head,
    Body)` and `definition(Class, Expression)` terms (see `tracekb.kb.owl.swrl`), then
    warnings, then the IRIs the file imports (`owl:imports`).  Blank nodes
    are named after the file's digest, so they do not collide with those of
    other files.
    """
    graph, warnings = parse_graph(data, path)
    digest = file_digest(data)[:12]
    bnodes: dict[BNode, str] = {}

    misspelled: dict[str, int] = {}

    def term(node: object) -> str:
        if isinstance(node, URIRef):
            iri = str(node)
            if iri.startswith(MISSPELLED_XSD):
                misspelled[iri] = misspelled.get(iri, 0) + 1
                iri = XSD + iri[len(MISSPELLED_XSD):]
            return prolog_text.atom(iri)
        if isinstance(node, BNode):
            name = bnodes.setdefault(node, f"_:{digest}_{len(bnodes)}")
            return prolog_text.atom(name)
        if isinstance(node, Literal):
            return literal(node, warnings)
        raise QueryError("type_error", f"unsupported RDF term {node!r}")

    items = [
        f"prefix({prolog_text.atom(p)},{prolog_text.atom(str(ns))})"
        for p, ns in graph.namespaces()
        if p and p not in _RESERVED
    ]
    items += [f"t({term(s)},{term(p)},{term(o)})" for s, p, o in graph]
    rules, rule_warnings = swrl.rules(graph, term)
    items += rules
    items += swrl.definitions(graph, term)
    warnings += rule_warnings
    warnings += [f"{iri} is not an XSD datatype (misspelled namespace), read as xsd:{iri.rsplit('#', 1)[1]} "
                 f"in {count} places" for iri, count in sorted(misspelled.items())]
    warnings += [f"subclass cycle {' -> '.join(c.rsplit('#', 1)[-1] for c in cycle + cycle[:1])}: "
                 "its classes are equivalent" for cycle in subclass_cycles(graph)]
    imports = sorted(str(o) for o in graph.objects(None, rdflib.OWL.imports))
    return "[" + ",".join(items) + "]", warnings, imports


def parse_graph(data: bytes, path: Path) -> tuple[rdflib.Graph, list[str]]:
    """The RDF graph of an ontology file, and the parser's warnings.

    OWL/XML (`.owx`, or any XML file whose root is owl:Ontology) is read by
    `tracekb.kb.owl.owl_xml`; everything else by rdflib, the format chosen by suffix.
    """
    fmt = _FORMATS.get(path.suffix.lower())
    if path.suffix.lower() == ".owx" or (fmt in (None, "xml") and owl_xml.is_owl_xml(data)):
        return owl_xml.parse(data, path.name)
    graph = rdflib.Graph()
    try:
        graph.parse(data=data, format=fmt or rdflib.util.guess_format(str(path)) or "xml")
    except Exception as exc:  # rdflib raises many types; the user gets one
        raise QueryError("syntax_error", f"{path.name}: cannot parse: {exc}") from None
    return graph, []


_RESERVED = {"rdf", "rdfs", "owl", "xsd", "dul", "soma", "tracebot", "xml", "brick", "csvw",
             "dc", "dcat", "dcmitype", "dcterms", "dcam", "doap", "foaf", "geo", "odrl", "org",
             "prof", "prov", "qb", "schema", "sh", "skos", "sosa", "ssn", "time", "vann", "void",
             "wgs", "vs"}


XSD = "http://www.w3.org/2001/XMLSchema#"
# A datatype namespace some real ontologies misspell (TraceBotOntology.owl has 68).
MISSPELLED_XSD = "http://www.w3.org/2002/07/XMLSchema#"


def literal(lit: Literal, warnings: list[str] | None = None) -> str:
    """A literal as query-language text (QUERY_LANGUAGE.md section 1).

    A datatype in a misspelled XSD namespace is read as the XSD type of the
    same name, with one warning per literal; an ill-typed literal is kept as
    its text, with a warning.
    """
    lexical = str(lit)
    if lit.datatype is None:
        return prolog_text.string(lexical)
    datatype = str(lit.datatype)
    if datatype.startswith(MISSPELLED_XSD):
        local = datatype[len(MISSPELLED_XSD):]
        if warnings is not None:
            warnings.append(f"literal {lexical!r}: datatype {datatype} is not XSD's; read as xsd:{local}")
        datatype = XSD + local
        lit = Literal(lexical, datatype=datatype)
    if lit.ill_typed:
        if warnings is not None:
            warnings.append(f"literal {lexical!r} is not a valid {datatype}; kept as text")
        return prolog_text.string(lexical)
    return f"{prolog_text.atom(lexical)}^^{prolog_text.atom(datatype)}"


def subclass_cycles(graph: rdflib.Graph) -> list[list[str]]:
    """Cycles of named classes under rdfs:subClassOf (each listed once)."""
    edges: dict[str, set[str]] = {}
    for sub, sup in graph.subject_objects(rdflib.RDFS.subClassOf):
        if isinstance(sub, URIRef) and isinstance(sup, URIRef) and sub != sup:
            edges.setdefault(str(sub), set()).add(str(sup))
    cycles: list[list[str]] = []
    seen: set[frozenset[str]] = set()
    for start in edges:
        stack = [(start, [start])]
        while stack:
            node, path = stack.pop()
            for nxt in edges.get(node, ()):
                if nxt == start:
                    key = frozenset(path)
                    if key not in seen:
                        seen.add(key)
                        cycles.append(path)
                elif nxt not in path and len(path) < 8:
                    stack.append((nxt, path + [nxt]))
    return cycles
