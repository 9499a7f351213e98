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


def load_terms(data: bytes, path: Path) -> tuple[str, list[str], list[str]]:
    """Parses an ontology file's bytes; returns the Prolog text of its content and warnings.

    The text is a list of `prefix(P, NS)`, `t(S, P, O)`, `rule(Label, Head,
    Body)` and `definition(Class, Expression)` terms (see `kb.swrl`), then
    warnings, then the IRIs the file imports (`owl:imports`).  Blank nodes
    are named after the file's digest, so they do not collide with those of
    other files.
    """
    graph = rdflib.Graph()
    fmt = _FORMATS.get(path.suffix.lower())
    try:
        graph.parse(data=data, format=fmt or rdflib.util.guess_format(str(path)) or "xml")
    except Exception as exc:  # rdflib raises many types; the user gets one
        raise QueryError("syntax_error", f"{path.name}: cannot parse: {exc}") from None
    digest = file_digest(data)[:12]
    bnodes: dict[BNode, str] = {}

    warnings: list[str] = []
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
