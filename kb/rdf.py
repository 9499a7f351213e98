"""Reading ontology files with rdflib into facts for the store."""

from __future__ import annotations

import hashlib
from pathlib import Path

import rdflib
from rdflib.term import BNode, Literal, URIRef

from . import prolog_text, swrl
from .errors import QueryError

_FORMATS = {
    ".owl": "xml",
    ".rdf": "xml",
    ".xml": "xml",
    ".ttl": "turtle",
    ".nt": "nt",
    ".n3": "n3",
    ".jsonld": "json-ld",
    ".owx": "owl",
}


def file_digest(data: bytes) -> str:
    """The SHA-256 that identifies an ontology file's content."""
    return hashlib.sha256(data).hexdigest()


def load_terms(data: bytes, path: Path) -> tuple[str, list[str]]:
    """Parses an ontology file's bytes; returns the Prolog text of its content and warnings.

    The text is a list of `prefix(P, NS)`, `t(S, P, O)`, `rule(Label, Head,
    Body)` and `definition(Class, Expression)` terms (see `kb.swrl`).  Blank
    nodes are named after the file's digest, so they do not collide with
    those of other files.
    """
    graph = rdflib.Graph()
    fmt = _FORMATS.get(path.suffix.lower())
    try:
        graph.parse(data=data, format=fmt or rdflib.util.guess_format(str(path)) or "xml")
    except Exception as exc:  # rdflib raises many types; the user gets one
        raise QueryError("syntax_error", f"{path.name}: cannot parse: {exc}") from None
    digest = file_digest(data)[:12]
    bnodes: dict[BNode, str] = {}

    def term(node: object) -> str:
        if isinstance(node, URIRef):
            return prolog_text.atom(str(node))
        if isinstance(node, BNode):
            name = bnodes.setdefault(node, f"_:{digest}_{len(bnodes)}")
            return prolog_text.atom(name)
        if isinstance(node, Literal):
            return literal(node)
        raise QueryError("type_error", f"unsupported RDF term {node!r}")

    items = [
        f"prefix({prolog_text.atom(p)},{prolog_text.atom(str(ns))})"
        for p, ns in graph.namespaces()
        if p and p not in _RESERVED
    ]
    items += [f"t({term(s)},{term(p)},{term(o)})" for s, p, o in graph]
    rules, warnings = swrl.rules(graph, term)
    items += rules
    items += swrl.definitions(graph, term)
    return "[" + ",".join(items) + "]", warnings


_RESERVED = {"rdf", "rdfs", "owl", "xsd", "dul", "soma", "tracebot", "xml", "brick", "csvw",
             "dc", "dcat", "dcmitype", "dcterms", "dcam", "doap", "foaf", "geo", "odrl", "org",
             "prof", "prov", "qb", "schema", "sh", "skos", "sosa", "ssn", "time", "vann", "void",
             "wgs", "vs"}


def literal(lit: Literal) -> str:
    """A literal as query-language text (QUERY_LANGUAGE.md section 1)."""
    lexical = str(lit)
    if lit.datatype is None:
        return prolog_text.string(lexical)
    if lit.ill_typed:
        return prolog_text.string(lexical)
    return f"{prolog_text.atom(lexical)}^^{prolog_text.atom(str(lit.datatype))}"
