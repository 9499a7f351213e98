"""Vision verdicts end to end: observation → verdict → verification action in a real
`tracekb serve` → visible through ask, deciding the process step through the process rules.

The scene is synthetic (client/vision/synthetic.py, seeds 50-59); the robot side tells what
the skill engine would (the FitCanisterToDrain action, its insertion skill and the skill's six
successful steps, as in tests/test_process.py), the vision client tells its verdict with
`client.vision.verify.tell_verdict`, and `is_successful` of the step follows.
"""

from __future__ import annotations

import asyncio
import hashlib
import secrets
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from server import Server

from tracekb.client import AsyncKBClient, KBClient, neem
from tracekb.client.values import IRI, atom
from tracekb.client.vision import atell_verdict, check_placement, refine_pose, synthetic, tell_verdict
from tracekb.client.vision.verdict import read_masks

STEPS = {"hasLocatingStep": "tracebot:'TraceableLocating'", "hasGraspingStep": "soma:'Grasping'",
         "hasLiftingStep": "soma:'Lifting'", "hasInsertingStep": "tracebot:'TraceableInserting'",
         "hasReleasingStep": "soma:'Releasing'", "hasRetractingStep": "soma:'Retracting'"}


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    with Server("--data", str(tmp_path_factory.mktemp("vision") / "data"), admin=secrets.token_urlsafe(24)) as srv:
        yield srv


@pytest.fixture
def kb(server: Server, tmp_path: Path) -> Iterator[KBClient]:
    with KBClient(server.url, server.token, outbox=tmp_path / "outbox.sqlite") as client:
        yield client


def insertion(kb: KBClient) -> dict[str, IRI]:
    """What the robot tells: canister, tray, the FitCanisterToDrain action and its successful skill."""
    iris = {k: neem.mint(k) for k in ("Canister", "DrainTray", "FitCanisterToDrain", "FitInsertableToInsertee")}
    can, tray, fit, skill = map(atom, iris.values())
    facts = [f"has_type({can}, tracebot:'Canister')", f"has_type({tray}, tracebot:'DrainTray')",
             f"has_type({fit}, tracebot:'FitCanisterToDrain')", f"triple({fit}, tracebot:hasInsertable, {can})",
             f"triple({fit}, tracebot:hasInsertee, {tray})", f"has_type({skill}, tracebot:'FitInsertableToInsertee')",
             f"triple({fit}, tracebot:hasInsertionSkill, {skill})", f"closed(triple({fit}, tracebot:hasInsertionSkill, _))"]
    for prop, task_class in STEPS.items():
        step, task = atom(neem.mint("PlanStep")), atom(neem.mint("Task"))
        facts += [f"has_type({step}, tracebot:'PlanStep')", f"has_type({task}, {task_class})",
                  f"triple({step}, dul:executesTask, {task})", f"triple({skill}, tracebot:{prop}, {step})",
                  f"closed(triple({skill}, tracebot:{prop}, _))", f"triple({step}, tracebot:is_successful, 'true'^^xsd:boolean)"]
    kb.tell("kb_project([" + ", ".join(facts) + "])", reason="skill engine")
    return {"canister": iris["Canister"], "tray": iris["DrainTray"], "fit": iris["FitCanisterToDrain"]}


def rules_in(explanation: dict) -> set[str]:
    return {item["rule"] for item in explanation["because"] if "rule" in item}


@pytest.mark.parametrize("kind, seated", [("correct", True), ("floating", True), ("correct", False)])
def test_a_placement_verdict_decides_the_fit_canister_step(server: Server, kb: KBClient, kind: str,
                                                           seated: bool) -> None:
    s = synthetic.make_scene(50 + synthetic.KINDS.index(kind) + 5 * (not seated), kind, seated=seated)
    verdict = check_placement(s.scene(), s.tray, "seat_1", s.observation, occluders=s.occluders)
    assert verdict.result == (kind == "correct" and seated)
    names = insertion(kb)
    assert kb.ask(f"is_successful({atom(names['fit'])})").is_unknown  # no verification yet
    with kb.episode("vision-e2e") as ep:
        with ep.traceable(task="tracebot:TraceableLocating", name="look_at_tray") as look:
            v = tell_verdict(ep, verdict, participants=[names["canister"], names["tray"]],
                             verifies=names["fit"], verification_class="tracebot:VerifyCanisterPose")
        assert ep.flush() == 0 and ep.pending() == 0
    va = atom(v)

    r = kb.ask(f"triple({va}, tracebot:hasVerificationResult, R)")
    assert r.is_true and r.values("R") == [verdict.result]
    score = kb.ask(f"triple({va}, tracebot:hasVerificationScore, S)").values("S")
    assert score == [pytest.approx(verdict.score)]
    assert kb.ask(f"has_subevent({atom(look.iri)}, {va})").is_true
    assert kb.ask(f"has_type({va}, tracebot:'VerifyCanisterPose')").is_true
    assert kb.ask(f"has_participant({va}, {atom(names['canister'])})").is_true
    version = kb.ask(f"triple({va}, tracebot:hasInputParameter, P), triple(P, tracebot:has_param_id, \"check_version\"),"
                     " triple(P, dul:hasDataValue, X)").values("X")
    assert version == ["1"]
    gap = kb.ask(f"triple({va}, tracebot:hasInputParameter, P),"
                 " triple(P, tracebot:has_param_id, \"plausibility.support_gap_m\"), triple(P, dul:hasDataValue, X)")
    assert gap.values("X") == [pytest.approx(verdict.metrics["plausibility.support_gap_m"])]

    # the evidence: linked by digest, stored, and readable back as the masks and poses
    linked = set(kb.ask(f"triple({va}, tracebot:hasEvidence, E)").values("E"))
    assert linked == {"sha256:" + hashlib.sha256(e.data).hexdigest() for e in verdict.evidence}
    masks = next(e for e in verdict.evidence if e.media_type == "application/x-npz")
    auth = {"Authorization": f"Bearer {server.token}"}
    stored = httpx.get(f"{server.url}/blobs/{hashlib.sha256(masks.data).hexdigest()}", headers=auth)
    assert stored.status_code == 200 and stored.content == masks.data
    assert stored.headers["content-type"].startswith("application/x-npz")
    assert (read_masks(stored.content)["observed_mask"] == s.observation.mask).all()

    # ... and the episode's action tree shows the verification under the traced action
    tree = httpx.get(f"{server.url}/neems/{ep.iri.local_name}", headers=auth).json()
    [look_node] = [n for n in tree["children"] if n["id"] == look.iri.local_name]
    [node] = [n for n in look_node["children"] if n["id"] == v.local_name]
    assert node["verification"]["result"] is verdict.result and set(node["verification"]["evidence"]) == linked

    # the process rule decides the step from the verdict
    step = kb.ask(f"is_successful({atom(names['fit'])})", explain=True)
    assert step.truth == ("true" if verdict.result else "false"), step.explanation
    assert "Success:FitCanisterToDrain" in rules_in(step.explanation)


def test_a_verdict_told_while_the_kb_is_down_arrives_with_its_evidence(tmp_path: Path) -> None:
    srv = Server("--data", str(tmp_path / "data"), admin=secrets.token_urlsafe(24)).start()
    try:
        s = synthetic.make_scene(59, "correct")
        verdict = check_placement(s.scene(), s.tray, "seat_1", s.observation, occluders=s.occluders)
        with KBClient(srv.url, srv.token, outbox=tmp_path / "outbox.sqlite", timeout=10.0) as kb:
            with kb.episode("vision-offline") as ep:
                srv.stop()
                v = tell_verdict(ep, verdict, participants=["canister_59"])  # queued, never raises
                assert ep.pending() > 0
            srv.start()
            kb.flush()
            assert kb.ask(f"triple({atom(v)}, tracebot:hasVerificationResult, R)").values("R") == [True]
            auth = {"Authorization": f"Bearer {srv.token}"}
            for e in verdict.evidence:
                stored = httpx.get(f"{srv.url}/blobs/{hashlib.sha256(e.data).hexdigest()}", headers=auth)
                assert stored.status_code == 200 and stored.content == e.data
    finally:
        srv.stop()


def test_a_refinement_verdict_is_told_and_an_async_client_tells_alike(server: Server, tmp_path: Path) -> None:
    s = synthetic.make_scene(58, "translation")
    refinement = refine_pose(s.scene().target, s.observation, s.truth, occluders=s.occluders)
    assert refinement.converged and not refinement.verdict.result

    async def tell() -> str:
        async with AsyncKBClient(server.url, server.token, outbox=tmp_path / "outbox.sqlite") as client:
            async with client.episode("vision-refinement") as ep:
                action = await atell_verdict(ep, refinement.verdict, participants=["canister_58"],
                                             verification_class="tracebot:VisualVerification")
            await client.flush()
            return atom(action)

    va = asyncio.run(tell())
    with KBClient(server.url, server.token, outbox=tmp_path / "outbox2.sqlite") as kb:
        assert kb.ask(f"triple({va}, tracebot:hasVerificationResult, R)").values("R") == [False]
        label = kb.ask(f"triple({va}, rdfs:label, L)").values("L")
        assert label == ["vision.refinement"]
        assert kb.ask(f"has_type({va}, tracebot:'VisualVerification')").is_true
        moved = kb.ask(f"triple({va}, tracebot:hasInputParameter, P), triple(P, tracebot:has_param_id, \"correction_m\"),"
                       " triple(P, dul:hasDataValue, X)").values("X")
        assert moved == [pytest.approx(refinement.verdict.metrics["correction_m"])]
        assert len(kb.ask(f"triple({va}, tracebot:hasEvidence, E)").values("E")) == len(refinement.verdict.evidence)
