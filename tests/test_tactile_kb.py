"""Tactile verdicts end to end: recording -> detector -> verification action in a real
`tracekb serve` (with the bundled process ontology and rules) -> visible through ask, in the
episode and in the explanation of `is_successful`."""

from __future__ import annotations

import asyncio
import hashlib
import json
import secrets
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from server import Server

from tracekb.client import IRI, AsyncKBClient, KBClient, to_text
from tracekb.client.tactile import (
    ClampDetector,
    GraspChecker,
    NeedleDetector,
    SegmentRecorder,
    TactileVerifier,
    simulator as sim,
)
from tracekb.client.tactile.recording import Recording, RecordingError, from_bytes as recording_from_bytes
from tracekb.client.tactile.slip import SlipMonitor
from tracekb.client.tactile.verify import atell_verdict, tell_verdict


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    with Server("--data", str(tmp_path_factory.mktemp("tactile-kb") / "data"), admin=secrets.token_urlsafe(24)) as srv:
        yield srv


@pytest.fixture
def kb(server: Server, tmp_path: Path) -> Iterator[KBClient]:
    with KBClient(server.url, server.token, timeout=10.0, outbox=tmp_path / "outbox.sqlite") as client:
        yield client


def _values(kb: KBClient, query: str, var: str) -> list:
    return kb.ask(query).values(var)


def _only(kb: KBClient, query: str, var: str):
    values = _values(kb, query, var)
    assert len(values) == 1, (query, values)
    return values[0]


def _close_clamp(kb: KBClient, success: bool, seed: int) -> tuple[IRI, IRI, Recording]:
    """A robot program: a traced clamp closure watched by the tactile verifier."""
    recorder = SegmentRecorder(["finger_r_distal"])
    signal = sim.clamp_trial(seed, success)
    with kb.episode(f"clamp-{seed}") as ep:
        verifier = TactileVerifier(ep, ClampDetector(), recorder)
        with ep.traceable(task="tracebot:ClosingClamp", participants=["clamp_1"]) as action:
            with verifier.watch(action, participants=["clamp_1"]) as check:
                for block in np.split(signal, 10):           # the sensor driver, 10 kHz blocks
                    recorder.push_piezo(block)
                recorder.push_frames(np.zeros((1, 50, 8, 8)))
    assert ep.flush() == 0 or ep.pending() == 0
    assert check.verdict is not None and check.action is not None and check.recording is not None
    assert check.verdict.result is success
    return action.iri, check.action, check.recording


def test_clamp_verdict_reaches_the_kb_and_decides_success(kb: KBClient) -> None:
    action, verification, recording = _close_clamp(kb, True, 8001)
    a, v = to_text(action), to_text(verification)
    assert _only(kb, f"triple({v}, tracebot:hasVerificationResult, R)", "R") is True
    score = _only(kb, f"triple({v}, tracebot:hasVerificationScore, S)", "S")
    assert 0.8 <= score <= 1.0
    assert kb.ask(f"has_type({v}, tracebot:'DetectClampClosure'), has_type({v}, tracebot:'Verify')").is_true
    assert kb.ask(f"has_subevent({a}, {v}), has_participant({v}, tracebot:clamp_1)").is_true
    # the model and its version are parameters of the verification action
    params = kb.ask(f"triple({v}, tracebot:hasInputParameter, P), triple(P, tracebot:has_param_id, N),"
                    f" triple(P, dul:hasDataValue, X)").solutions
    named = {s["N"]: s["X"] for s in params}
    assert named["model"] == "clamp" and named["model_version"] == ClampDetector().model_version
    assert named["detector"] == "clamp_click" and named["label"] == "success" and named["modality"] == "tactile"
    # the raw recording and the verdict are evidence, stored by digest
    evidence = set(_values(kb, f"triple({v}, tracebot:hasEvidence, E)", "E"))
    assert "sha256:" + hashlib.sha256(recording.to_bytes()).hexdigest() in evidence
    assert len(evidence) == 2 and all(e.startswith("sha256:") for e in evidence)
    # the process rules read it: the clamp closing step succeeded, and the explanation says why
    reply = kb.ask(f"is_successful({a})", explain=True)
    assert reply.is_true
    because = json.dumps(reply.explanation)
    assert "Success:CloseClamp" in because


def test_failed_clamp_refutes_success(kb: KBClient) -> None:
    action, verification, _ = _close_clamp(kb, False, 8002)
    assert _only(kb, f"triple({to_text(verification)}, tracebot:hasVerificationResult, R)", "R") is False
    assert kb.ask(f"is_successful({to_text(action)})").is_false


def test_evidence_blob_holds_the_recording(kb: KBClient) -> None:
    action, verification, recording = _close_clamp(kb, True, 8003)
    data = recording.to_bytes()
    digest = hashlib.sha256(data).hexdigest()
    assert kb.put_blob(data, media_type="application/octet-stream") == digest       # same bytes, same name
    fetched = kb.get_blob(digest)
    back = recording_from_bytes(fetched)
    assert np.array_equal(back.piezo, recording.piezo) and back.sensor_ids == ["finger_r_distal"]


def test_needle_failure_mode_is_recorded(kb: KBClient) -> None:
    recording = Recording(sim.needle_trial(8004, "cap"), np.zeros((200, 8, 8)), ["finger_l_distal"])
    with kb.episode("needle-8004") as ep:
        with ep.traceable(task="tracebot:InsertingNeedle", participants=["needle_1", "bottle_1"]) as action:
            verdict = NeedleDetector().detect(recording)
            verification = tell_verdict(ep, verdict, recording=recording, verifies=action,
                                        participants=["needle_1", "bottle_1"])
    ep.flush()
    v, a = to_text(verification), to_text(action.iri)
    assert (verdict.result, verdict.label) == (False, "cap")
    assert kb.ask(f"has_type({v}, tracebot:'VerifyNeedleForceProfile')").is_true
    labels = _values(kb, f"triple({v}, tracebot:hasInputParameter, P), triple(P, tracebot:has_param_id, \"label\"),"
                         f" triple(P, dul:hasDataValue, L)", "L")
    assert labels == ["cap"]
    assert kb.ask(f"is_successful({a})").is_false


def test_grasp_and_slip_verdicts(kb: KBClient) -> None:
    frames0, joints0 = sim.grasp_scene(8005, "no_contact")
    frames1, joints1 = sim.grasp_scene(8006, "fingers_touching")
    grasp_recording = Recording(np.zeros((4, 200)), np.stack([frames0, frames1], axis=1),
                                ["l_proximal", "l_distal", "r_proximal", "r_distal"], joints=np.stack([joints0, joints1]))
    monitor = SlipMonitor()
    test = sim.slip_trial(8007, "slip")
    for start in range(0, len(test.piezo), 250):
        monitor.push(test.piezo[start:start + 250])
    with kb.episode("grasp-8005") as ep:
        grasped = tell_verdict(ep, GraspChecker().detect(grasp_recording), recording=grasp_recording,
                               participants=["canister_1"])
        slipped = tell_verdict(ep, monitor.verdict(), participants=["canister_1"])
    ep.flush()
    g, s = to_text(grasped), to_text(slipped)
    assert _only(kb, f"triple({g}, tracebot:hasVerificationResult, R)", "R") is False
    assert _only(kb, f"triple({s}, tracebot:hasVerificationResult, R)", "R") is False
    assert kb.ask(f"has_type({g}, tracebot:'TactileVerification'), has_type({s}, tracebot:'TactileVerification')").is_true
    labels = _values(kb, f"triple({g}, tracebot:hasInputParameter, P), triple(P, tracebot:has_param_id, \"label\"),"
                         f" triple(P, dul:hasDataValue, L)", "L")
    assert labels == ["fingers_touching"]
    assert set(_values(kb, f"has_subevent({to_text(ep.iri)}, X), has_type(X, tracebot:'TactileVerification')", "X")) == {
        grasped, slipped}


def test_a_failing_task_is_still_verified(kb: KBClient) -> None:
    """The robot's code raises inside `watch`: the segment is still detected and told, the error propagates."""
    recorder = SegmentRecorder(["finger_r_distal"])
    with kb.episode("clamp-raises") as ep:
        verifier = TactileVerifier(ep, ClampDetector(), recorder)
        with pytest.raises(RuntimeError, match="gripper fault"):
            with ep.traceable(task="tracebot:ClosingClamp") as action:
                with verifier.watch(action) as check:
                    recorder.push_piezo(sim.clamp_trial(8010, False))
                    raise RuntimeError("gripper fault")
    ep.flush()
    assert check.verdict is not None and check.verdict.result is False
    a = to_text(action.iri)
    assert kb.ask(f"action_failed({a}), triple({a}, tracebot:isVerifiedBy, V), "
                  f"triple(V, tracebot:hasVerificationResult, false)").is_true
    assert kb.ask(f"is_successful({a})").is_false
    with kb.episode("clamp-nothing-recorded") as ep:
        verifier = TactileVerifier(ep, ClampDetector(), recorder)
        with pytest.raises(RecordingError, match="no piezoelectric samples"):
            with verifier.watch():
                recorder.push_frames(np.zeros((1, 8, 8)))           # frames, but no piezo signal
    assert not recorder.active


def test_async_episode(server: Server, tmp_path: Path) -> None:
    async def run() -> tuple[IRI, IRI]:
        async with AsyncKBClient(server.url, server.token, outbox=tmp_path / "async.sqlite") as client:
            async with client.episode("needle-async") as ep:
                async with ep.traceable(task="tracebot:InsertingNeedle") as action:
                    recording = Recording(sim.needle_trial(8011, "success"), np.zeros((200, 8, 8)), ["p"])
                    verification = await atell_verdict(ep, NeedleDetector().detect(recording), verifies=action)
            await ep.flush()
        return action.iri, verification

    action, verification = asyncio.run(run())
    with KBClient(server.url, server.token, outbox=tmp_path / "check.sqlite") as kb:
        assert kb.ask(f"is_successful({to_text(action)})").is_true
        assert _only(kb, f"triple({to_text(verification)}, tracebot:hasVerificationResult, R)", "R") is True

    async def wrong_kind() -> None:
        async with AsyncKBClient(server.url, server.token, outbox=tmp_path / "wrong.sqlite") as client:
            async with client.episode("wrong-kind") as episode:
                tell_verdict(episode, NeedleDetector().detect(Recording(np.zeros(20_000), np.zeros((1, 8, 8)), ["p"])))

    with pytest.raises(TypeError, match="atell_verdict"):
        asyncio.run(wrong_kind())


def test_a_session_of_trials_gives_a_verification_per_trial(kb: KBClient) -> None:
    """Issue 19: a session of several clamp closures is not one verification; each trial is one."""
    session = sim.session(8012, "clamp", 3)
    with kb.episode("clamp-session-8012") as ep:
        verifier = TactileVerifier(ep, ClampDetector(), SegmentRecorder(["tactipatch-sim-0"]))
        with pytest.raises(RecordingError, match="3 operating segments"):
            verifier.verify(session)                                 # nothing is told for the whole session
        told = []
        for verdict in ClampDetector().detect_trials(session):
            with ep.traceable(task="tracebot:ClosingClamp") as action:
                told.append((action.iri, tell_verdict(ep, verdict, verifies=action)))
    ep.flush()
    assert [_only(kb, f"triple({to_text(v)}, tracebot:hasVerificationResult, R)", "R") for _, v in told] == [
        True, False, True]
    assert [kb.ask(f"is_successful({to_text(a)})").is_true for a, _ in told] == [True, False, True]
