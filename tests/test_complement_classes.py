"""Complement classes refute types (QUERY_LANGUAGE.md section 5: "a disjoint or complement
class of a known type").

`C ⊑ ¬D` and `C ≡ ¬D` make C and D disjoint, so an individual known to be in one is not in
the other, whichever of the two is known.  KnowRob's swrl.owl has both forms: `Car ⊑
¬dul:Person` (with `RedCar a Car`) and `Child ≡ ¬Adult`.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from tracekb.kb import KnowledgeBase

KNOWROB = Path(__file__).resolve().parents[2] / "shared" / "ontologies" / "external" / "knowrob-test"
SWRL_OWL = KNOWROB / "swrl.owl"
NS = "http://knowrob.org/kb/swrl_test#"


def t(local: str) -> str:
    return f"'{NS}{local}'"


@pytest.fixture
def swrl_kb():
    if not SWRL_OWL.is_file():
        pytest.skip(f"KnowRob's swrl.owl not found under {KNOWROB} (../shared beside the checkout)")
    with KnowledgeBase(ontologies=[SWRL_OWL]) as base:
        yield base


def test_a_sub_class_of_a_complement_refutes_the_complemented_class(swrl_kb) -> None:
    reply = swrl_kb.ask(f"instance_of({t('RedCar')}, dul:'Person')", explain=True)
    assert reply["truth"] == "false", reply
    assert {"item": f"disjoint(dul:'Person', '{NS}Car')"} in reply["explanation"]["because"]


def test_an_equivalence_to_a_complement_refutes_the_complemented_class(swrl_kb) -> None:
    assert swrl_kb.ask(f"instance_of({t('Rex')}, {t('Adult')})")["truth"] == "unknown"
    swrl_kb.tell(f"instance_of({t('Rex')}, {t('Child')})")
    assert swrl_kb.ask(f"instance_of({t('Rex')}, {t('Adult')})")["truth"] == "false"
    assert swrl_kb.ask(f"has_type({t('Rex')}, {t('Adult')})")["truth"] == "false"


def test_the_implied_disjointness_refutes_either_way(swrl_kb) -> None:
    # A known Person is not a Car; a known Adult is not a Child (its definition says so too).
    assert swrl_kb.ask(f"instance_of({t('Fred')}, {t('Car')})")["truth"] == "false"
    swrl_kb.tell(f"instance_of({t('Lea')}, {t('Adult')})")
    assert swrl_kb.ask(f"instance_of({t('Lea')}, {t('Child')})")["truth"] == "false"
    # Nothing is known of Fred's age: neither Adult nor Child is decided.
    assert swrl_kb.ask(f"instance_of({t('Fred')}, {t('Adult')})")["truth"] == "unknown"
    assert swrl_kb.ask(f"instance_of({t('Fred')}, {t('Child')})")["truth"] == "unknown"


def test_disjoint_with_answers_the_implied_disjointness(swrl_kb) -> None:
    for a, b in ((t("Car"), "dul:'Person'"), ("dul:'Person'", t("Car")),
                 (t("Child"), t("Adult")), (t("Adult"), t("Child"))):
        assert swrl_kb.ask(f"disjoint_with({a}, {b})")["truth"] == "true", (a, b)
    assert swrl_kb.ask(f"disjoint_with({t('Car')}, {t('Adult')})")["truth"] == "false"


def test_complements_refute_through_sub_classes_and_equivalent_class_either_side(tmp_path) -> None:
    ttl = tmp_path / "complements.ttl"
    ttl.write_text(
        "@prefix owl: <http://www.w3.org/2002/07/owl#> .\n"
        "@prefix rdfs: <http://www.w3.org/2000/01/rdf-schema#> .\n"
        "@prefix ex: <http://example.org/c#> .\n"
        "ex:Tool rdfs:subClassOf [ a owl:Class ; owl:complementOf ex:Liquid ] .\n"
        "ex:Gripper rdfs:subClassOf ex:Tool .\n"
        "ex:Water rdfs:subClassOf ex:Liquid .\n"
        "[ a owl:Class ; owl:complementOf ex:Open ] owl:equivalentClass ex:Closed .\n")
    with KnowledgeBase(ontologies=[ttl]) as kb:
        kb.tell("[has_type(ex:g, ex:'Gripper'), has_type(ex:w, ex:'Water'), has_type(ex:lid, ex:'Closed')]")
        assert kb.ask("has_type(ex:g, ex:'Water')")["truth"] == "false"     # sub-classes of both sides
        assert kb.ask("has_type(ex:w, ex:'Tool')")["truth"] == "false"
        assert kb.ask("has_type(ex:lid, ex:'Open')")["truth"] == "false"     # equivalence written the other way
        assert kb.ask("has_type(ex:g, ex:'Open')")["truth"] == "unknown"
