"""Real ontologies from ../shared told as facts: SOMA and DUL as users load them."""

from __future__ import annotations

from pathlib import Path

import pytest

from tracekb.kb import KnowledgeBase

EXTERNAL = Path(__file__).resolve().parents[2] / "shared" / "ontologies" / "external"

SOMA = EXTERNAL / "soma" / "SOMA.owl"
TRACEBOT = EXTERNAL / "tracebot-naivphys4rp" / "TraceBotOntology.owl"
DUL = EXTERNAL / "soma" / "DUL.owl"

pytestmark = pytest.mark.skipif(
    not (SOMA.is_file() and DUL.is_file()),
    reason=f"SOMA/DUL not found under {EXTERNAL} (../shared beside the checkout)",
)


def test_soma_and_dul_load_as_facts_with_their_terminology() -> None:
    with KnowledgeBase(ontologies=[DUL, SOMA]) as kb:
        assert kb.statistics()["current_facts"] > 8000
        # SOMA models Grasping as a task, not as an action.
        assert kb.ask("subclass_of(soma:'Grasping', dul:'Task')")["truth"] == "true"
        assert kb.ask("subclass_of(soma:'Grasping', dul:'Action')")["truth"] == "false"
        act = kb.tell("[new_iri(A, soma:'PhysicalAction'), executes_task(A, T), new_iri(T, soma:'Grasping')]")
        action = act["bindings"]["A"]["@id"]
        assert kb.ask("is_action(X)")["solutions"] == [{"X": {"@id": action}}]
        assert kb.ask("executes_task(X, T), has_type(T, dul:'Task')")["truth"] == "true"
        # The individuals are the named ones (and the action told): no class, property or axiom.
        individuals = {s["X"]["@id"] for s in kb.ask("is_individual(X)", limit=100_000)["solutions"]}
        named = {s["X"]["@id"] for s in kb.ask("has_type(X, owl:'NamedIndividual')", limit=100_000)["solutions"]}
        assert named and individuals - {action, act["bindings"]["T"]["@id"]} == named
        assert kb.ask("is_individual(soma:'Grasping')")["truth"] == "false"


def test_reloading_the_same_ontology_adds_nothing(data_dir) -> None:
    with KnowledgeBase(data_dir=data_dir, ontologies=[DUL]) as kb:
        first = kb.statistics()
    with KnowledgeBase(data_dir=data_dir, ontologies=[DUL]) as kb:
        again = kb.statistics()
    assert again["facts"] == first["facts"] and again["tx"] == first["tx"]


@pytest.mark.skipif(not TRACEBOT.is_file(), reason=f"{TRACEBOT} not found")
def test_tracebot_swrl_rules_and_class_definitions_are_stored_and_replayed(data_dir) -> None:
    with KnowledgeBase(data_dir=data_dir, ontologies=[TRACEBOT]) as kb:
        labels = sorted({s["L"] for s in kb.ask("swrl_rule(L, _, _)")["solutions"]})
        assert labels == ["Affordance:Graspability", "PostCondition:Grab", "Precondition:Grab"]
        feasible = kb.ask('swrl_rule("Precondition:Grab", triple(A, tracebot:is_feasible, V), B)')
        assert feasible["truth"] == "true" and feasible["solutions"][0]["V"] is True
        assert kb.ask("class_definition(tracebot:'ContainsNoGraspedObject', E)")["truth"] == "true"
    (data_dir / "snapshot.kbs").unlink()
    with KnowledgeBase(data_dir=data_dir, ontologies=[TRACEBOT]) as kb:
        assert len(kb.ask("swrl_rule(L, H, _)")["solutions"]) == 7


@pytest.mark.skipif(not TRACEBOT.is_file(), reason=f"{TRACEBOT} not found")
def test_tracebot_defects_give_one_warning_each_and_a_usable_ontology() -> None:
    with KnowledgeBase() as kb:
        warnings = kb.load_ontology(TRACEBOT)["warnings"]
        assert any("Grab -> Grasp" in w or "Grasp -> Grab" in w for w in warnings)
        assert any("Detect -> Locate" in w or "Locate -> Detect" in w for w in warnings)
        assert sum("2002/07/XMLSchema#float" in w for w in warnings) == 1
        assert len(warnings) == 3
        # The cycle makes the classes equivalent, and nothing loops.
        assert kb.ask("subclass_of(tracebot:'Grab', tracebot:'Grasp')")["truth"] == "true"
        assert kb.ask("subclass_of(tracebot:'Grasp', tracebot:'Grab')")["truth"] == "true"
        # The misspelled datatype is read as XSD's float.
        assert kb.ask("triple(P, rdfs:range, xsd:float)")["truth"] == "true"


def test_imports_resolve_to_local_files() -> None:
    with KnowledgeBase() as kb:
        loaded = kb.load_ontology(SOMA)           # SOMA.owl imports DUL.owl, found beside it
        assert not [w for w in loaded["warnings"] if "owl:imports" in w]
        assert kb.ask("subclass_of(dul:'Action', dul:'Event')")["truth"] == "true"
        assert kb.load_ontology(DUL)["changes"] == 0   # already told through the import


def test_an_import_without_a_local_file_is_a_warning(tmp_path) -> None:
    ttl = tmp_path / "importer.ttl"
    ttl.write_text("@prefix owl: <http://www.w3.org/2002/07/owl#> .\n"
                   "<http://example.org/me> owl:imports <http://example.org/elsewhere.owl> .\n")
    with KnowledgeBase() as kb:
        warnings = kb.load_ontology(ttl)["warnings"]
    assert any("http://example.org/elsewhere.owl" in w and "not loaded" in w for w in warnings)
