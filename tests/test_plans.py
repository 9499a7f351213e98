"""Executed episodes checked against the canister-insertion plan (issue 16, item 7).

A real `tracekb serve` (the bundled process ontology and rules) records each episode through
the real client: `KBClient.episode` and `ep.traceable(...)`, one traced action per step of
FitInsertableToInserteePlan (D4.2 Table 6.2, 19 positions), its parameters as the action's
named input parameters and the grasp planning's poses as its outputs. Then
`plan_conforms/2`, the deviation predicates and `plan_succeeded/2` are asked over HTTP, for
a conforming run and for each deviation, true, false and unknown.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest
from server import Server
from test_process import SOMA, TRACEBOT_OWL

from tracekb.client import IRI, Episode, KBClient, KBError, soma, tracebot

ADMIN = "plans-admin-token-0123456789abcdef"
PLAN = "tracebot:'FitInsertableToInserteePlan'"
CANISTER, OTHER_CANISTER, TRAY = tracebot.canister_1, tracebot.canister_2, tracebot.drain_tray_1
APPROACH, GRASP = "[0.4, 0.1, 0.3]", "[0.4, 0.1, 0.2]"

# Table 6.2: (task class, the parameters the position takes) in plan order.
STEPS: list[tuple[IRI, tuple[str, ...]]] = [
    (soma.ParkingArms, ()),
    (tracebot.TraceablePickingUp, ("insertable",)),
    (soma.SettingGripper, ()),
    (tracebot.TraceableLocating, ("insertable",)),
    (tracebot.PlanningGrasp, ()),                       # produces approach_pose, grasp_pose
    (soma.Reaching, ("approach_pose",)),
    (soma.Reaching, ("grasp_pose",)),
    (soma.Grasping, ("insertable",)),
    (soma.Lifting, ("approach_pose", "insertable")),
    (tracebot.TraceableInserting, ("insertable", "insertee")),
    (tracebot.TraceableLocating, ("insertee",)),
    (tracebot.PlanningInsertion, ()),
    (tracebot.PlanningRetraction, ()),
    (soma.Delivering, ("insertable", "insertee")),
    (tracebot.TraceableInserting, ("insertable", "insertee")),
    (soma.Orienting, ("insertable",)),
    (soma.Releasing, ("insertable",)),
    (soma.Retracting, ()),
    (soma.ParkingArms, ()),
]
VALUES = {"insertable": CANISTER, "insertee": TRAY, "approach_pose": APPROACH, "grasp_pose": GRASP}


def position(n: int) -> str:
    return f"tracebot:'FIIP{n:02d}'"


@pytest.fixture(scope="module", params=["bundled", "with-soma"])
def kb(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Iterator[KBClient]:
    """A service with the bundled ontology and rules, and one with SOMA.owl (+ DUL.owl) and
    TraceBotOntology.owl loaded too: the verdicts are the same."""
    extra: list[str] = []
    if request.param == "with-soma":
        if not (SOMA.is_file() and TRACEBOT_OWL.is_file()):
            pytest.skip("SOMA.owl / TraceBotOntology.owl not found under ../shared/ontologies/external")
        extra = ["--ontology", str(SOMA), "--ontology", str(TRACEBOT_OWL)]
    root = tmp_path_factory.mktemp("plans")
    with Server("--data", str(root / "data"), *extra, admin=ADMIN) as srv, \
            KBClient(srv.url, ADMIN, outbox=root / "outbox.sqlite") as client:
        yield client


def do_step(ep: Episode, n: int, fail: bool = False, **override: Any) -> None:
    """Position n of the plan as the robot's traced action; `override` changes what it takes."""
    task, takes = STEPS[n - 1]
    params = {name: override.get(name, VALUES[name]) for name in takes}
    try:
        with ep.traceable(task, name=f"step{n}", parameters=params) as action:
            if n == 5:
                action.output("approach_pose", APPROACH)
                action.output("grasp_pose", GRASP)
            if fail:
                raise RuntimeError(f"step {n} failed")
    except RuntimeError:
        pass


def run(kb: KBClient, name: str, order: list[int] | None = None, **kwargs: Any) -> IRI:
    """A whole episode executing the positions in `order` (default: the plan's)."""
    with kb.episode(name) as ep:
        for n in order or range(1, 20):
            do_step(ep, n, **kwargs.get(f"step{n}", {}))
    kb.flush()
    return ep.iri


def ask(kb: KBClient, query: str) -> str:
    """The truth of `query`, the same with and without an explanation."""
    truth = kb.ask(query).truth
    assert kb.ask(query, explain=True).truth == truth, query
    return truth


def because(kb: KBClient, query: str) -> str:
    """The explanation's items of `query`, as one text."""
    return " ".join(str(item) for item in kb.ask(query, explain=True).explanation["because"])


def test_a_conforming_episode(kb: KBClient) -> None:
    ep = run(kb, "conforming")
    assert ask(kb, f"plan_conforms('{ep}', {PLAN})") == "true"
    assert ask(kb, f"plan_succeeded('{ep}', {PLAN})") == "true"
    for deviation in ("plan_step_skipped", "plan_step_repeated", "plan_step_out_of_order"):
        assert ask(kb, f"{deviation}('{ep}', {PLAN}, _)") == "false", deviation
    assert ask(kb, f"plan_parameter_not_flowed('{ep}', {PLAN}, _, _)") == "false"
    # the reaches and the lift took the poses the grasp planning produced
    assert "output_of" in because(kb, f"plan_parameter_not_flowed('{ep}', {PLAN}, {position(7)}, tracebot:'GraspPose')")


def test_a_skipped_step(kb: KBClient) -> None:
    ep = run(kb, "no-grasp", order=[n for n in range(1, 20) if n != 8])
    skipped = kb.ask(f"plan_step_skipped('{ep}', {PLAN}, P)").solutions
    assert [s["P"] for s in skipped] == [tracebot.FIIP08]
    assert ask(kb, f"plan_step_skipped('{ep}', {PLAN}, {position(9)})") == "false"
    assert ask(kb, f"plan_conforms('{ep}', {PLAN})") == "false"
    assert "skipped(tracebot:'FIIP08')" in because(kb, f"plan_conforms('{ep}', {PLAN})")
    assert ask(kb, f"plan_succeeded('{ep}', {PLAN})") == "false"


def test_a_repeated_step_whose_retry_succeeded(kb: KBClient) -> None:
    order = [*range(1, 9), 8, *range(9, 20)]
    with kb.episode("grasp-retried") as ep:
        for i, n in enumerate(order):
            do_step(ep, n, fail=(i == 7))        # the first grasp fails, the retry succeeds
    kb.flush()
    assert ask(kb, f"plan_step_repeated('{ep.iri}', {PLAN}, {position(8)})") == "true"
    assert ask(kb, f"plan_step_repeated('{ep.iri}', {PLAN}, {position(7)})") == "false"
    assert ask(kb, f"plan_conforms('{ep.iri}', {PLAN})") == "false"
    assert ask(kb, f"plan_succeeded('{ep.iri}', {PLAN})") == "true"


def test_steps_out_of_order(kb: KBClient) -> None:
    ep = run(kb, "lift-before-grasp", order=[*range(1, 8), 9, 8, *range(10, 20)])
    assert ask(kb, f"plan_step_out_of_order('{ep}', {PLAN}, {position(8)})") == "true"
    assert ask(kb, f"plan_step_out_of_order('{ep}', {PLAN}, {position(9)})") == "true"
    assert ask(kb, f"plan_step_out_of_order('{ep}', {PLAN}, {position(10)})") == "false"
    assert "inversion(step(8, tracebot:'FIIP08'" in because(kb, f"plan_step_out_of_order('{ep}', {PLAN}, {position(9)})")
    assert ask(kb, f"plan_conforms('{ep}', {PLAN})") == "false"


def test_parameters_that_did_not_flow(kb: KBClient) -> None:
    ep = run(kb, "wrong-things", step7={"grasp_pose": "[0.9, 0.9, 0.9]"}, step8={"insertable": OTHER_CANISTER})
    pose = f"plan_parameter_not_flowed('{ep}', {PLAN}, {position(7)}, tracebot:'GraspPose')"
    assert ask(kb, pose) == "true"
    assert 'expected("[0.4, 0.1, 0.2]"' in because(kb, pose)
    assert ask(kb, f"plan_parameter_not_flowed('{ep}', {PLAN}, {position(8)}, tracebot:'Insertable')") == "true"
    assert ask(kb, f"plan_parameter_not_flowed('{ep}', {PLAN}, {position(9)}, tracebot:'Insertable')") == "false"
    found = kb.ask(f"plan_parameter_not_flowed('{ep}', {PLAN}, P, R)").solutions
    assert sorted((s["P"], s["R"]) for s in found) == [(tracebot.FIIP07, tracebot.GraspPose),
                                                      (tracebot.FIIP08, tracebot.Insertable)]
    assert ask(kb, f"plan_conforms('{ep}', {PLAN})") == "false"
    assert ask(kb, f"plan_succeeded('{ep}', {PLAN})") == "true"     # every step ran without error


def test_a_failed_step_fails_the_plan_but_not_its_conformance(kb: KBClient) -> None:
    ep = run(kb, "release-failed", step17={"fail": True})
    assert ask(kb, f"plan_conforms('{ep}', {PLAN})") == "true"
    assert ask(kb, f"plan_succeeded('{ep}', {PLAN})") == "false"
    assert "ExecutionState_Failed" in because(kb, f"plan_succeeded('{ep}', {PLAN})")


def test_a_running_episode_is_undecided_where_steps_may_still_come(kb: KBClient) -> None:
    with kb.episode("running") as ep:
        for n in range(1, 9):
            do_step(ep, n)
        kb.flush()
        assert ask(kb, f"plan_step_skipped('{ep.iri}', {PLAN}, {position(4)})") == "false"
        assert ask(kb, f"plan_step_skipped('{ep.iri}', {PLAN}, {position(12)})") == "unknown"
        assert "ended(" in because(kb, f"plan_step_skipped('{ep.iri}', {PLAN}, {position(12)})")
        assert ask(kb, f"plan_step_repeated('{ep.iri}', {PLAN}, {position(4)})") == "unknown"
        assert ask(kb, f"plan_step_out_of_order('{ep.iri}', {PLAN}, {position(4)})") == "unknown"
        assert ask(kb, f"plan_parameter_not_flowed('{ep.iri}', {PLAN}, {position(9)}, tracebot:'Insertable')") == "unknown"
        assert ask(kb, f"plan_parameter_not_flowed('{ep.iri}', {PLAN}, {position(8)}, tracebot:'Insertable')") == "false"
        assert ask(kb, f"plan_conforms('{ep.iri}', {PLAN})") == "unknown"
        assert ask(kb, f"plan_succeeded('{ep.iri}', {PLAN})") == "unknown"
        for n in range(9, 20):
            do_step(ep, n)
    kb.flush()
    assert ask(kb, f"plan_conforms('{ep.iri}', {PLAN})") == "true"


def test_the_calling_action_passes_its_parameters(kb: KBClient) -> None:
    """The execution is a traced action, FitInsertableToInsertee(insertable, insertee): its
    steps are its sub-events, and what it took is what they must take."""
    with kb.episode("inside-a-skill") as ep:
        with ep.traceable(soma.PhysicalTask, name="fit",
                          parameters={"insertable": OTHER_CANISTER, "insertee": TRAY}) as fit:
            for n in range(1, 20):
                do_step(ep, n, fail=(n == 17))    # the release fails; the skill carries on and returns
    kb.flush()
    # the skill reported success, but a plan succeeds only when its steps did
    assert ask(kb, f"plan_succeeded('{fit.iri}', {PLAN})") == "false"
    assert ask(kb, f"[action_succeeded('{fit.iri}'), \\+ plan_succeeded('{fit.iri}', {PLAN})]") == "true"
    assert ask(kb, f"plan_parameter_not_flowed('{fit.iri}', {PLAN}, {position(2)}, tracebot:'Insertable')") == "true"
    assert "input_of" in because(kb, f"plan_parameter_not_flowed('{fit.iri}', {PLAN}, {position(2)}, tracebot:'Insertable')")
    assert ask(kb, f"plan_parameter_not_flowed('{fit.iri}', {PLAN}, {position(10)}, tracebot:'Insertee')") == "false"
    # the episode itself has one sub-event, the skill, which executes none of the plan's positions
    assert ask(kb, f"plan_step_skipped('{ep.iri}', {PLAN}, {position(1)})") == "true"


def test_the_execution_must_be_named(kb: KBClient) -> None:
    with pytest.raises(KBError) as refused:
        kb.ask(f"plan_conforms(_, {PLAN})")
    assert refused.value.status == 400 and refused.value.type == "instantiation_error"

