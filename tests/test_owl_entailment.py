"""OWL entailment in holds/3, has_type/2 and rule bodies: inverse and symmetric properties,
owl:sameAs, hasValue restrictions, refutation by max-cardinality restrictions, and
disjointness from owl:AllDisjointClasses and owl:disjointUnionOf.

Rule bodies read their atoms as holds/3 does (QUERY_LANGUAGE.md sections 2 and 6), so a
verification client that tells only `verifies(V, A)` decides `is_successful(A)` like one that
tells `isVerifiedBy(A, V)`.  triple/3 stays the stored facts plus RDFS, but a closure never
makes an entailed fact false.
"""

from __future__ import annotations

import time

import pytest

from tracekb.kb import KnowledgeBase

EX = "http://example.org/owl#"
TURTLE = f"""@prefix ex: <{EX}> .
@prefix owl: <http://www.w3.org/2002/07/owl#> .
@prefix rdfs: <http://www.w3.org/2000/01/rdf-schema#> .
ex:holds a owl:ObjectProperty ; owl:inverseOf ex:heldBy .
ex:grips a owl:ObjectProperty ; rdfs:subPropertyOf ex:holds ; owl:inverseOf ex:grippedBy .
ex:touches a owl:ObjectProperty, owl:SymmetricProperty .
ex:hasTool a owl:ObjectProperty, owl:FunctionalProperty ; owl:inverseOf ex:toolOf .
ex:Gripper a owl:Class .
ex:Part a owl:Class ; owl:disjointUnionOf ( ex:Screw ex:Nut ) .
ex:Screw a owl:Class .
ex:Nut a owl:Class .
ex:Loaded a owl:Class .
ex:Hand a owl:Class ; rdfs:subClassOf [ a owl:Restriction ; owl:onProperty ex:holdsItem ;
    owl:maxCardinality "1"^^<http://www.w3.org/2001/XMLSchema#nonNegativeInteger> ] .
ex:OneHanded a owl:Class ; owl:equivalentClass [ a owl:Restriction ; owl:onProperty ex:holdsItem ;
    owl:maxCardinality "1"^^<http://www.w3.org/2001/XMLSchema#nonNegativeInteger> ] .
ex:SteelScrew a owl:Class ; rdfs:subClassOf ex:Screw ,
    [ a owl:Restriction ; owl:onProperty ex:material ; owl:hasValue ex:steel ] .
ex:Box a owl:Class ; rdfs:subClassOf [ a owl:Restriction ; owl:onProperty ex:contains ;
    owl:qualifiedCardinality "1"^^<http://www.w3.org/2001/XMLSchema#nonNegativeInteger> ; owl:onClass ex:Screw ] .
"""
RULES = f""":- namespace('{EX}').
:- {{ label: 'Loaded' }}, Gripper(?g), holds(?g, ?p), Part(?p) -> Loaded(?g).
:- {{ label: 'Touching' }}, Gripper(?g), touches(?g, ?x), Screw(?x) -> Loaded(?g).
"""


@pytest.fixture(scope="module")
def kb(tmp_path_factory):
    folder = tmp_path_factory.mktemp("owl")
    (folder / "ex.ttl").write_text(TURTLE)
    (folder / "ex.swrl").write_text(RULES)
    with KnowledgeBase(ontologies=[folder / "ex.ttl"], rules=[folder / "ex.swrl"]) as base:
        base.tell(f"[has_type('{EX}g1', '{EX}Gripper'), has_type('{EX}s1', '{EX}Screw'),"
                  f" triple('{EX}s1', '{EX}heldBy', '{EX}g1')]")
        yield base


def x(local: str) -> str:
    return f"'{EX}{local}'"


def test_holds_reads_a_told_inverse(kb) -> None:
    assert kb.ask(f"holds({x('g1')}, {x('holds')}, {x('s1')})")["truth"] == "true"
    assert kb.ask(f"holds({x('g1')}, {x('holds')}, P)")["solutions"] == [{"P": {"@id": EX + "s1"}}]
    assert kb.ask(f"triple({x('g1')}, {x('holds')}, {x('s1')})")["truth"] == "unknown"  # RDFS only


def test_inverse_of_a_sub_property_entails_the_super_property(kb) -> None:
    kb.tell(f"[has_type({x('g2')}, {x('Gripper')}), triple({x('n2')}, {x('grippedBy')}, {x('g2')})]")
    assert kb.ask(f"holds({x('g2')}, {x('grips')}, {x('n2')})")["truth"] == "true"
    assert kb.ask(f"holds({x('g2')}, {x('holds')}, {x('n2')})")["truth"] == "true"
    # The rules compose: grippedBy = grips⁻ ⊑ holds⁻ = heldBy.
    assert kb.ask(f"holds({x('n2')}, {x('heldBy')}, {x('g2')})")["truth"] == "true"


def test_rule_bodies_use_the_inverse(kb) -> None:
    # s1 is a Screw, so a Part by the disjoint union's definition; g1 holds it only by the inverse.
    reply = kb.ask(f"has_type({x('g1')}, {x('Loaded')})", explain=True)
    assert reply["truth"] == "true", reply
    assert {"rule": "Loaded"} in reply["explanation"]["because"]


def test_rule_bodies_use_symmetric_properties(kb) -> None:
    kb.tell(f"[has_type({x('g3')}, {x('Gripper')}), has_type({x('s3')}, {x('Screw')}),"
            f" triple({x('s3')}, {x('touches')}, {x('g3')})]")
    assert kb.ask(f"holds({x('g3')}, {x('touches')}, {x('s3')})")["truth"] == "true"
    assert kb.ask(f"has_type({x('g3')}, {x('Loaded')})")["truth"] == "true"


def test_a_closure_never_refutes_an_entailed_fact(kb) -> None:
    kb.tell(f"[triple({x('s4')}, {x('heldBy')}, {x('g4')}), closed(triple({x('g4')}, {x('holds')}, _))]")
    assert kb.ask(f"holds({x('g4')}, {x('holds')}, {x('s4')})")["truth"] == "true"
    assert kb.ask(f"triple({x('g4')}, {x('holds')}, {x('s4')})")["truth"] == "unknown"
    assert kb.ask(f"holds({x('g4')}, {x('holds')}, {x('other')})")["truth"] == "false"


def test_a_negative_fact_refutes_its_inverse(kb) -> None:
    kb.tell(f"\\+ triple({x('s5')}, {x('heldBy')}, {x('g5')})")
    reply = kb.ask(f"holds({x('g5')}, {x('holds')}, {x('s5')})", explain=True)
    assert reply["truth"] == "false", reply
    assert reply["explanation"]["because"][0]["negative_fact"]["p"] == {"@id": EX + "heldBy"}


def test_a_functional_property_is_refuted_through_its_inverse(kb) -> None:
    kb.tell(f"triple({x('wrench')}, {x('toolOf')}, {x('g6')})")
    assert kb.ask(f"holds({x('g6')}, {x('hasTool')}, {x('wrench')})")["truth"] == "true"
    assert kb.ask(f"holds({x('g6')}, {x('hasTool')}, {x('hammer')})")["truth"] == "false"


def test_an_axiom_told_later_takes_effect_and_untold_ends(kb) -> None:
    kb.tell(f"triple({x('b7')}, {x('supports')}, {x('a7')})")
    query = f"holds({x('a7')}, {x('restsOn')}, {x('b7')})"
    assert kb.ask(query)["truth"] == "unknown"
    kb.tell(f"triple({x('restsOn')}, owl:inverseOf, {x('supports')})")
    assert kb.ask(query)["truth"] == "true"
    between = time.time()
    time.sleep(0.01)
    kb.untell(f"triple({x('restsOn')}, owl:inverseOf, _)")
    assert kb.ask(query)["truth"] == "unknown"
    assert kb.ask(query, as_of=between)["truth"] == "true"       # as the KB knew it then


def test_a_has_value_restriction_gives_its_members_the_value(kb) -> None:
    kb.tell(f"has_type({x('s11')}, {x('SteelScrew')})")
    assert kb.ask(f"holds({x('s11')}, {x('material')}, {x('steel')})")["truth"] == "true"
    assert kb.ask(f"holds({x('s11')}, {x('material')}, M)")["solutions"] == [{"M": {"@id": EX + "steel"}}]
    assert kb.ask(f"triple({x('s11')}, {x('material')}, {x('steel')})")["truth"] == "unknown"  # RDFS only
    assert kb.ask(f"holds(S, {x('material')}, {x('steel')})")["solutions"] == [{"S": {"@id": EX + "s11"}}]


# --- max-cardinality restrictions refute other values -------------------------------------

def test_a_max_cardinality_restriction_refutes_other_values(kb) -> None:
    kb.tell(f"[has_type({x('hand1')}, {x('Hand')}), triple({x('hand1')}, {x('holdsItem')}, {x('cup')}),"
            f" triple({x('hand2')}, {x('holdsItem')}, {x('cup')})]")
    reply = kb.ask(f"triple({x('hand1')}, {x('holdsItem')}, {x('plate')})", explain=True)
    assert reply["truth"] == "false", reply
    assert "max_cardinality" in str(reply["explanation"])
    assert kb.ask(f"triple({x('hand2')}, {x('holdsItem')}, {x('plate')})")["truth"] == "unknown"  # not a Hand


def test_an_unqualified_max_cardinality_counts_untyped_values(kb) -> None:
    """owl:maxCardinality without owl:onClass counts every value: an untyped one is a Thing."""
    kb.tell(f"[triple({x('hand3')}, {x('holdsItem')}, {x('fork')}),"
            f" triple({x('hand3')}, {x('holdsItem')}, {x('knife')}),"
            f" triple({x('hand4')}, {x('holdsItem')}, {x('spoon')})]")
    assert kb.ask(f"has_type({x('hand3')}, {x('OneHanded')})")["truth"] == "false"
    assert kb.ask(f"has_type({x('hand4')}, {x('OneHanded')})")["truth"] == "unknown"
    kb.tell(f"closed(triple({x('hand4')}, {x('holdsItem')}, _))")
    assert kb.ask(f"has_type({x('hand4')}, {x('OneHanded')})")["truth"] == "true"


def test_values_a_max_cardinality_fills_are_all_there_are(kb) -> None:
    """hand5 is a Hand (holdsItem max 1) holding a cup: no other value, so `only` is decided."""
    kb.tell(f"[has_type({x('hand5')}, {x('Hand')}), triple({x('hand5')}, {x('holdsItem')}, {x('cup5')}),"
            f" has_type({x('cup5')}, {x('Nut')})]")
    assert kb.ask(f"has_type({x('hand5')}, only({x('holdsItem')}, {x('Nut')}))")["truth"] == "true"
    assert kb.ask(f"holds({x('hand5')}, {x('holdsItem')}, X), X == {x('plate')}")["truth"] == "false"
    assert kb.ask(f"has_type({x('hand6')}, only({x('holdsItem')}, {x('Nut')}))")["truth"] == "unknown"


def test_a_qualified_cardinality_counts_only_values_of_its_class(kb) -> None:
    kb.tell(f"[has_type({x('box1')}, {x('Box')}), triple({x('box1')}, {x('contains')}, {x('screw_a')}),"
            f" has_type({x('screw_a')}, {x('Screw')}), has_type({x('screw_b')}, {x('Screw')}),"
            f" has_type({x('nut_a')}, {x('Nut')})]")
    assert kb.ask(f"triple({x('box1')}, {x('contains')}, {x('screw_b')})")["truth"] == "false"
    assert kb.ask(f"triple({x('box1')}, {x('contains')}, {x('nut_a')})")["truth"] == "unknown"
    assert kb.ask(f"triple({x('box1')}, {x('contains')}, {x('screw_a')})")["truth"] == "true"


# --- disjointness -----------------------------------------------------------------------------

def test_disjoint_union_members_refute_each_other(kb) -> None:
    kb.tell(f"has_type({x('n8')}, {x('Nut')})")
    assert kb.ask(f"has_type({x('n8')}, {x('Screw')})")["truth"] == "false"
    assert kb.ask(f"has_type({x('n8')}, {x('Part')})")["truth"] == "true"   # the union's definition
    assert kb.ask(f"disjoint_with({x('Screw')}, {x('Nut')})")["truth"] == "true"
    assert kb.ask(f"disjoint_with({x('Screw')}, {x('Part')})")["truth"] == "false"


def test_all_disjoint_classes_told_and_untold(kb) -> None:
    kb.tell(f"[has_type({x('r9')}, {x('Red')}), triple({x('Crimson')}, rdfs:subClassOf, {x('Red')}),"
            f" has_type({x('c9')}, {x('Crimson')})]")
    assert kb.ask(f"has_type({x('c9')}, {x('Blue')})")["truth"] == "unknown"
    kb.tell(f"[triple({x('colours')}, rdf:type, owl:'AllDisjointClasses'),"
            f" triple({x('colours')}, owl:members, {x('l1')}),"
            f" triple({x('l1')}, rdf:first, {x('Red')}), triple({x('l1')}, rdf:rest, {x('l2')}),"
            f" triple({x('l2')}, rdf:first, {x('Green')}), triple({x('l2')}, rdf:rest, {x('l3')}),"
            f" triple({x('l3')}, rdf:first, {x('Blue')}), triple({x('l3')}, rdf:rest, rdf:nil)]")
    reply = kb.ask(f"has_type({x('c9')}, {x('Blue')})", explain=True)   # Crimson ⊑ Red, Red ⊥ Blue
    assert reply["truth"] == "false", reply
    assert kb.ask(f"has_type({x('r9')}, {x('Green')})")["truth"] == "false"
    partners = kb.ask(f"disjoint_with({x('Green')}, D)")["solutions"]
    assert sorted(s["D"]["@id"] for s in partners) == [EX + "Blue", EX + "Crimson", EX + "Red"]
    kb.untell(f"triple({x('colours')}, owl:members, _)")
    assert kb.ask(f"has_type({x('c9')}, {x('Blue')})")["truth"] == "unknown"


# --- sameAs ---------------------------------------------------------------------------------

def test_same_as_carries_facts_and_types_both_ways_and_transitively(kb) -> None:
    kb.tell(f"[triple({x('robot')}, {x('grips')}, {x('part1')}), has_type({x('robot')}, {x('Gripper')}),"
            f" triple({x('arm')}, owl:sameAs, {x('robot')}), triple({x('arm')}, owl:sameAs, {x('pr2')})]")
    assert kb.ask(f"holds({x('pr2')}, {x('grips')}, {x('part1')})")["truth"] == "true"
    assert kb.ask(f"has_type({x('pr2')}, {x('Gripper')})")["truth"] == "true"
    assert kb.ask(f"holds({x('pr2')}, owl:sameAs, {x('robot')})")["truth"] == "true"
    assert kb.ask(f"triple({x('pr2')}, {x('grips')}, {x('part1')})")["truth"] == "unknown"  # RDFS only


def test_same_as_values_of_a_functional_property_do_not_conflict(kb) -> None:
    kb.tell(f"[triple({x('g10')}, {x('hasTool')}, {x('key')}), triple({x('key')}, owl:sameAs, {x('key_b')})]")
    assert kb.ask(f"holds({x('g10')}, {x('hasTool')}, {x('key_b')})")["truth"] == "true"
    assert kb.ask(f"holds({x('g10')}, {x('hasTool')}, {x('lock')})")["truth"] == "false"
