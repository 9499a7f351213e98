"""The query language against a real engine: QUERY_LANGUAGE.md sections 1-5, 7, 8."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from tracekb.kb import KnowledgeBase, QueryError

TB = "http://www.semanticweb.org/smile/ontologies/2022/2/TraceBot#"
DUL = "http://www.ontologydesignpatterns.org/ont/dul/DUL.owl#"
SOMA = "http://www.ease-crc.org/ont/SOMA.owl#"
XSD = "http://www.w3.org/2001/XMLSchema#"


def truth(kb: KnowledgeBase, query: str, **kw) -> str:
    return kb.ask(query, **kw)["truth"]


def values(kb: KnowledgeBase, query: str, var: str) -> list:
    return [s[var] for s in kb.ask(query)["solutions"]]


# -- section 1: terms ---------------------------------------------------------


def test_issue_example_round_trip(kb: KnowledgeBase) -> None:
    r = kb.tell("kb_project([new_iri(A, tracebot:'Grasping'), is_action(A)])")
    assert r["ok"] is True and r["tx"] == 1
    iri = r["bindings"]["A"]["@id"]
    assert iri.startswith(TB + "Grasping_")
    assert kb.ask("is_action(X)") == {"truth": "true", "solutions": [{"X": {"@id": iri}}]}
    assert kb.ask("triple(nobody, knows, X)") == {"truth": "unknown", "solutions": []}


def test_prefixes_expand_and_unknown_prefix_is_an_error(kb: KnowledgeBase) -> None:
    kb.tell("triple(tracebot:c1, rdf:type, tracebot:'Canister')")
    assert truth(kb, f"triple('{TB}c1', rdf:type, '{TB}Canister')") == "true"
    with pytest.raises(QueryError) as err:
        kb.ask("triple(nope:c1, P, O)")
    assert err.value.type == "existence_error"
    with pytest.raises(QueryError):
        kb.tell("triple(nope:c1, p, o)")


def test_literal_encoding(kb: KnowledgeBase) -> None:
    kb.tell('[triple(c, name, "canister"), triple(c, n, 3), triple(c, w, 2.5),'
            " triple(c, f, '5.1'^^xsd:float), triple(c, t, term(foo(bar)))]")
    sol = kb.ask("[triple(c, name, A), triple(c, n, B), triple(c, w, C), triple(c, f, D), triple(c, t, E)]")
    assert sol["solutions"] == [{
        "A": "canister", "B": 3, "C": 2.5,
        "D": {"@value": "5.1", "@type": XSD + "float"},
        "E": {"term": "foo(bar)"},
    }]


@pytest.mark.parametrize(("atom", "iri"), [
    ("'quote\"d'", 'quote"d'), ("'back\\\\slash'", "back\\slash"), ("'new\\nline'", "new\nline"),
    ("'tab\\tbed'", "tab\tbed"), ("'bell\\x07\\'", "bell\x07"), ("plain", "plain"),
])
def test_resources_with_json_special_characters_are_escaped(kb: KnowledgeBase, atom: str, iri: str) -> None:
    """Answers join IRIs unescaped when none needs escaping; one that does makes the whole
    reply escaped, in both the solutions and the explanation."""
    kb.tell(f"triple({atom}, p, o)")
    reply = kb.ask("triple(S, p, o)", explain=True)
    assert reply["solutions"] == [{"S": {"@id": iri}}]
    assert reply["explanation"]["because"][0]["fact"]["s"] == {"@id": iri}


def test_numbers_compare_by_value_across_xsd_types(kb: KnowledgeBase) -> None:
    kb.tell("triple(s, level, '0'^^xsd:unsignedInt)")
    assert truth(kb, "triple(s, level, 0)") == "true"
    assert truth(kb, "triple(s, level, '0'^^xsd:int)") == "true"
    assert truth(kb, "triple(s, level, 0.0)") == "true"
    kb.tell("triple(s, temp, 21.5)")
    assert truth(kb, "triple(s, temp, >(20))") == "true"
    assert truth(kb, "triple(s, temp, =<(21))") == "unknown"


def test_unit_terms_in_holds_convert(kb: KnowledgeBase) -> None:
    kb.tell("holds(canister, depth, cm(6.5))")
    assert kb.ask("holds(canister, depth, m(X))")["solutions"] == [{"X": 0.065}]
    assert kb.ask("holds(canister, depth, mm(X))")["solutions"] == [{"X": 65.0}]
    assert truth(kb, "holds(canister, depth, mm(65))") == "true"
    assert truth(kb, "holds(canister, depth, cm(7))") == "unknown"


def test_booleans_of_data_properties(kb: KnowledgeBase) -> None:
    # The property's type must be known when the value is told.
    kb.tell("triple(tracebot:hasTruthValue, rdf:type, owl:'DatatypeProperty')")
    kb.tell("triple(f1, tracebot:hasTruthValue, true)")
    assert kb.ask("triple(f1, tracebot:hasTruthValue, X)")["solutions"] == [{"X": True}]
    assert truth(kb, "triple(f1, tracebot:hasTruthValue, true)") == "true"


def test_unbound_property_enumerates_every_fact(kb: KnowledgeBase) -> None:
    kb.tell('[triple(a, tracebot:p, 3.5), triple(a, tracebot:r, "s"), triple(a, tracebot:q, b)]')
    solutions = kb.ask("triple(a, P, O)")["solutions"]
    assert sorted(s["P"]["@id"].rsplit("#", 1)[1] for s in solutions) == ["p", "q", "r"]
    assert {"P": {"@id": TB + "p"}, "O": 3.5} in solutions


def test_variables_left_unbound_are_not_part_of_a_solution(kb: KnowledgeBase) -> None:
    assert kb.ask("findall(O, triple(c, n, O), L)")["solutions"] == [{"L": []}]


def test_underscore_variables_are_not_returned(kb: KnowledgeBase) -> None:
    kb.tell("triple(a, p, b)")
    assert kb.ask("triple(_S, p, X)")["solutions"] == [{"X": {"@id": "b"}}]


# -- section 2: predicates ------------------------------------------------------


def test_rdfs_entailment_through_subclasses_and_subproperties(kb: KnowledgeBase) -> None:
    kb.tell("[triple(tracebot:'Grasping', rdfs:subClassOf, dul:'Action'),"
            " triple(g1, rdf:type, tracebot:'Grasping'),"
            " triple(sub, rdfs:subPropertyOf, super), triple(x, sub, y)]")
    assert truth(kb, "is_action(g1)") == "true"
    assert truth(kb, "has_type(g1, dul:'Action')") == "true"
    assert truth(kb, "triple(x, super, y)") == "true"
    assert truth(kb, "subclass_of(tracebot:'Grasping', dul:'Action')") == "true"
    assert truth(kb, "subclass_of(dul:'Action', tracebot:'Grasping')") == "false"


def test_subclass_cycles_terminate(kb: KnowledgeBase) -> None:
    kb.tell("[triple(grab, rdfs:subClassOf, grasp), triple(grasp, rdfs:subClassOf, grab), triple(i, rdf:type, grab)]")
    assert truth(kb, "has_type(i, grasp)") == "true"
    assert sorted(v["@id"] for v in values(kb, "subclass_of(grab, X)", "X")) == ["grab", "grasp"]


def test_activity_model_maps_onto_dul_soma_triples(kb: KnowledgeBase) -> None:
    kb.tell("[executes_task(act, task1), has_participant(act, canister), has_subevent(ep, act),"
            " action_succeeded(act), is_performed_by(act, robot)]")
    assert truth(kb, f"triple(act, '{DUL}executesTask', task1)") == "true"
    assert truth(kb, f"triple(ep, '{DUL}hasConstituent', act)") == "true"
    assert truth(kb, f"triple(act, '{SOMA}hasExecutionState', '{SOMA}ExecutionState_Succeeded')") == "true"
    assert truth(kb, "action_status(act, soma:'ExecutionState_Succeeded')") == "true"
    assert truth(kb, "action_failed(act)") == "unknown"


def test_tracebot_fluent_and_condition_predicates(tmp_path) -> None:
    # QUERY_LANGUAGE.md section 2, with TraceBotOntology.owl's names (the process ontology has them).
    process = Path(__file__).resolve().parents[1] / "ontology" / "tracebot-process.ttl"
    with KnowledgeBase(ontologies=[process]) as kb:
        kb.tell("[has_fluent(tracebot:'CurrentState', tracebot:fl1), about(tracebot:fl1, tracebot:can1),"
                " has_fluent_type(tracebot:fl1, \"Free_graspable\"), has_truth_value(tracebot:fl1, true)]")
        assert truth(kb, "triple(tracebot:'CurrentState', tracebot:has_fluent, tracebot:fl1)") == "true"
        assert truth(kb, f"triple(tracebot:fl1, tracebot:has_truth_value, 'true'^^'{XSD}boolean')") == "true"
        assert kb.ask("has_fluent(tracebot:'CurrentState', F), about(F, X), has_fluent_type(F, \"Free_graspable\"),"
                      " has_truth_value(F, true)")["solutions"] == [{"F": {"@id": TB + "fl1"}, "X": {"@id": TB + "can1"}}]
        assert truth(kb, "has_truth_value(tracebot:fl1, false)") == "false"   # functional
        assert truth(kb, "about(tracebot:fl1, tracebot:other)") == "unknown"
        # A transition via the action goes from its precondition to its postcondition state;
        # viaAction is has_transition's inverse.
        kb.tell("[triple(tracebot:t1, tracebot:viaAction, tracebot:grab1), triple(tracebot:t1, tracebot:from, tracebot:s0),"
                " triple(tracebot:t1, tracebot:to, tracebot:s1)]")
        assert truth(kb, "precondition_of(tracebot:s0, tracebot:grab1)") == "true"
        assert truth(kb, "postcondition_of(tracebot:s1, tracebot:grab1)") == "true"
        assert values(kb, "precondition_of(S, tracebot:grab1)", "S") == [{"@id": TB + "s0"}]
        assert values(kb, "postcondition_of(tracebot:s1, A)", "A") == [{"@id": TB + "grab1"}]
        assert truth(kb, "precondition_of(tracebot:s1, tracebot:grab1)") == "unknown"
        with pytest.raises(QueryError) as err:
            kb.tell("precondition_of(tracebot:s0, tracebot:grab2)")
        assert err.value.type == "permission_error"


def test_holds_forms_and_property_wrappers(kb: KnowledgeBase) -> None:
    kb.tell("[triple(a, part, b), triple(b, part, c)]")
    assert truth(kb, "holds(a, part, b)") == "true"
    assert truth(kb, "holds(part(a, b))") == "true"
    assert truth(kb, "holds(dul:hasPart(a, b))") == "unknown"
    assert sorted(v["@id"] for v in values(kb, "triple(a, transitive(part), X)", "X")) == ["b", "c"]
    assert truth(kb, "triple(a, reflexive(part), a)") == "true"
    kb.tell("[triple(i, rdf:type, sub), triple(sub, rdfs:subClassOf, sup)]")
    assert sorted(v["@id"] for v in values(kb, "triple(i, include_parents(rdf:type), X)", "X")) == ["sub", "sup"]


def test_property_wrappers_nest(kb: KnowledgeBase) -> None:
    kb.tell("[triple(a, part, b), triple(b, part, c), triple(x, rdf:type, k1), triple(k1, rdfs:subClassOf, k2)]")
    assert sorted(v["@id"] for v in values(kb, "triple(a, transitive(reflexive(part)), X)", "X")) == ["a", "b", "c"]
    assert sorted(v["@id"] for v in values(kb, "triple(a, reflexive(transitive(part)), X)", "X")) == ["a", "b", "c"]
    assert truth(kb, "triple(a, transitive(reflexive(part)), a)") == "true"
    assert truth(kb, "holds(a, transitive(reflexive(part)), c)") == "true"
    assert truth(kb, "triple(c, transitive(reflexive(part)), a)") == "unknown"
    assert sorted(v["@id"] for v in values(kb, "triple(S, transitive(reflexive(part)), c)", "S")) == ["a", "b", "c"]
    assert sorted(v["@id"] for v in values(
        kb, "triple(x, include_parents(transitive(rdf:type)), X)", "X")) == ["k1", "k2"]
    assert sorted(v["@id"] for v in values(
        kb, "triple(k1, transitive(reflexive(rdfs:subClassOf)), X)", "X")) == ["k1", "k2"]


def test_event_intervals_occurs_and_allen_relations(kb: KnowledgeBase) -> None:
    kb.tell("[event_interval(e1, 10, 20), event_interval(e2, 20, 30), event_interval(e3, 40, 50)]")
    assert kb.ask("event_interval(e1, B, E)")["solutions"] == [{"B": 10.0, "E": 20.0}]
    assert truth(kb, "occurs(e1) during [15, 25]") == "true"
    assert truth(kb, "occurs(e1) during [20, 25]") == "true"   # endpoints included
    assert truth(kb, "occurs(e1) during [21, 25]") == "false"
    assert truth(kb, "interval_meets(e1, e2)") == "true"
    assert truth(kb, "interval_before(e1, e2)") == "false"     # meets is not before
    assert truth(kb, "interval_before(e1, e3)") == "true"
    assert truth(kb, "interval_during([12, 18], e1)") == "true"
    assert truth(kb, "interval_before(e1, unknown_event)") == "unknown"


def test_projecting_occurs_during_an_interval_tells_the_event_interval(kb: KnowledgeBase) -> None:
    # KnowRob projects an event's time this way; asking it is overlap, endpoints included.
    r = kb.tell("kb_project([new_iri(A, dul:'Action'), occurs(A) during [24, 464]])")
    a = r["bindings"]["A"]["@id"]
    assert kb.ask(f"event_interval('{a}', B, E)")["solutions"] == [{"B": 24.0, "E": 464.0}]
    assert truth(kb, f"occurs('{a}') during [24, 464]") == "true"
    assert truth(kb, f"occurs('{a}') during [400, 500]") == "true"
    assert truth(kb, f"occurs('{a}') during [464, 470]") == "true"
    assert truth(kb, f"occurs('{a}') during [465, 470]") == "false"
    assert values(kb, "occurs(X) during [400, 500]", "X") == [{"@id": a}]
    kb.tell("kb_project(occurs(ev2) during [10, 20])")
    assert truth(kb, "occurs(ev2) during [15, 30]") == "true"
    with pytest.raises(QueryError) as err:
        kb.tell("kb_project(occurs(ev3) during [20, 10])")
    assert err.value.type == "domain_error"


def test_event_end_told_later_replaces_nothing_else(kb: KnowledgeBase) -> None:
    kb.tell("event_interval(run, 100, _)")
    assert truth(kb, "occurs(run) during [150, 160]") == "true"
    kb.tell("event_interval(run, _, 120)")
    assert kb.ask("event_interval(run, B, E)")["solutions"] == [{"B": 100.0, "E": 120.0}]
    assert truth(kb, "occurs(run) during [150, 160]") == "false"


def test_control_and_builtins(kb: KnowledgeBase) -> None:
    kb.tell("[triple(a, p, 1), triple(a, p, 2), triple(a, p, 3)]")
    assert values(kb, "findall(X, triple(a, p, X), L)", "L") == [[1, 2, 3]]
    assert values(kb, "triple(a, p, X), X > 1", "X") == [2, 3]
    assert truth(kb, "forall(triple(a, p, X), X < 10)") == "unknown"  # open world: more values may exist
    assert values(kb, "once(triple(a, p, X))", "X") == [1]
    assert values(kb, "limit(2, triple(a, p, X))", "X") == [1, 2]
    assert values(kb, "between(1, 3, X)", "X") == [1, 2, 3]
    assert values(kb, "atom_length(abc, N)", "N") == [3]
    assert truth(kb, "call(triple(a, p, 2))") == "true"


# -- section 3: valid time -------------------------------------------------------


def test_scopes_project_and_query(kb: KnowledgeBase) -> None:
    kb.tell("triple(f, temp, 20) during [100, 200]")
    assert truth(kb, "triple(f, temp, 20) during [120, 180]") == "true"
    assert truth(kb, "triple(f, temp, 20) during [50, 180]") == "unknown"
    assert kb.ask("triple(f, temp, 20) during [S, U]")["solutions"] == [{"S": 100.0, "U": 200.0}]
    assert truth(kb, "triple(f, temp, 20) until 150") == "true"
    assert truth(kb, "triple(f, temp, 20)") == "unknown"        # not now


def test_overlapping_projections_merge(kb: KnowledgeBase) -> None:
    kb.tell("triple(f, on, yes) during [0, 10]")
    kb.tell("triple(f, on, yes) during [10, 20]")
    assert kb.ask("triple(f, on, yes) during [S, U]")["solutions"] == [{"S": 0.0, "U": 20.0}]


def test_fluent_change_with_since_and_until(kb: KnowledgeBase) -> None:
    kb.tell("triple(door, state, open) since 100")
    kb.tell("[triple(door, state, open) until 200, triple(door, state, closed) since 200]")
    assert kb.ask("triple(door, state, X) until 150")["solutions"] == [{"X": {"@id": "open"}}]
    assert kb.ask("triple(door, state, X)")["solutions"] == [{"X": {"@id": "closed"}}]
    assert kb.ask("triple(door, state, open) during [S, U]")["solutions"] == [{"S": 100.0, "U": 200.0}]


def test_conjunction_interval_is_the_intersection(kb: KnowledgeBase) -> None:
    kb.tell("[triple(a, p, b) during [0, 10], triple(c, q, d) during [5, 20], triple(e, r, f) during [30, 40]]")
    assert kb.ask("[triple(a, p, b), triple(c, q, d)] during [S, U]")["solutions"] == [{"S": 5.0, "U": 10.0}]
    assert truth(kb, "[triple(a, p, b), triple(e, r, f)] during [S, U]") == "unknown"


def test_kb_call_with_scope_arguments(kb: KnowledgeBase) -> None:
    kb.tell("triple(x, y, z) during [1, 9]")
    assert truth(kb, "kb_call(triple(x, y, z), [2, 3])") == "true"
    assert kb.ask("kb_call(triple(x, y, z), [2, 3], FS)")["solutions"] == [{"FS": [1.0, 9.0]}]


# -- section 4: transaction time ----------------------------------------------------


def test_untell_ends_belief_and_as_of_sees_the_past(kb: KnowledgeBase) -> None:
    kb.tell("[triple(a, p, b), triple(a, p, c)]")
    before = time.time()
    time.sleep(0.01)
    kb.untell("triple(a, p, _)")
    assert truth(kb, "triple(a, p, b)") == "unknown"
    assert len(kb.ask("triple(a, p, X)", as_of=before)["solutions"]) == 2
    iso = time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime(before)) + f".{int(before % 1 * 1e6):06d}Z"
    assert len(kb.ask("triple(a, p, X)", as_of=iso)["solutions"]) == 2
    assert truth(kb, "triple(a, p, b)", as_of=before - 3600) == "unknown"


def test_terminology_changes_apply_to_the_next_query_and_to_as_of(kb: KnowledgeBase) -> None:
    kb.tell("[triple(i, rdf:type, sub), triple(sub, rdfs:subClassOf, sup)]")
    assert truth(kb, "has_type(i, sup)") == "true"
    t = time.time()
    time.sleep(0.01)
    kb.untell("triple(sub, rdfs:subClassOf, sup)")
    assert truth(kb, "has_type(i, sup)") == "unknown"
    assert truth(kb, "has_type(i, sup)", as_of=t) == "true"


# -- section 5: three values -----------------------------------------------------------


def test_negative_facts_make_atoms_false(kb: KnowledgeBase) -> None:
    kb.tell(r"\+ triple(gripper, holds, canister)")
    assert truth(kb, "triple(gripper, holds, canister)") == "false"
    assert truth(kb, r"\+ triple(gripper, holds, canister)") == "true"
    kb.tell("triple(gripper, holds, canister)")     # the newest tell wins
    assert truth(kb, "triple(gripper, holds, canister)") == "true"


def test_negative_type_through_superclass(kb: KnowledgeBase) -> None:
    kb.tell(r"[triple(bottle, rdfs:subClassOf, container), \+ has_type(x, container)]")
    assert truth(kb, "has_type(x, bottle)") == "false"


def test_disjoint_classes_refute_types(kb: KnowledgeBase) -> None:
    kb.tell("[triple(liquid, owl:disjointWith, solid), triple(water, rdfs:subClassOf, liquid),"
            " triple(ice, rdfs:subClassOf, solid), triple(sample, rdf:type, water)]")
    assert truth(kb, "has_type(sample, ice)") == "false"
    assert truth(kb, "has_type(sample, liquid)") == "true"
    assert truth(kb, "has_type(other, ice)") == "unknown"


def test_holds_adds_inverse_symmetric_transitive_and_chains(kb: KnowledgeBase) -> None:
    kb.tell("[triple(hasPart, owl:inverseOf, isPartOf), triple(kit, hasPart, canister),"
            " triple(near, rdf:type, owl:'SymmetricProperty'), triple(a, near, b),"
            " triple(inside, rdf:type, owl:'TransitiveProperty'), triple(x, inside, y), triple(y, inside, z),"
            " triple(uncle, owl:propertyChainAxiom, l1), triple(l1, rdf:first, parent), triple(l1, rdf:rest, l2),"
            " triple(l2, rdf:first, brother), triple(l2, rdf:rest, rdf:nil),"
            " triple(tom, parent, ann), triple(ann, brother, bob)]")
    assert truth(kb, "holds(canister, isPartOf, kit)") == "true"
    assert truth(kb, "triple(canister, isPartOf, kit)") == "unknown"   # triple/3 is RDFS only
    assert truth(kb, "holds(b, near, a)") == "true"
    assert truth(kb, "holds(x, inside, z)") == "true"
    assert values(kb, "holds(tom, uncle, X)", "X") == [{"@id": "bob"}]


def test_local_closure(kb: KnowledgeBase) -> None:
    kb.tell("[triple(kit, part, a), triple(kit, part, b), closed(triple(kit, part, _))]")
    assert truth(kb, "triple(kit, part, c)") == "false"
    assert truth(kb, "triple(kit, part, X), X = c") == "false"
    assert truth(kb, "triple(other, part, c)") == "unknown"


def test_a_comparison_after_an_open_pattern_is_unknown(kb: KnowledgeBase) -> None:
    """kit's parts are not closed, so an unknown other part could be c: not false."""
    kb.tell("[triple(kit, part, a), triple(kit, part, b)]")
    assert kb.ask("triple(kit, part, X)")["solutions"] == [{"X": {"@id": "a"}}, {"X": {"@id": "b"}}]
    assert truth(kb, "triple(kit, part, X), X == c") == "unknown"
    assert truth(kb, "triple(kit, part, X), X = c") == "unknown"
    assert truth(kb, "triple(kit, part, X), X @> c") == "unknown"
    assert kb.ask("triple(kit, part, X), X == b") == {"truth": "true", "solutions": [{"X": {"@id": "b"}}]}
    kb.tell("closed(triple(kit, part, _))")
    assert truth(kb, "triple(kit, part, X), X == c") == "false"
    assert truth(kb, "triple(kit, part, X), X @> c") == "false"


def test_functional_property_refutes_other_values(kb: KnowledgeBase) -> None:
    kb.tell("[triple(hasColor, rdf:type, owl:'FunctionalProperty'), triple(c1, hasColor, white)]")
    assert truth(kb, "triple(c1, hasColor, red)") == "false"
    assert truth(kb, "triple(c2, hasColor, red)") == "unknown"


def test_kleene_connectives(kb: KnowledgeBase) -> None:
    kb.tell(r"[triple(a, p, b), \+ triple(a, p, c)]")
    t, f, u = "triple(a, p, b)", "triple(a, p, c)", "triple(a, p, d)"
    assert truth(kb, f"({t}, {u})") == "unknown"
    assert truth(kb, f"({f}, {u})") == "false"
    assert truth(kb, f"({u}, {f})") == "false"
    assert truth(kb, f"({t} ; {u})") == "true"
    assert truth(kb, f"({f} ; {u})") == "unknown"
    assert truth(kb, f"({f} ; fail)") == "false"
    assert truth(kb, rf"\+ {u}") == "unknown"
    assert truth(kb, f"naf({u})") == "true"
    assert truth(kb, "X = 1, X > 2") == "false"


def test_explanations_name_the_facts(kb: KnowledgeBase) -> None:
    kb.tell(r"[triple(a, p, b), \+ triple(a, p, c)]")
    why = kb.ask("triple(a, p, b)", explain=True)["explanation"]
    assert why["truth"] == "true"
    assert why["because"][0]["fact"] == {"s": {"@id": "a"}, "p": {"@id": "p"}, "o": {"@id": "b"}}
    why = kb.ask("triple(a, p, c)", explain=True)["explanation"]
    assert "negative_fact" in why["because"][0]
    why = kb.ask("[triple(a, p, b), triple(a, q, z)]", explain=True)["explanation"]
    assert why["truth"] == "unknown"
    assert why["because"] == [{"missing": "triple(a, q, z)"}]


# -- section 7: projection ------------------------------------------------------------------


def test_new_iri_types_the_individual_and_is_unique(kb: KnowledgeBase) -> None:
    a = kb.tell("new_iri(X, tracebot:'Canister')")["bindings"]["X"]["@id"]
    b = kb.tell("new_iri(X, tracebot:'Canister')")["bindings"]["X"]["@id"]
    assert a != b
    assert truth(kb, f"has_type('{a}', tracebot:'Canister')") == "true"


def test_projecting_an_unbound_term_stores_nothing(kb: KnowledgeBase) -> None:
    before = kb.statistics()["facts"]
    with pytest.raises(QueryError) as err:
        kb.tell("[triple(a, b, c), triple(a, b, _)]")
    assert err.value.type == "instantiation_error"
    assert kb.statistics()["facts"] == before
    assert truth(kb, "triple(a, b, c)") == "unknown"


def test_non_projectable_goal_is_a_permission_error(kb: KnowledgeBase) -> None:
    with pytest.raises(QueryError) as err:
        kb.tell("subclass_of(a, b)")
    assert err.value.type == "permission_error"


def test_untell_negative_facts_and_closures(kb: KnowledgeBase) -> None:
    kb.tell(r"[\+ triple(a, p, b), closed(triple(k, q, _))]")
    kb.untell(r"[\+ triple(a, p, b), closed(triple(k, q, _))]")
    assert truth(kb, "triple(a, p, b)") == "unknown"
    assert truth(kb, "triple(k, q, z)") == "unknown"


def test_solution_limit_and_distinct_solutions(kb: KnowledgeBase) -> None:
    kb.tell("[" + ", ".join(f"triple(s, p, o{i})" for i in range(20)) + "]")
    assert len(kb.ask("triple(s, p, X)", limit=5)["solutions"]) == 5
    assert kb.ask("(triple(s, p, o1) ; triple(s, p, o1))")["solutions"] == [{}]
    assert kb.ask("triple(s, p, X)", limit=0) == {"truth": "true", "solutions": []}


@pytest.mark.parametrize("explain", [False, True])
def test_a_solution_found_twice_is_answered_once_in_its_first_place(kb: KnowledgeBase, explain) -> None:
    # o1 is told for p and for its sub-property q; without explanations the solutions are
    # collected as value lists, with them as pairs with their support: the same answer.
    kb.tell("[triple(q, rdfs:subPropertyOf, p), triple(s, p, o1), triple(s, q, o1), triple(s, p, o2)]")
    reply = kb.ask("(member(X, [o2, o2]) ; triple(s, p, X))", explain=explain)
    assert reply["solutions"] == [{"X": {"@id": "o2"}}, {"X": {"@id": "o1"}}]
    assert kb.ask("triple(s, p, X)", limit=1, explain=explain)["solutions"] == [{"X": {"@id": "o1"}}]


def test_an_ask_stops_evaluating_at_its_limit() -> None:
    with KnowledgeBase(time_limit=0.5) as kb:
        stops_at_its_limit(kb)


def stops_at_its_limit(kb: KnowledgeBase) -> None:
    # Past the 50th solution the only way on runs forever: an ask that evaluated every solution
    # before cutting at its limit would end in time_limit_exceeded instead.
    kb.tell("[" + ", ".join(f"triple(s{i}, p, 7)" for i in range(200)) + "]")
    endless = "(between(1, inf, _), fail)"
    reply = kb.ask(f"(triple(S, p, 7) ; {endless})", limit=50)
    assert reply["truth"] == "true" and len(reply["solutions"]) == 50
    # Duplicates among the first solutions are evaluated again with distinct/2, which stops too.
    reply = kb.ask(f"(member(X, [1, 1, 2, 3]) ; {endless})", limit=3)
    assert reply["solutions"] == [{"X": 1}, {"X": 2}, {"X": 3}]
    with pytest.raises(QueryError) as err:  # the endless branch is reached when the limit asks for it
        kb.ask(f"(member(X, [1, 2]) ; {endless})", limit=3)
    assert err.value.type == "time_limit_exceeded"


# -- ontologies ------------------------------------------------------------------------------


def test_ontology_triples_are_facts_with_the_universal_scope(tmp_path) -> None:
    ttl = tmp_path / "mini.ttl"
    ttl.write_text(
        "@prefix ex: <http://example.org/> .\n"
        "@prefix rdfs: <http://www.w3.org/2000/01/rdf-schema#> .\n"
        "ex:Canister rdfs:subClassOf ex:Container .\n"
        "ex:c1 a ex:Canister ; ex:volume \"2.5\"^^<http://www.w3.org/2001/XMLSchema#decimal> .\n"
    )
    with KnowledgeBase(ontologies=[ttl]) as kb:
        assert truth(kb, "has_type(ex:c1, ex:'Container')") == "true"
        assert truth(kb, "triple(ex:c1, ex:volume, 2.5) during [0, 1.0e12]") == "true"


def test_a_false_class_definition_refutes_membership(tmp_path) -> None:
    ttl = tmp_path / "defs.ttl"
    ttl.write_text(
        "@prefix owl: <http://www.w3.org/2002/07/owl#> .\n"
        "@prefix ex: <http://example.org/> .\n"
        "ex:Free owl:equivalentClass [ a owl:Class ; owl:intersectionOf ( ex:State\n"
        "    [ a owl:Class ; owl:complementOf ex:Holding ] ) ] .\n")
    with KnowledgeBase(ontologies=[ttl]) as kb:
        kb.tell("[has_type(ex:s1, ex:'State'), has_type(ex:s1, ex:'Holding'), has_type(ex:s2, ex:'State')]")
        why = kb.ask("has_type(ex:s1, ex:'Free')", explain=True)
        assert why["truth"] == "false"
        assert {"definition": {"@id": "http://example.org/Free"}} in why["explanation"]["because"]
        assert truth(kb, "has_type(ex:s2, ex:'Free')") == "unknown"   # Holding is not known either way
