"""SWRL rules and OWL class definitions of an RDF graph, as Prolog terms.

Protégé writes rules as `swrl:Imp` resources with `swrl:body` and `swrl:head`
lists of atoms.  Each head atom becomes one rule

    rule(Label, Head, Body)

where Head is `triple(S, P, O)` (a class atom `C(?x)` is `triple(X, rdf:type, C)`)
and Body a list of `triple/3`, `has_type(X, ClassExpression)` and
`builtin(Name, Args)` goals; SWRL variables are Prolog variables.  Class
expressions are `and(Cs)`, `or(Cs)`, `not(C)`, `some(P, C)`, `only(P, C)`,
`value(P, V)`, `min(N, P, C)`, `max(N, P, C)`, `exactly(N, P, C)`.

`owl:equivalentClass` expressions and `owl:disjointUnionOf` lists become
`definition(Class, Expression)`: a sufficient (and necessary) condition for
membership that the evaluator checks three-valued.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

import rdflib
from rdflib import OWL, RDF, RDFS, BNode, Literal, URIRef
from rdflib.collection import Collection

SWRL = rdflib.Namespace("http://www.w3.org/2003/11/swrl#")
SWRLB = "http://www.w3.org/2003/11/swrlb#"

Text = Callable[[object], str]


class Unsupported(Exception):
    """A construct this compiler does not translate; the rule is skipped."""


def rules(graph: rdflib.Graph, term: Text) -> tuple[list[str], list[str]]:
    """The `rule(...)` texts of the graph's SWRL rules, and a warning per skipped rule."""
    texts: list[str] = []
    warnings: list[str] = []
    for imp in graph.subjects(RDF.type, SWRL.Imp):
        label = str(graph.value(imp, RDFS.label) or imp)
        enabled = graph.value(imp, rdflib.URIRef("http://swrl.stanford.edu/ontologies/3.3/swrla.owl#isRuleEnabled"))
        if enabled is not None and not enabled.toPython():
            continue
        variables: dict[object, str] = {}
        try:
            body = [_atom(graph, a, term, variables) for a in _items(graph, graph.value(imp, SWRL.body))]
            heads = [_atom(graph, a, term, variables) for a in _items(graph, graph.value(imp, SWRL.head))]
        except Unsupported as exc:
            warnings.append(f"rule {label!r} skipped: {exc}")
            continue
        for head in heads:
            if not head.startswith("triple("):
                warnings.append(f"rule {label!r}: head {head} is not a fact; skipped")
                continue
            texts.append(f"rule({_string(label)},{head},[{','.join(body)}])")
    return texts, warnings


def definitions(graph: rdflib.Graph, term: Text) -> Iterator[str]:
    """`definition(Class, Expression)` texts for the graph's equivalent class expressions
    and disjoint unions (`C owl:disjointUnionOf (A B)` defines C as `or([A, B])`; the
    evaluator reads the members' disjointness from the list itself)."""
    for cls, expr in graph.subject_objects(OWL.equivalentClass):
        if isinstance(cls, URIRef) and isinstance(expr, BNode):
            try:
                yield f"definition({term(cls)},{_class(graph, expr, term)})"
            except Unsupported:
                continue
    for cls, members in graph.subject_objects(OWL.disjointUnionOf):
        if isinstance(cls, URIRef):
            try:
                union = ",".join(_class(graph, m, term) for m in _items(graph, members))
            except Unsupported:
                continue
            yield f"definition({term(cls)},or([{union}]))"


def _items(graph: rdflib.Graph, head: object) -> list[object]:
    return list(Collection(graph, head)) if head is not None else []


def _string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _arg(graph: rdflib.Graph, node: object, term: Text, variables: dict[object, str]) -> str:
    if (node, RDF.type, SWRL.Variable) in graph:
        return variables.setdefault(node, f"V{len(variables)}")
    if node is None:
        raise Unsupported("atom argument missing")
    return term(node)


def _atom(graph: rdflib.Graph, atom: object, term: Text, variables: dict[object, str]) -> str:
    kind = graph.value(atom, RDF.type)
    a1 = graph.value(atom, SWRL.argument1)
    a2 = graph.value(atom, SWRL.argument2)
    if kind == SWRL.ClassAtom:
        cls = graph.value(atom, SWRL.classPredicate)
        subject = _arg(graph, a1, term, variables)
        if isinstance(cls, URIRef):
            return f"triple({subject},{term(RDF.type)},{term(cls)})"
        return f"has_type({subject},{_class(graph, cls, term)})"
    if kind in (SWRL.IndividualPropertyAtom, SWRL.DatavaluedPropertyAtom):
        prop = graph.value(atom, SWRL.propertyPredicate)
        return f"triple({_arg(graph, a1, term, variables)},{term(prop)},{_arg(graph, a2, term, variables)})"
    if kind == SWRL.SameIndividualAtom:
        return f"same_as({_arg(graph, a1, term, variables)},{_arg(graph, a2, term, variables)})"
    if kind == SWRL.DifferentIndividualsAtom:
        return f"builtin(notEqual,[{_arg(graph, a1, term, variables)},{_arg(graph, a2, term, variables)}])"
    if kind == SWRL.BuiltinAtom:
        name = str(graph.value(atom, SWRL.builtin))
        if not name.startswith(SWRLB):
            raise Unsupported(f"unknown built-in {name}")
        args = [_arg(graph, a, term, variables) for a in _items(graph, graph.value(atom, SWRL.arguments))]
        return f"builtin({name[len(SWRLB):]},[{','.join(args)}])"
    raise Unsupported(f"atom type {kind}")


def _class(graph: rdflib.Graph, node: object, term: Text) -> str:
    if isinstance(node, URIRef):
        return term(node)
    for prop, functor in ((OWL.intersectionOf, "and"), (OWL.unionOf, "or")):
        members = graph.value(node, prop)
        if members is not None:
            return f"{functor}([{','.join(_class(graph, m, term) for m in _items(graph, members))}])"
    complement = graph.value(node, OWL.complementOf)
    if complement is not None:
        return f"not({_class(graph, complement, term)})"
    on = graph.value(node, OWL.onProperty)
    if on is None:
        raise Unsupported("class expression")
    prop = term(on)
    for key, functor in ((OWL.someValuesFrom, "some"), (OWL.allValuesFrom, "only")):
        filler = graph.value(node, key)
        if filler is not None:
            return f"{functor}({prop},{_class(graph, filler, term)})"
    value = graph.value(node, OWL.hasValue)
    if value is not None:
        return f"value({prop},{term(value)})"
    filler = graph.value(node, OWL.onClass) or graph.value(node, OWL.onDataRange) or OWL.Thing
    for keys, functor in (((OWL.minCardinality, OWL.minQualifiedCardinality), "min"),
                          ((OWL.maxCardinality, OWL.maxQualifiedCardinality), "max"),
                          ((OWL.cardinality, OWL.qualifiedCardinality), "exactly")):
        for key in keys:
            n = graph.value(node, key)
            if isinstance(n, Literal):
                return f"{functor}({int(n)},{prop},{_class(graph, filler, term)})"
    raise Unsupported("restriction")
