"""A recorded sterility-test episode for the NEEM, export and report tests.

Recorded the way a robot does it, through the client's traceable actions: a grasp with a
verification inside it (tactile evidence, passed), a pour that fails, and a seal check
(image evidence, failed). The canister has a role in the grasp's task, told directly, and the
grasp is a `tracebot:PlanStep`, so that a feasibility rule applies to it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from tracekb.client import Blob, KBClient
from tracekb.client.values import IRI, atom

TACTILE = Blob(b"\x93NUMPY tactile buffer " + bytes(range(256)) * 4, "application/x-npy")
IMAGE = Blob(b"\x89PNG\r\n\x1a\n seal image " + bytes(range(255, -1, -1)) * 4, "image/png")

#: KnowRob-style queries over a NEEM ({e}: the episode) and their numbers of solutions.
QUERIES = {
    "has_subevent({e}, A), executes_task(A, T), instance_of(T, soma:'Grasping')": 1,
    "has_subevent({e}, A), has_subevent(A, V), has_type(V, tracebot:'Verify'), "
    "triple(V, tracebot:hasVerificationResult, R), triple(V, tracebot:hasEvidence, D)": 1,
    "has_subevent({e}, A), action_failed(A), triple(A, tracebot:hasException, X)": 1,
    "has_subevent({e}, A), action_succeeded(A), event_interval(A, B, U)": 2,
    "is_episode({e}), has_subevent({e}, A), interval_during(A, {e})": 3,
    "has_subevent({e}, V), has_type(V, tracebot:'Verify'), triple(V, tracebot:hasVerificationScore, S), S < 0.5": 1,
    "has_subevent({e}, A), has_participant(A, tracebot:canister_1), executes_task(A, T), "
    "triple(T, dul:isTaskOf, R), has_role(tracebot:canister_1, R)": 1,
    "triple({e}, rdfs:label, \"sterility-test-7\"), has_subevent({e}, A), "
    "triple(A, tracebot:hasInputParameter, P), triple(P, tracebot:has_param_id, \"force\"), "
    "triple(P, dul:hasDataValue, F)": 1,
}


def queries(episode: str) -> dict[str, int]:
    """`QUERIES` about `episode`."""
    return {q.replace("{e}", atom(IRI(episode))): n for q, n in QUERIES.items()}


@dataclass
class Recorded:
    episode: str
    id: str
    grasp: str = ""
    pour: str = ""
    grasped: str = ""
    seal: str = ""
    blobs: list[Blob] = field(default_factory=lambda: [TACTILE, IMAGE])


def record(url: str, token: str, outbox: Path, name: str = "sterility-test-7") -> Recorded:
    """Records the episode through a `KBClient`; returns its IRIs."""
    with KBClient(url, token, outbox=outbox) as kb:
        with kb.episode(name) as ep:
            out = Recorded(ep.iri, ep.iri.local_name)
            # The run's world state has a Free_graspable fluent about the canister, its value
            # not known yet: the grasp's precondition is undecided, not refuted for want of it.
            ep.tell_fluent("Free_graspable", "canister_1", None)
            with ep.traceable(task="soma:Grasping", participants=["canister_1"],
                              parameters={"force": 3.0}) as grasp:
                out.grasp = grasp.iri
                # The grasp is a step of a plan, so that the precondition rule of grasps applies to it.
                kb.tell(f"kb_project([has_type({atom(grasp.iri)}, tracebot:'PlanStep'), "
                        f"has_type(tracebot:canister_role_7, soma:'Patient'), "
                        f"has_role(tracebot:canister_1, tracebot:canister_role_7), "
                        f"triple({atom(grasp.task)}, dul:isTaskOf, tracebot:canister_role_7)])")
                out.grasped = ep.verify("canister_grasped", True, score=0.97, participants=["canister_1"],
                                        evidence=[TACTILE])

            @ep.traceable(task="soma:Delivering", participants=["canister_1"])
            def pour() -> None:
                raise ValueError("spilled")

            try:
                pour()
            except ValueError:
                pass
            out.seal = ep.verify("seal_intact", False, score=0.31, participants=["canister_1"], evidence=IMAGE)
        ep.flush()
    with KBClient(url, token, outbox=outbox) as kb:  # the pour's IRI is minted inside the decorator
        tree = kb.neem(out.id)
    out.pour = next(c["iri"] for c in tree["children"] if c["label"].endswith("pour"))
    return out
