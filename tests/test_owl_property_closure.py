"""holds/3 against an independent OWL 2 RL reasoner (owlrl) on DUL + SOMA: the property rules
compose (issue 16, item 9).

For every named object property P of DUL.owl and SOMA.owl, three fresh individuals are told
`a P b` and `b P c`; for every property chain `P ⊑ P1 o ... o Pn`, one path `x0 P1 x1 ... Pn xn`
(bench.rules.closure_links, which `python -m bench.rules` times).
owlrl computes the OWL 2 RL closure of those facts with the ontologies' property axioms only
(sub-property, equivalent, inverse, symmetric and transitive properties, chains: prp-spo1/2,
prp-eqp, prp-inv, prp-symp, prp-trp).  The class-based rules are left out, as holds/3 does not
claim them (domain and range, functional properties and the sameAs they imply).  Among the told
individuals, holds/3 must find every object-property assertion owlrl derives, and nothing else.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import pytest

from bench.rules import closure_links, tell_links
from tracekb.kb import Ask, KnowledgeBase

EXTERNAL = Path(__file__).resolve().parents[2] / "shared" / "ontologies" / "external"
DUL = EXTERNAL / "soma" / "DUL.owl"
SOMA = EXTERNAL / "soma" / "SOMA.owl"

pytestmark = pytest.mark.skipif(
    not (SOMA.is_file() and DUL.is_file()),
    reason=f"SOMA/DUL not found under {EXTERNAL} (../shared beside the checkout)",
)

owlrl = pytest.importorskip("owlrl")
rdflib = pytest.importorskip("rdflib")


def property_axioms(ontology):
    """The triples the property rules read: the property axioms, and the chains' lists."""
    from rdflib import OWL, RDF, RDFS

    axioms = rdflib.Graph()
    for p in (RDFS.subPropertyOf, OWL.equivalentProperty, OWL.inverseOf):
        axioms += ontology.triples((None, p, None))
    for kind in (OWL.ObjectProperty, OWL.SymmetricProperty, OWL.TransitiveProperty):
        axioms += ontology.triples((None, RDF.type, kind))
    for _, items in ontology.subject_objects(OWL.propertyChainAxiom):
        axioms.add((_, OWL.propertyChainAxiom, items))
        node = items
        while node != RDF.nil:
            axioms += ontology.triples((node, None, None))
            node = ontology.value(node, RDF.rest)
    return axioms


@pytest.fixture(scope="module")
def closure():
    """owlrl's closure among the told individuals, per property: {P: {(S, O)}}; and the links."""
    ontology = rdflib.Graph()
    ontology.parse(DUL)
    ontology.parse(SOMA)
    properties, links, chains = closure_links(ontology)
    graph = property_axioms(ontology)
    for link in links:
        graph.add(link)
    owlrl.DeductiveClosure(owlrl.OWLRL_Semantics).expand(graph)
    individuals = {x for s, _, o in links for x in (s, o)}
    wanted = set(properties)
    derived = defaultdict(set)
    for s, p, o in graph:
        if p in wanted and s in individuals and o in individuals:
            derived[str(p)].add((str(s), str(o)))
    return {"properties": [str(p) for p in properties], "links": links, "chains": len(chains),
            "derived": derived, "told": {(str(s), str(p), str(o)) for s, p, o in links}}


@pytest.fixture(scope="module")
def kb(closure):
    with KnowledgeBase(ontologies=[DUL, SOMA], time_limit=60.0) as base:
        tell_links(base, closure["links"])
        yield base


def test_the_data_exercise_every_property_rule(closure) -> None:
    # Not a toy: hundreds of properties, the ontologies' chains, thousands of derived assertions.
    assert len(closure["properties"]) > 200 and closure["chains"] >= 10
    derived = sum(len(pairs) for pairs in closure["derived"].values())
    assert derived > 5000


def test_holds_finds_every_property_assertion_owlrl_derives(closure, kb) -> None:
    wanted = [(s, p, o) for p, pairs in sorted(closure["derived"].items()) for s, o in sorted(pairs)]
    replies = []
    for start in range(0, len(wanted), 500):
        replies += kb.ask_each([Ask(f"holds('{s}', '{p}', '{o}')", limit=1) for s, p, o in wanted[start:start + 500]])
    missed = [triple for triple, reply in zip(wanted, replies) if reply["truth"] != "true"]
    assert not missed, f"{len(missed)} of {len(wanted)} missed, e.g. {missed[:5]}"


def test_holds_entails_nothing_owlrl_does_not(closure, kb) -> None:
    individuals = {x for s, _, o in closure["links"] for x in (str(s), str(o))}
    extra = []
    properties = closure["properties"]
    for start in range(0, len(properties), 100):
        batch = properties[start:start + 100]
        replies = kb.ask_each([Ask(f"holds(S, '{p}', O)", limit=100000) for p in batch])
        for p, reply in zip(batch, replies):
            for solution in reply["solutions"]:
                s, o = solution["S"].get("@id"), solution["O"].get("@id") if isinstance(solution["O"], dict) else None
                if s in individuals and o in individuals and (s, o) not in closure["derived"][p]:
                    extra.append((s, p, o))
    assert not extra, f"{len(extra)} not derived by owlrl, e.g. {extra[:5]}"
