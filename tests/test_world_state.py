"""The verification loop closed (issue 15 section 2, issue 16 item 8), end to end: a real
`tracekb serve` (the bundled process ontology and rules), the real clients, real tactile verdicts.

- One world state per run: each episode has its own `tracebot:WorldState` with its context, and
  the rules read the state of the run an action belongs to.
- Verdicts update the world state: a grasp or slip verdict sets the fluents the precondition
  rules read, naming itself, so the next grasp's feasibility follows from it.
- Ask before acting: `check_feasible=True` runs, refuses (typed exception, recorded) or follows
  the `on_unknown` policy.
- Postconditions as fluents: `is_successful` from the world state, and a conflict with a verifier.
"""

from __future__ import annotations

import asyncio
import json
import secrets
import threading
import warnings
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from server import Server

from tracekb.client import (
    ActionNotFeasible,
    AsyncKBClient,
    FeasibilityWarning,
    KBClient,
    current_action,
    soma,
    to_text,
)
from tracekb.client.tactile import GraspChecker, simulator as sim
from tracekb.client.tactile.recording import Recording
from tracekb.client.tactile.slip import SlipMonitor
from tracekb.client.tactile.verify import tell_verdict

PLAN_STEP = ["tracebot:PlanStep"]
PATCHES = ["l_proximal", "l_distal", "r_proximal", "r_distal"]


@pytest.fixture(scope="module")
def server() -> Iterator[Server]:
    with Server("--memory", admin=secrets.token_urlsafe(24)) as srv:
        yield srv


@pytest.fixture
def kb(server: Server, tmp_path: Path) -> Iterator[KBClient]:
    with KBClient(server.url, server.token, timeout=30.0, outbox=tmp_path / "outbox.sqlite") as client:
        yield client


def grasp_verdict(state: str, seed: int):
    """The GraspChecker's verdict on a simulated grasp ending in `state`."""
    frames0, joints0 = sim.grasp_scene(seed, "no_contact")
    frames1, joints1 = sim.grasp_scene(seed + 1, state)
    recording = Recording(np.zeros((4, 200)), np.stack([frames0, frames1], axis=1), PATCHES,
                          joints=np.stack([joints0, joints1]))
    verdict = GraspChecker().detect(recording)
    assert verdict.result is (state == "held"), verdict
    return verdict


def slip_verdict(seed: int):
    monitor = SlipMonitor()
    trial = sim.slip_trial(seed, "slip")
    for start in range(0, len(trial.piezo), 250):
        monitor.push(trial.piezo[start:start + 250])
    verdict = monitor.verdict()
    assert verdict.result is False, verdict  # a slip
    return verdict


def texts(kb: KBClient, query: str, var: str) -> list:
    return kb.ask(query).values(var)


def because(reply) -> list[dict]:
    return reply.explanation["because"]


def mentions(items: list[dict], iri: str) -> bool:
    return iri in json.dumps(items)


def feasibility_record(kb: KBClient, action: str) -> dict[str, str]:
    a = to_text(action)
    return {key: texts(kb, f"triple({a}, tracebot:feasibility{key.capitalize()}, V)", "V")[0]
            for key in ("answer", "policy", "decision")}


# --- one world state per run -----------------------------------------------------------------

def test_two_concurrent_runs_read_their_own_world_state(server: Server, tmp_path: Path) -> None:
    """Two episodes at once, about the same canister, with contradicting fluents: each grasp's
    feasibility follows from its own run's state, and each state carries its run's context."""
    barrier = threading.Barrier(2, timeout=120)
    found: dict[str, tuple] = {}

    def run(name: str, free: bool) -> None:
        with KBClient(server.url, server.token, timeout=30.0, outbox=tmp_path / f"{name}.sqlite") as client:
            with client.episode(name, batch=f"B-{name}", lot="L-7", sample=f"S-{name}", operator="anna") as ep:
                ep.tell_fluent("Free_graspable", "canister_shared", free)
                barrier.wait()  # both runs' fluents are told before either asks
                with ep.traceable(task=soma.Grasping, types=PLAN_STEP, objects=["canister_shared"]) as grasp:
                    ep.flush()
                    reply = client.ask(f"is_feasible({to_text(grasp.iri)})", explain=True)
                    state = client.ask(f"world_state({to_text(grasp.iri)}, S)").values("S")
                    barrier.wait()  # both asked while both runs are open
                found[name] = (reply, state, ep.state, ep.iri.local_name)

    threads = [threading.Thread(target=run, args=("run-a", True)), threading.Thread(target=run, args=("run-b", False))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    (reply_a, state_a, own_a, _), (reply_b, state_b, own_b, _) = found["run-a"], found["run-b"]
    assert reply_a.truth == "true" and reply_b.truth == "false", (reply_a, reply_b)
    assert state_a == [own_a] and state_b == [own_b] and own_a != own_b
    assert mentions(because(reply_a), str(own_a)) and not mentions(because(reply_a), str(own_b))
    with KBClient(server.url, server.token, outbox=tmp_path / "check.sqlite") as client:
        for name, own in (("run-a", own_a), ("run-b", own_b)):
            s = to_text(own)
            assert texts(client, f"triple({s}, tracebot:hasBatch, V)", "V") == [f"B-{name}"]
            assert texts(client, f"triple({s}, tracebot:hasSample, V)", "V") == [f"S-{name}"]
            assert texts(client, f"triple({s}, tracebot:hasOperator, V)", "V") == ["anna"]
            assert client.ask(f"has_type({s}, tracebot:'WorldState')").is_true
            # the NEEM carries the run's state, its context and its fluents
            neem = client.neem(found[name][3])
            assert neem["world_state"] == {"iri": own, "batch": f"B-{name}", "lot": "L-7", "sample": f"S-{name}",
                                           "operator": "anna"}
            exported = client.export(found[name][3], "turtle").decode()
            assert own.local_name in exported and "Free_graspable" in exported


def test_an_action_of_no_run_reads_the_current_state(kb: KBClient) -> None:
    """The report's example has one state, CurrentState: it stays the state of an action that
    belongs to no run."""
    assert kb.ask("world_state(tracebot:loose_action, tracebot:'CurrentState')").is_true
    with kb.episode("some-run") as ep:
        pass
    assert kb.ask(f"world_state({to_text(ep.iri)}, S)").values("S") == [ep.state]


def test_an_unknown_context_key_is_refused(kb: KBClient) -> None:
    from tracekb.client.tracing import Episode
    with pytest.raises(ValueError, match="unknown context colour"):
        Episode(kb, "x", {"colour": "red"})


# --- verdicts update the world state; ask before acting -----------------------------------------

def test_a_held_grasp_makes_the_next_grasp_infeasible_naming_the_verdict(kb: KBClient) -> None:
    with kb.episode("grasp-twice") as ep:
        ep.tell_fluent("Free_graspable", "canister_1", True)
        ran = []

        @ep.traceable(task=soma.Grasping, types=PLAN_STEP, objects=["canister_1"], check_feasible=True)
        def grasp(obj: str) -> None:
            ran.append(current_action().iri)
            ran.append(tell_verdict(ep, grasp_verdict("held", 9100), participants=[obj]))

        grasp("canister_1")
        first, verdict = ran
        with pytest.raises(ActionNotFeasible) as refused:
            grasp("canister_1")
    assert len(ran) == 2  # the second grasp did not run
    error = refused.value
    assert error.truth == "false" and error.policy == "refuse"
    assert "Precondition:Grasping:Observed" in str(error)
    assert mentions(error.explanation["because"], str(verdict))  # the verdict is in the explanation
    assert feasibility_record(kb, first) == {"answer": "true", "policy": "refuse", "decision": "ran"}
    assert feasibility_record(kb, error.action) == {"answer": "false", "policy": "refuse", "decision": "refused"}
    a = to_text(error.action)
    assert kb.ask(f"action_failed({a})").is_true
    assert texts(kb, f"triple({a}, tracebot:hasException, E)", "E")[0].startswith("ActionNotFeasible: ")
    recorded = json.loads(texts(kb, f"triple({a}, tracebot:feasibilityExplanation, E)", "E")[0])
    assert recorded == error.explanation
    (node,) = [n for n in kb.neem(ep.iri.local_name)["children"] if n["iri"] == error.action]
    assert node["state"] == "failed" and node["exception"].startswith("ActionNotFeasible: ")
    assert node["feasibility"]["answer"] == "false" and node["feasibility"]["decision"] == "refused"
    assert json.loads(node["feasibility"]["explanation"]) == error.explanation


@pytest.mark.parametrize("verdict", ["failed_grasp", "slip"])
def test_a_failed_grasp_or_a_slip_leaves_the_next_grasp_unknown(kb: KBClient, verdict: str) -> None:
    with kb.episode(f"then-{verdict}") as ep:
        ep.tell_fluent("Free_graspable", "canister_2", True)
        with ep.traceable(task=soma.Grasping, types=PLAN_STEP, objects=["canister_2"]) as first:
            ep.flush()
            assert kb.ask(f"is_feasible({to_text(first.iri)})").is_true
            seen = grasp_verdict("fingers_touching", 9200) if verdict == "failed_grasp" else slip_verdict(9300)
            observer = tell_verdict(ep, seen, participants=["canister_2"])
        with pytest.raises(ActionNotFeasible) as refused:
            with ep.traceable(task=soma.Grasping, types=PLAN_STEP, objects=["canister_2"], check_feasible=True):
                pytest.fail("an unknown precondition under on_unknown='refuse' must not run")
    assert refused.value.truth == "unknown"
    fluent = to_text(ep.fluent("Free_graspable", "canister_2"))
    assert kb.ask(f"triple({fluent}, tracebot:isObservedBy, {to_text(observer)})").is_true
    # the unknown names the fluent whose value is missing; that fluent names the verdict
    assert mentions(refused.value.explanation["because"], ep.fluent("Free_graspable", "canister_2").local_name)


def test_a_vision_verdict_that_the_object_lies_free_makes_the_grasp_feasible(kb: KBClient) -> None:
    from tracekb.client.vision.verdict import Verdict, json_evidence
    from tracekb.client.vision.verify import tell_verdict as tell_vision

    seen = Verdict("vision.free_space", "1", True, 0.8, {"clearance_m": 0.04},
                   (json_evidence("clearance", {"clearance_m": 0.04}),))
    with kb.episode("vision-free") as ep:
        with ep.traceable(task=soma.Grasping, types=PLAN_STEP, objects=["canister_8"]) as before:
            ep.flush()
            # the run's state is closed: no fluent says the canister is free, so it is not
            assert kb.ask(f"is_feasible({to_text(before.iri)})").is_false
        ep.tell_fluent("Free_graspable", "canister_8", None)  # "not known yet", said explicitly
        with ep.traceable(task=soma.Grasping, types=PLAN_STEP, objects=["canister_8"]) as pending:
            ep.flush()
            assert kb.ask(f"is_feasible({to_text(pending.iri)})").is_unknown
        observer = tell_vision(ep, seen, participants=["canister_8"], kind="graspable")
        with ep.traceable(task=soma.Grasping, types=PLAN_STEP, objects=["canister_8"], check_feasible=True) as grasp:
            pass
    assert feasibility_record(kb, grasp.iri)["answer"] == "true"
    fluent = to_text(ep.fluent("Free_graspable", "canister_8"))
    assert kb.ask(f"triple({fluent}, tracebot:isObservedBy, {to_text(observer)})").is_true


def _start_fluent(truth: str) -> bool | None:
    return {"true": True, "false": False, "unknown": None}[truth]


@pytest.mark.parametrize("truth", ["true", "false", "unknown"])
@pytest.mark.parametrize("policy", ["refuse", "warn", "run"])
def test_check_feasible_sync(kb: KBClient, truth: str, policy: str) -> None:
    runs = truth == "true" or (truth == "unknown" and policy != "refuse")
    ran: list = []
    with kb.episode(f"sync-{truth}-{policy}") as ep:
        ep.tell_fluent("Free_graspable", "canister_3", _start_fluent(truth))

        @ep.traceable(task=soma.Grasping, types=PLAN_STEP, objects=["canister_3"], check_feasible=True,
                      on_unknown=policy)
        def grasp(obj: str) -> str:
            ran.append(current_action().iri)
            return obj

        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            if runs:
                assert grasp("canister_3") == "canister_3"
                action = ran[0]
            else:
                with pytest.raises(ActionNotFeasible) as refused:
                    grasp("canister_3")
                assert not ran and refused.value.truth == truth
                action = refused.value.action
    warned = [w for w in caught if issubclass(w.category, FeasibilityWarning)]
    assert len(warned) == (1 if truth == "unknown" and policy == "warn" else 0)
    decision = "refused" if not runs else "warned" if truth == "unknown" and policy == "warn" else "ran"
    assert feasibility_record(kb, action) == {"answer": truth, "policy": policy, "decision": decision}
    assert kb.ask(f"action_{'succeeded' if runs else 'failed'}({to_text(action)})").is_true


@pytest.mark.parametrize("truth", ["true", "false", "unknown"])
@pytest.mark.parametrize("policy", ["refuse", "warn", "run"])
def test_check_feasible_async(server: Server, tmp_path: Path, truth: str, policy: str) -> None:
    runs = truth == "true" or (truth == "unknown" and policy != "refuse")

    async def main() -> tuple[str, list]:
        async with AsyncKBClient(server.url, server.token, timeout=30.0, outbox=tmp_path / "outbox.sqlite") as client:
            async with client.episode(f"async-{truth}-{policy}") as ep:
                await ep.tell_fluent("Free_graspable", "canister_4", _start_fluent(truth))
                ran: list = []

                @ep.traceable(task=soma.Grasping, types=PLAN_STEP, objects=["canister_4"], check_feasible=True,
                              on_unknown=policy)
                async def grasp(obj: str) -> None:
                    ran.append(current_action().iri)

                try:
                    await grasp("canister_4")
                    action = ran[0]
                except ActionNotFeasible as refused:
                    assert refused.truth == truth
                    action = refused.action
                # the context-manager form decides the same
                try:
                    async with ep.traceable(task=soma.Grasping, types=PLAN_STEP, objects=["canister_4"],
                                            check_feasible=True, on_unknown=policy):
                        ran.append("with")
                except ActionNotFeasible:
                    pass
            return action, ran

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        action, ran = asyncio.run(main())
    assert len(ran) == (2 if runs else 0)
    warned = [w for w in caught if issubclass(w.category, FeasibilityWarning)]
    assert len(warned) == (2 if truth == "unknown" and policy == "warn" else 0)
    with KBClient(server.url, server.token, outbox=tmp_path / "check.sqlite") as kb:
        decision = "refused" if not runs else "warned" if truth == "unknown" and policy == "warn" else "ran"
        assert feasibility_record(kb, action) == {"answer": truth, "policy": policy, "decision": decision}


def test_an_unreachable_kb_answers_unknown(tmp_path: Path) -> None:
    from server import free_port
    with KBClient(f"http://127.0.0.1:{free_port()}", "t", timeout=2.0, retries=0,
                  outbox=tmp_path / "outbox.sqlite") as client:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            with client.episode("offline") as ep:
                with pytest.raises(ActionNotFeasible) as refused:
                    with ep.traceable(task=soma.Grasping, check_feasible=True):
                        pytest.fail("must not run")
        assert refused.value.truth == "unknown"
        assert "unreachable" in json.dumps(refused.value.explanation)
        assert client.pending() > 0  # the refusal is queued for the NEEM


def test_a_sync_path_of_an_async_episode_cannot_ask_first(server: Server, tmp_path: Path) -> None:
    async def main() -> int:
        async with AsyncKBClient(server.url, server.token, outbox=tmp_path / "outbox.sqlite") as client:
            async with client.episode("async-sync") as ep:
                @ep.traceable(task=soma.Grasping, check_feasible=True)
                def grasp() -> None:
                    pytest.fail("must not run")

                with pytest.raises(RuntimeError, match="needs an awaited path"):
                    grasp()
                with pytest.raises(RuntimeError, match="needs an awaited path"):
                    with ep.traceable(task=soma.Grasping, check_feasible=True):
                        pytest.fail("must not run")
            await client.flush()
            return len((await client.neem(ep.iri.local_name))["children"])

    assert asyncio.run(main()) == 0  # refused before anything of the action was told


def test_a_long_explanation_is_recorded_without_its_facts() -> None:
    from tracekb.client import neem
    long = {"truth": "false", "because": [{"rule": "R"}, *({"fact": {"s": "x" * 500}} for _ in range(40))]}
    assert json.loads(neem.explanation_text(long)) == {"truth": "false", "because": [{"rule": "R"}], "cut": True}
    short = {"truth": "true", "because": [{"rule": "R"}]}
    assert json.loads(neem.explanation_text(short)) == short


def test_a_bad_policy_is_refused_at_once(kb: KBClient) -> None:
    with kb.episode("bad-policy") as ep:
        with pytest.raises(ValueError, match="on_unknown must be one of"):
            ep.traceable(task=soma.Grasping, check_feasible=True, on_unknown="maybe")
        with pytest.raises(ValueError, match="unknown verdict kind"):
            ep.verify("v", True, participants=["canister_9"], kind="wobble")


# --- postconditions as fluents -------------------------------------------------------------------

@pytest.mark.parametrize("state, expected", [("held", "true"), ("fingers_touching", "false")])
def test_is_successful_from_the_world_state(kb: KBClient, state: str, expected: str) -> None:
    """No verifier of the grasp itself: the Grasped fluent the tactile verdict set decides."""
    with kb.episode(f"post-{state}") as ep:
        with ep.traceable(task=soma.Grasping, types=PLAN_STEP, objects=["canister_5"]) as grasp:
            tell_verdict(ep, grasp_verdict(state, 9400), participants=["canister_5"])
    ep.flush()
    reply = kb.ask(f"is_successful({to_text(grasp.iri)})", explain=True)
    assert reply.truth == expected, reply
    rule = "Postcondition:Grasping" if expected == "true" else "Postcondition:Grasping:Failed"
    assert {"rule": rule} in because(reply)


def test_a_postcondition_against_the_verifier_is_a_conflict(kb: KBClient) -> None:
    """Vision says the grasp succeeded; the tactile fluent says the canister is not grasped."""
    with kb.episode("conflict") as ep:
        with ep.traceable(task=soma.Grasping, types=PLAN_STEP, objects=["canister_6"]) as grasp:
            vision = ep.verify("vision.grasp", True, score=0.9, participants=["canister_6"], verifies=grasp)
            tactile = tell_verdict(ep, grasp_verdict("fingers_touching", 9500), participants=["canister_6"])
    ep.flush()
    g = to_text(grasp.iri)
    reply = kb.ask(f"is_successful({g})", explain=True)
    assert reply.truth == "unknown", reply
    conflict = [item for item in because(reply) if "conflict" in item]
    assert conflict == [{"conflict": {"@id": "http://www.semanticweb.org/smile/ontologies/2022/2/TraceBot#is_successful"},
                         "for": "Success:Grasping", "against": "Postcondition:Grasping:Failed"}]
    # both sides: the vision verdict, and the fluent the tactile verdict set
    fluent = ep.fluent("Grasped", "canister_6")
    assert mentions(because(reply), str(vision)) and mentions(because(reply), str(fluent))
    assert kb.ask(f"triple({to_text(fluent)}, tracebot:isObservedBy, {to_text(tactile)})").is_true
    found = kb.ask(f"postcondition_conflict({g}, For, Against)")
    assert found.solutions == [{"For": "Success:Grasping", "Against": "Postcondition:Grasping:Failed"}]
    assert grasp.iri in kb.ask("postcondition_conflict(A, _, _)").values("A")
    # agreeing sides are no conflict
    with kb.episode("agree") as ep2:
        with ep2.traceable(task=soma.Grasping, types=PLAN_STEP, objects=["canister_7"]) as other:
            ep2.verify("vision.grasp", True, participants=["canister_7"], verifies=other)
            tell_verdict(ep2, grasp_verdict("held", 9600), participants=["canister_7"])
    ep2.flush()
    assert kb.ask(f"is_successful({to_text(other.iri)})").is_true
    assert kb.ask(f"postcondition_conflict({to_text(other.iri)}, _, _)").is_false
