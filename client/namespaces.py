"""The built-in prefixes of the query language as namespaces of `IRI`s.

`tracebot.Grasping` and `tracebot["Grasping"]` are both
`IRI("http://www.semanticweb.org/smile/ontologies/2022/2/TraceBot#Grasping")`. Use item access
for local names that are not Python identifiers or that collide with `base`.
"""

from __future__ import annotations

from .values import IRI, TRACEBOT, XSD


class Namespace:
    """A base IRI; attribute or item access appends a local name and returns an `IRI`."""

    def __init__(self, base: str) -> None:
        self.base = base

    def __getattr__(self, name: str) -> IRI:
        if name.startswith("__"):
            raise AttributeError(name)
        return IRI(self.base + name)

    def __getitem__(self, name: str) -> IRI:
        return IRI(self.base + name)

    def __contains__(self, iri: object) -> bool:
        return isinstance(iri, str) and iri.startswith(self.base)

    def __repr__(self) -> str:
        return f"Namespace({self.base!r})"


tracebot = Namespace(TRACEBOT)
soma = Namespace("http://www.ease-crc.org/ont/SOMA.owl#")
dul = Namespace("http://www.ontologydesignpatterns.org/ont/dul/DUL.owl#")
rdf = Namespace("http://www.w3.org/1999/02/22-rdf-syntax-ns#")
rdfs = Namespace("http://www.w3.org/2000/01/rdf-schema#")
owl = Namespace("http://www.w3.org/2002/07/owl#")
xsd = Namespace(XSD)
