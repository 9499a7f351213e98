"""Tactile segments over topics: annotations and piezo blocks published by this process drive
`tracekb ros --tactile clamp`'s SegmentRecorder; its verdict comes back on a topic and is
told to a real `tracekb serve`, where it decides the clamp step's `is_successful`.

The signals are the seeded simulator's (`client.tactile.simulator.clamp_trial`), not real
data; the expected verdict is the shipped clamp model's on the same signal, computed here.
"""

from __future__ import annotations

import secrets
import shutil
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from server import Server

rospy = pytest.importorskip("rospy", reason="ROS 1 is not installed (make installs Debian's python3-rospy)")
tracekb_msg = pytest.importorskip("tracekb_msgs.msg", reason="tracekb_msgs not generated (run make)")
if shutil.which("rosmaster") is None:
    pytest.skip("rosmaster is not installed (make installs Debian's python3-rosmaster)", allow_module_level=True)

from ros_support import PROCESS, Node, join, master, wait  # noqa: E402

from tracekb.client import KBClient  # noqa: E402
from tracekb.client.tactile import ClampDetector, Recording  # noqa: E402
from tracekb.client.tactile.simulator import clamp_trial  # noqa: E402

NAME = "tracekb_tactile"
SENSOR = "finger_r_distal"
RATE = 10_000.0
BLOCK = 500  # samples per PiezoBlock: 50 ms


@pytest.fixture(scope="module")
def bridge(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Any]]:
    env = master()
    join()
    with Server("--memory", *PROCESS, admin=secrets.token_urlsafe(24)) as service:
        http = KBClient(service.url, service.token, outbox=tmp_path_factory.mktemp("outbox") / "outbox.sqlite")
        node = Node(env, "--url", service.url, f"--token={service.token}", "--tactile", "clamp", "--sensor", SENSOR,
                    name=NAME, namespace="/tactile_rosprolog")
        verdicts: list[Any] = []
        states: list[str] = []
        topics = {
            "piezo": rospy.Publisher(f"/{NAME}/tactile/piezo", tracekb_msg.PiezoBlock, queue_size=1000),
            "segment": rospy.Publisher(f"/{NAME}/tactile/segment", tracekb_msg.SegmentAnnotation, queue_size=100),
            "verdict": rospy.Subscriber(f"/{NAME}/tactile/verdict", tracekb_msg.TactileVerdict, verdicts.append),
            "state": rospy.Subscriber(f"/{NAME}/tactile/state", tracekb_msg.TactileState,
                                      lambda m: states.append(m.state)),
        }
        try:
            for name, topic in topics.items():
                wait(lambda: topic.get_num_connections() > 0, f"the ~tactile/{name} topic")
            yield {"http": http, "verdicts": verdicts, "states": states, **topics}
        finally:
            for topic in topics.values():
                topic.unregister()
            log = node.stop()
            http.close()
        assert "Traceback" not in log and service.token not in log, log


def segment(bridge: dict[str, Any], signal: np.ndarray, start: float, action: str = "",
            participants: tuple[str, ...] = (), end_label: str = "free") -> Any:
    """One annotated segment over the topics: operating, the samples in blocks, its end; the
    verdict published for it."""
    heard = len(bridge["verdicts"])
    bridge["segment"].publish(tracekb_msg.SegmentAnnotation(stamp=start, label="operating", action=action,
                                                            participants=list(participants)))
    wait(lambda: bridge["states"][-1:] == ["operating"], "the bridge's operating state")
    for at in range(0, signal.shape[0], BLOCK):
        block = signal[at:at + BLOCK]
        bridge["piezo"].publish(tracekb_msg.PiezoBlock(stamp=start + at / RATE, patches=1, samples=block.tolist()))
    bridge["segment"].publish(tracekb_msg.SegmentAnnotation(stamp=start + signal.shape[0] / RATE, label=end_label))
    wait(lambda: len(bridge["verdicts"]) > heard, "the segment's verdict")
    return bridge["verdicts"][heard]


def expected(signal: np.ndarray) -> Any:
    return ClampDetector().detect(Recording(signal[None], np.zeros((1, 0, 8, 8)), [SENSOR]))


@pytest.mark.parametrize("seed, success", [(1, True), (2, False)])
def test_a_segment_driven_by_topics_decides_the_clamp_step(bridge: dict[str, Any], seed: int, success: bool) -> None:
    http = bridge["http"]
    signal = clamp_trial(seed, success)
    want = expected(signal)
    assert want.result is success  # the simulator's trial is what the model says it is
    with http.episode(f"clamp run {seed}") as ep:
        with ep.traceable(task="tracebot:ClosingClamp", participants=["clamp_1"]) as action:
            verdict = segment(bridge, signal, start=rospy.get_time(), action=str(action.iri),
                              participants=("clamp_1",))
    assert verdict.message == "" and verdict.samples == signal.shape[0], verdict
    assert (verdict.detector, verdict.result, verdict.label, verdict.model_version, verdict.action) == (
        "clamp_click", want.result, want.label, want.model_version, str(action.iri))
    assert verdict.score == pytest.approx(want.score, abs=1e-6)
    # told as tell_verdict tells it: the step is typed CloseClamp and decided by the verdict
    answer = http.ask(f"is_successful('{action.iri}')")
    assert answer.truth == ("true" if success else "false"), answer
    verification = http.ask(f"triple('{verdict.verification}', tracebot:hasVerificationResult, R), "
                            f"triple('{action.iri}', tracebot:isVerifiedBy, '{verdict.verification}')")
    assert verification.is_true and verification.solutions[0]["R"] is success


def test_an_annotated_outcome_is_told_with_the_verification(bridge: dict[str, Any]) -> None:
    """success/failure after free is the operator's annotation of the segment just judged."""
    http = bridge["http"]
    verdict = segment(bridge, clamp_trial(3, True), start=rospy.get_time())
    bridge["segment"].publish(tracekb_msg.SegmentAnnotation(stamp=rospy.get_time(), label="failure",
                                                            note="no click heard"))
    query = (f"triple('{verdict.verification}', tracebot:hasInputParameter, P), "
             f"triple(P, tracebot:has_param_id, \"annotated_outcome\"), triple(P, dul:hasDataValue, V)")
    wait(lambda: http.ask(query).is_true, "the annotated outcome")
    assert [s["V"] for s in http.ask(query).solutions] == ["failure: no click heard"]


def test_an_outcome_annotation_ends_a_running_segment(bridge: dict[str, Any]) -> None:
    verdict = segment(bridge, clamp_trial(4, True), start=rospy.get_time(), end_label="success")
    assert verdict.message == "" and verdict.result is True
    assert bridge["states"][-1] == "free"


def test_a_segment_without_samples_is_not_judged(bridge: dict[str, Any]) -> None:
    """Nothing recorded: the verdict says why, and nothing is told."""
    verdict = segment(bridge, np.zeros(0, np.float32), start=rospy.get_time())
    assert verdict.message.startswith("domain_error: ") and "no piezoelectric samples" in verdict.message, verdict
    assert (verdict.verification, verdict.samples) == ("", 0)


def test_malformed_blocks_are_left_out(bridge: dict[str, Any]) -> None:
    """A block of the wrong shape (not whole rows, or another patch count) is logged and left
    out; the segment is judged on the rest."""
    signal = clamp_trial(5, True)
    start = rospy.get_time()
    heard = len(bridge["verdicts"])
    bridge["segment"].publish(tracekb_msg.SegmentAnnotation(stamp=start, label="operating"))
    wait(lambda: bridge["states"][-1:] == ["operating"], "the bridge's operating state")
    bridge["piezo"].publish(tracekb_msg.PiezoBlock(stamp=start, patches=3, samples=[1.0] * 7))
    bridge["piezo"].publish(tracekb_msg.PiezoBlock(stamp=start, patches=2, samples=[1.0] * 8))
    for at in range(0, signal.shape[0], BLOCK):
        bridge["piezo"].publish(tracekb_msg.PiezoBlock(stamp=start + at / RATE, patches=1,
                                                       samples=signal[at:at + BLOCK].tolist()))
    bridge["segment"].publish(tracekb_msg.SegmentAnnotation(stamp=start + signal.shape[0] / RATE, label="free"))
    wait(lambda: len(bridge["verdicts"]) > heard, "the segment's verdict")
    verdict = bridge["verdicts"][heard]
    assert (verdict.message, verdict.samples, verdict.result) == ("", signal.shape[0], True), verdict
