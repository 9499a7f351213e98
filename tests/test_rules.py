"""SWRL rules and class definitions evaluated three-valued: the report's grasp example.

TraceBotOntology.owl's Precondition:Grab (figures 6.4 and 6.6 of the report) with the
canister, fluent, state and action of figures 6.7-6.10 told.  ContainsNoGraspedObject is
defined with `has_fluent some (about exactly 1 GraspableObject and ...)`: in an open world
one known `about` value does not make "exactly one", so the tactile client also tells that
the fluent's `about` values are complete (`closed(triple(Fluent, tracebot:about, _))`).
"""

from __future__ import annotations

from pathlib import Path

import pytest
from answers import explained

from tracekb.kb import KnowledgeBase

TRACEBOT = (Path(__file__).resolve().parents[2] / "shared" / "ontologies" / "external"
            / "tracebot-naivphys4rp" / "TraceBotOntology.owl")

pytestmark = pytest.mark.skipif(not TRACEBOT.is_file(), reason=f"{TRACEBOT} not found")

CANISTER = """[has_type(tracebot:scn1FrG_Canister, tracebot:'Canister'),
  triple(tracebot:scn1FrG_Canister, tracebot:is_graspable, 'true'^^xsd:boolean),
  triple(tracebot:scn1FrG_Canister, tracebot:has_param_id, 0)]"""
FLUENT = """[has_type(tracebot:scn1FrG_Fluent, tracebot:'StateFluent'),
  triple(tracebot:scn1FrG_Fluent, tracebot:about, tracebot:scn1FrG_Canister),
  closed(triple(tracebot:scn1FrG_Fluent, tracebot:about, _)),
  triple(tracebot:scn1FrG_Fluent, tracebot:has_fluent_type, "Free_graspable"),
  triple(tracebot:scn1FrG_Fluent, tracebot:has_truth_value, 'true'^^xsd:boolean)]"""
STATE = """[has_type(tracebot:'CurrentState', tracebot:'State'),
  triple(tracebot:'CurrentState', tracebot:has_fluent, tracebot:scn1FrG_Fluent)]"""
ACTION = """[has_type(tracebot:scn1FrG_Grab, tracebot:'Grab'),
  triple(tracebot:scn1FrG_Grab, tracebot:has_parameter, tracebot:scn1FrG_Canister)]"""


@pytest.fixture(scope="module")
def kb():
    with KnowledgeBase(ontologies=[TRACEBOT]) as base:
        for told in (CANISTER, FLUENT, STATE, ACTION):
            base.tell(told)
        yield base


def test_affordance_rule_derives_graspability(kb: KnowledgeBase) -> None:
    kb.tell("[has_type(tracebot:test_box, tracebot:'Object'),"
            " triple(tracebot:test_box, tracebot:is_graspable, 'true'^^xsd:boolean)]")
    reply = explained(kb, "has_type(tracebot:test_box, tracebot:'GraspableObject')")
    assert reply["truth"] == "true"
    assert {"rule": "Affordance:Graspability"} in reply["explanation"]["because"]


def test_class_definition_makes_the_state_contain_no_grasped_object(kb: KnowledgeBase) -> None:
    assert kb.ask("has_type(tracebot:'CurrentState', tracebot:'ContainsNoGraspedObject')")["truth"] == "true"


def test_grab_is_feasible_then_unknown_when_the_fluent_is_retracted(kb: KnowledgeBase) -> None:
    reply = explained(kb, "is_feasible(tracebot:scn1FrG_Grab)")
    assert reply["truth"] == "true"
    assert {"rule": "Precondition:Grab"} in reply["explanation"]["because"]
    kb.untell("[triple(tracebot:scn1FrG_Fluent, _, _), triple(tracebot:'CurrentState', tracebot:has_fluent, _)]")
    reply = explained(kb, "is_feasible(tracebot:scn1FrG_Grab)")
    assert reply["truth"] == "unknown"  # figure 6.13: undecidable, not "no"
    missing = [item["missing"] for item in reply["explanation"]["because"]
               if item.get("rule") == "Precondition:Grab" and "missing" in item]
    assert "triple(_, tracebot:about, tracebot:scn1FrG_Canister)" in missing, missing


def test_verification_predicates_are_two_sided_for_told_values(kb: KnowledgeBase) -> None:
    kb.tell("triple(tracebot:other_Grab, tracebot:is_feasible, 'false'^^xsd:boolean)")
    assert kb.ask("is_feasible(tracebot:other_Grab)")["truth"] == "false"
    assert kb.ask("is_successful(tracebot:other_Grab)")["truth"] == "unknown"

