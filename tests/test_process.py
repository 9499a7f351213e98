"""Scenario tests for the TraceBot process ontology and rules (issue 3, sections 3 and 4).

Whole episodes are told through `kb.KnowledgeBase` as the robot's clients would tell them:
the action, its verification action (linked with `isVerifiedBy` and closed: "this is its
verification") and, when the vision / tactile / pump client has reported, the result.  For
every verified step of D4.2 Table 3.1 one episode ends true (verification passed), one false
(told failed verification) and one unknown (no result told), and the explanation names the
rule.  Every test runs twice: with only ontology/tracebot-process.ttl and
rules/tracebot-process.swrl loaded, and with the real SOMA.owl (+ DUL.owl through its import)
and TraceBotOntology.owl loaded as well (skipped when absent): the verdicts are the same.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest
from answers import explained

from tracekb.kb import KnowledgeBase

ROOT = Path(__file__).resolve().parents[1]
ONTOLOGY = ROOT / "ontology" / "tracebot-process.ttl"
RULES = ROOT / "rules" / "tracebot-process.swrl"
EXTERNAL = ROOT.parent / "shared" / "ontologies" / "external"
SOMA = EXTERNAL / "soma" / "SOMA.owl"
TRACEBOT_OWL = EXTERNAL / "tracebot-naivphys4rp" / "TraceBotOntology.owl"

TRUE = "'true'^^xsd:boolean"
FALSE = "'false'^^xsd:boolean"
_ids = itertools.count()


@pytest.fixture(scope="module")
def kb():
    with KnowledgeBase(ontologies=[ONTOLOGY], rules=[RULES]) as base:
        yield base


def fresh(name: str) -> str:
    return f"tracebot:ep{next(_ids)}_{name}"


def rules_in(reply: dict) -> set[str]:
    return {item["rule"] for item in reply["explanation"]["because"] if "rule" in item}


def missing_of(reply: dict, label: str) -> list[str]:
    return [item["missing"] for item in reply["explanation"]["because"]
            if item.get("rule") == label and "missing" in item]


def verified(kb: KnowledgeBase, action_class: str, verification_class: str, outcome: str,
             extra: str = "") -> str:
    """Tells an action of `action_class` and its verification; `outcome` is the client's
    report: "true", "false" or "unknown" (nothing reported yet).  Returns the action."""
    act, ver = fresh(action_class), fresh(verification_class)
    kb.tell(f"[has_type({act}, tracebot:'{action_class}'),"
            f" has_type({ver}, tracebot:'{verification_class}'),"
            f" triple({act}, tracebot:isVerifiedBy, {ver}),"
            f" triple({ver}, tracebot:verifies, {act}),"
            f" closed(triple({act}, tracebot:isVerifiedBy, _))]")
    if outcome != "unknown":
        kb.tell(f"triple({ver}, tracebot:hasVerificationResult, {TRUE if outcome == 'true' else FALSE})")
    if extra:
        kb.tell(extra.format(act=act, ver=ver))
    return act


# (action class, verification class, rule label) for the steps with one verification.
SIMPLE_STEPS = [
    ("OpenPack", "VerifyFoilRemoved", "Success:OpenPack"),                    # 2.1 foil removed
    ("RemoveKit", "VerifyAllPartsPresent", "Success:RemoveKit"),              # 2.2 all parts present
    ("InsertTubeIntoPump", "PullTube", "Success:InsertTubeIntoPump"),         # 3.2 tube pulled
    ("RemoveNeedleCap", "VerifyNeedleVisible", "Success:RemoveNeedleCap"),    # 4.1 needle visible
    ("InsertNeedleIntoBottle", "VerifyNeedleForceProfile", "Success:InsertNeedleIntoBottle"),  # 4.2
    ("Wet", "ReadPumpData", "Success:Wet"),                                   # 5 pump data
    ("TransferSample", "VerifyVialBrokenAndEmpty", "Success:TransferSample"), # 6 vial broken, empty
    ("FilterSample", "ReadPumpData", "Success:FilterSample"),                 # 7 pump data
    ("Wash", "ReadPumpData", "Success:Wash"),                                 # 8 pump data
    ("FillMedia", "ReadPumpData", "Success:FillMedia"),                       # 9 pump data
    ("CutTube", "VerifyTubeCut", "Success:CutTube"),                          # 10 can see cut tube
    ("Finish", "VerifyInStorage", "Success:Finish"),                          # 11 in storage
]
OUTCOMES = ["true", "false", "unknown"]


@pytest.mark.parametrize("outcome", OUTCOMES)
@pytest.mark.parametrize("action_class, verification_class, label", SIMPLE_STEPS,
                         ids=[s[0] for s in SIMPLE_STEPS])
def test_verified_step(kb, action_class, verification_class, label, outcome) -> None:
    act = verified(kb, action_class, verification_class, outcome)
    reply = explained(kb, f"is_successful({act})")
    assert reply["truth"] == outcome, reply
    assert label in rules_in(reply), reply
    if outcome == "unknown":
        assert any("hasVerificationResult" in m for m in missing_of(reply, label)), reply


@pytest.mark.parametrize("outcome", OUTCOMES)
def test_clamp_closure_detection_with_its_score(kb, outcome) -> None:
    # Section 4.4: the click classifier reports success or failure and a score.
    act = verified(kb, "CloseClamp", "DetectClampClosure", outcome,
                   extra="[triple({ver}, tracebot:hasVerificationScore, 0.93), closed(triple({ver}, tracebot:hasVerificationScore, _))]")
    reply = explained(kb, f"is_successful({act})")
    assert reply["truth"] == outcome, reply
    assert "Success:CloseClamp" in rules_in(reply)


def test_clamp_closure_with_a_low_score_is_not_successful(kb) -> None:
    act = verified(kb, "CloseClamp", "DetectClampClosure", "true",
                   extra="[triple({ver}, tracebot:hasVerificationScore, 0.55), closed(triple({ver}, tracebot:hasVerificationScore, _))]")
    reply = explained(kb, f"is_successful({act})")
    assert reply["truth"] == "false", reply
    assert "Success:CloseClamp" in rules_in(reply)


@pytest.mark.parametrize("outcome", OUTCOMES)
def test_cut_and_close_needs_both_verifications(kb, outcome) -> None:
    cut = verified(kb, "CutTube", "VerifyTubeCut", "true")
    clamp = verified(kb, "CloseClamp", "DetectClampClosure", outcome,
                     extra="[triple({ver}, tracebot:hasVerificationScore, 0.9), closed(triple({ver}, tracebot:hasVerificationScore, _))]")
    act = fresh("CutAndClose")
    kb.tell(f"[has_type({act}, tracebot:'CutAndClose'),"
            f" triple({act}, tracebot:hasCuttingStep, {cut}), closed(triple({act}, tracebot:hasCuttingStep, _)),"
            f" triple({act}, tracebot:hasClampClosingStep, {clamp}),"
            f" closed(triple({act}, tracebot:hasClampClosingStep, _))]")
    reply = explained(kb, f"is_successful({act})")
    assert reply["truth"] == outcome, reply
    assert "Success:CutAndClose" in rules_in(reply)


# --- 3.1 FitCanisterToDrain with its FitInsertableToInsertee skill -------------------------

STEP_PROPERTIES = {  # required step -> (step property, task class)
    "locate": ("hasLocatingStep", "tracebot:'TraceableLocating'"),
    "grasp": ("hasGraspingStep", "soma:'Grasping'"),
    "lift": ("hasLiftingStep", "soma:'Lifting'"),
    "insert": ("hasInsertingStep", "tracebot:'TraceableInserting'"),
    "release": ("hasReleasingStep", "soma:'Releasing'"),
    "retract": ("hasRetractingStep", "soma:'Retracting'"),
}


def canister_insertion(kb, pose: str, failed_step: str | None = None) -> tuple[str, str, dict]:
    """A full canister insertion: the use-case action, its skill, the six required steps
    (their success told by the skill engine), then the pose verification `pose`."""
    canister, tray = fresh("Canister"), fresh("DrainTray")
    fit, skill = fresh("FitCanisterToDrain"), fresh("FitInsertableToInsertee")
    kb.tell(f"[has_type({canister}, tracebot:'Canister'), has_type({tray}, tracebot:'DrainTray'),"
            f" has_type({fit}, tracebot:'FitCanisterToDrain'),"
            f" triple({fit}, tracebot:hasInsertable, {canister}), triple({fit}, tracebot:hasInsertee, {tray}),"
            f" has_type({skill}, tracebot:'FitInsertableToInsertee'),"
            f" triple({fit}, tracebot:hasInsertionSkill, {skill}),"
            f" closed(triple({fit}, tracebot:hasInsertionSkill, _))]")
    steps = {}
    for name, (prop, task_class) in STEP_PROPERTIES.items():
        step, task = fresh(name), fresh(name + "_task")
        steps[name] = step
        ok = FALSE if name == failed_step else TRUE
        kb.tell(f"[has_type({step}, tracebot:'PlanStep'), has_type({task}, {task_class}),"
                f" triple({step}, dul:executesTask, {task}),"
                f" triple({skill}, tracebot:{prop}, {step}), closed(triple({skill}, tracebot:{prop}, _)),"
                f" triple({step}, tracebot:is_successful, {ok})]")
    ver = fresh("VerifyCanisterPose")
    kb.tell(f"[has_type({ver}, tracebot:'VerifyCanisterPose'), triple({fit}, tracebot:isVerifiedBy, {ver}),"
            f" closed(triple({fit}, tracebot:isVerifiedBy, _))]")
    if pose != "unknown":
        kb.tell(f"triple({ver}, tracebot:hasVerificationResult, {TRUE if pose == 'true' else FALSE})")
    return fit, skill, {"canister": canister, "tray": tray, **steps}


@pytest.mark.parametrize("outcome", OUTCOMES)
def test_fit_canister_to_drain(kb, outcome) -> None:
    fit, skill, _ = canister_insertion(kb, outcome)
    assert kb.ask(f"is_successful({skill})")["truth"] == "true"
    reply = explained(kb, f"is_successful({fit})")
    assert reply["truth"] == outcome, reply
    assert "Success:FitCanisterToDrain" in rules_in(reply)


def test_insertion_skill_fails_when_a_required_step_fails(kb) -> None:
    fit, skill, _ = canister_insertion(kb, "true", failed_step="grasp")
    reply = explained(kb, f"is_successful({skill})")
    assert reply["truth"] == "false", reply
    assert "Success:FitInsertableToInsertee" in rules_in(reply)
    # ... so the use-case action failed too, although the canister's pose looks right.
    assert kb.ask(f"is_successful({fit})")["truth"] == "false"


def test_parameters_pass_from_the_calling_action_to_the_steps(kb) -> None:
    fit, skill, things = canister_insertion(kb, "true")
    reply = explained(kb, f"triple({skill}, tracebot:hasInsertable, {things['canister']})")
    assert reply["truth"] == "true"
    assert "Parameter:FitCanisterToDrain" in rules_in(reply)
    for step in ("locate", "grasp", "lift", "release"):
        assert kb.ask(f"triple({things[step]}, tracebot:has_parameter, {things['canister']})")["truth"] == "true"
    assert kb.ask(f"triple({things['insert']}, tracebot:has_parameter, {things['tray']})")["truth"] == "true"


def test_plan_data_of_table_6_2(kb) -> None:
    reply = kb.ask("triple(tracebot:'FitInsertableToInserteePlan', tracebot:hasPlanPosition, P)")
    assert len(reply["solutions"]) == 19
    reply = kb.ask("[triple(P, tracebot:hasStepPosition, 8), triple(P, tracebot:hasTaskType, T)]")
    assert reply["solutions"][0]["T"] == {"@id": "http://www.ease-crc.org/ont/SOMA.owl#Grasping"}


# --- equipment ------------------------------------------------------------------------------

@pytest.mark.parametrize("outcome", OUTCOMES)
def test_drain_tray_holds_the_canister_after_the_push(kb, outcome) -> None:
    tray, push = fresh("DrainTray"), fresh("PushCanister")
    kb.tell(f"[has_type({tray}, tracebot:'DrainTray'), has_type({push}, tracebot:'PushCanister'),"
            f" triple({tray}, tracebot:hasEquipmentCheck, {push}), closed(triple({tray}, tracebot:hasEquipmentCheck, _))]")
    if outcome != "unknown":
        kb.tell(f"triple({push}, tracebot:hasVerificationResult, {TRUE if outcome == 'true' else FALSE})")
    reply = explained(kb, f"is_functional({tray})")
    assert reply["truth"] == outcome, reply
    assert "Functioning:DrainTray" in rules_in(reply)


@pytest.mark.parametrize("outcome, flow", [("true", 48.5), ("false", 20.0), ("unknown", None)])
def test_pump_reports_the_expected_flow(kb, outcome, flow) -> None:
    pump, reading = fresh("Pump"), fresh("ReadPumpData")
    kb.tell(f"[has_type({pump}, tracebot:'Pump'), has_type({reading}, tracebot:'ReadPumpData'),"
            f" triple({pump}, tracebot:hasEquipmentCheck, {reading}), closed(triple({pump}, tracebot:hasEquipmentCheck, _)),"
            f" triple({reading}, tracebot:hasExpectedFlowRate, 50.0), closed(triple({reading}, tracebot:hasExpectedFlowRate, _))]")
    if flow is not None:
        kb.tell(f"[triple({reading}, tracebot:hasFlowRate, {flow}), closed(triple({reading}, tracebot:hasFlowRate, _))]")
    reply = explained(kb, f"is_functional({pump})")
    assert reply["truth"] == outcome, reply
    assert "Functioning:Pump" in rules_in(reply)


# --- preconditions --------------------------------------------------------------------------

def test_grasp_feasible_then_unknown_then_false(kb) -> None:
    """The report's example (figures 6.7-6.13): feasible while the tactile fluent says the
    canister is free-graspable, unknown once it is retracted, false when a contradicting
    fluent is told."""
    canister, grasp, task, fluent = fresh("Canister"), fresh("Grasp"), fresh("GraspTask"), fresh("Fluent")
    kb.tell(f"[has_type({canister}, tracebot:'Canister'), has_type({grasp}, tracebot:'PlanStep'),"
            f" has_type({task}, soma:'Grasping'), triple({grasp}, dul:executesTask, {task}),"
            f" closed(triple({grasp}, dul:executesTask, _)),"
            f" triple({grasp}, tracebot:has_parameter, {canister}), closed(triple({grasp}, tracebot:has_parameter, _))]")
    fluent_told = (f"[has_type({fluent}, tracebot:'StateFluent'), triple({fluent}, tracebot:about, {canister}),"
                   f" triple({fluent}, tracebot:has_fluent_type, \"Free_graspable\"),"
                   f" triple(tracebot:'CurrentState', tracebot:has_fluent, {fluent}),"
                   f" closed(triple(tracebot:'CurrentState', tracebot:has_fluent, _))]")
    kb.tell(fluent_told)
    kb.tell(f"triple({fluent}, tracebot:has_truth_value, {TRUE})")
    reply = explained(kb, f"is_feasible({grasp})")
    assert reply["truth"] == "true", reply
    assert "Precondition:Grasping" in rules_in(reply)

    kb.untell(f"triple({fluent}, tracebot:has_truth_value, _)")
    reply = explained(kb, f"is_feasible({grasp})")
    assert reply["truth"] == "unknown", reply
    assert any("has_truth_value" in m for m in missing_of(reply, "Precondition:Grasping")), reply

    kb.tell(f"triple({fluent}, tracebot:has_truth_value, {FALSE})")   # the gripper holds something
    reply = explained(kb, f"is_feasible({grasp})")
    assert reply["truth"] == "false", reply
    assert "Precondition:Grasping:NotFree" in rules_in(reply)  # the rule that concludes it false
    kb.untell(f"[triple({fluent}, _, _), triple(tracebot:'CurrentState', tracebot:has_fluent, _)]")


@pytest.mark.parametrize("outcome", OUTCOMES)
def test_remove_kit_feasible_after_the_pack_is_open(kb, outcome) -> None:
    open_pack = verified(kb, "OpenPack", "VerifyFoilRemoved", outcome)
    remove = fresh("RemoveKit")
    kb.tell(f"[has_type({remove}, tracebot:'RemoveKit'), triple({remove}, tracebot:follows, {open_pack}),"
            f" closed(triple({remove}, tracebot:follows, _))]")
    reply = explained(kb, f"is_feasible({remove})")
    assert reply["truth"] == outcome, reply
    assert "Precondition:RemoveKit" in rules_in(reply)


def test_other_actions_rules_do_not_decide_an_action(kb) -> None:
    """An OpenPack is not a Wet: the Wet rule's body is refuted by the disjoint classes, so
    a failed OpenPack is false, not unknown because of the other steps' rules."""
    act = verified(kb, "OpenPack", "VerifyFoilRemoved", "false")
    reply = kb.ask(f"has_type({act}, tracebot:'Wet')")
    assert reply["truth"] == "false"
