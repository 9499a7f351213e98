"""Tactile segments over topics (`tracekb ros --tactile DETECTOR --url ...`; rospy).

`~tactile/piezo` (tracekb_msgs/PiezoBlock) carries the sensor's piezoelectric samples into a
`SegmentRecorder`; `~tactile/segment` (tracekb_msgs/SegmentAnnotation) carries the Tactipatch
UI's annotations: `operating` starts a segment, `free` ends it, and the detector's verdict is
told as `tell_verdict` tells it (one verification action with its evidence: the verdict's JSON
and the recording, uploaded as blobs, which is why this needs the service: `--url`) and
published on `~tactile/verdict`.  `success` or `failure` annotates the outcome of the segment
just ended (ending one still running), told as the verification's `annotated_outcome`
parameter.  `~tactile/state` (latched) says whether a segment records.

ROS orders no messages across topics, so both carry stamps: samples stamped before a
segment's start are not in it, and a segment ends once samples up to its end have come (or
`END_WAIT` later).  A segment that cannot be judged (no samples, a wrong rate) is published
with its `message` and told nothing.
"""

from __future__ import annotations

import threading
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np
import rospy
from tracekb_msgs.msg import PiezoBlock, SegmentAnnotation, TactileState, TactileVerdict

from tracekb.client import neem
from tracekb.client.errors import KBError
from tracekb.client.tactile import ClampDetector, NeedleDetector, RecordingError, SegmentRecorder, tell_verdict
from tracekb.client.tactile.recording import OUTCOMES, PIEZO_RATE_HZ
from tracekb.client.values import IRI

DETECTORS = {"clamp": ClampDetector, "needle": NeedleDetector}
END_WAIT = 1.0  # seconds a segment's end waits for its last samples


class TactileBridge:
    """One sensor's topics, a detector and an episode of a `KBClient`."""

    def __init__(self, client: Any, detector: str, sensors: list[str], episode: str,
                 piezo_rate_hz: float = PIEZO_RATE_HZ) -> None:
        self.client = client
        self.detector = DETECTORS[detector]()
        self.recorder = SegmentRecorder(sensors, piezo_rate_hz=piezo_rate_hz)
        self.rate = piezo_rate_hz
        self.episode = client.episode(episode)
        self.episode.__enter__()
        self._lock = threading.Lock()
        self._start = 0.0              # the running segment's start
        self._heard_until = 0.0        # the end of the newest samples heard
        self._ending: SegmentAnnotation | None = None  # a free/outcome waiting for its samples
        self._timer: threading.Timer | None = None
        self._segment: SegmentAnnotation | None = None  # the operating annotation of the segment
        self._last: str | None = None  # the verification IRI of the segment judged last
        self._judge = ThreadPoolExecutor(max_workers=1, thread_name_prefix="tracekb-tactile")  # in order
        self.verdicts = rospy.Publisher("~tactile/verdict", TactileVerdict, queue_size=100)
        self.state = rospy.Publisher("~tactile/state", TactileState, queue_size=1, latch=True)
        self.state.publish(TactileState(state="free", since=rospy.get_time()))
        self._subscribers = [rospy.Subscriber("~tactile/piezo", PiezoBlock, self._piezo, queue_size=1000),
                             rospy.Subscriber("~tactile/segment", SegmentAnnotation, self._annotation, queue_size=100)]

    def _piezo(self, block: PiezoBlock) -> None:
        stamp = block.stamp or rospy.get_time()
        try:
            samples = np.asarray(block.samples, dtype=np.float32).reshape(block.patches, -1)
        except ValueError:
            rospy.logwarn("tracekb tactile: a block of %d samples is not %d rows", len(block.samples), block.patches)
            return
        with self._lock:
            if not self.recorder.active or stamp < self._start:
                return
            try:
                self.recorder.push_piezo(samples)
            except RecordingError as exc:
                rospy.logwarn("tracekb tactile: %s", exc)
                return
            self._heard_until = stamp + samples.shape[1] / self.rate
            ending = self._ending
            if ending is not None and self._heard_until >= ending.stamp:
                self._finish()

    def _annotation(self, annotation: SegmentAnnotation) -> None:
        annotation.stamp = annotation.stamp or rospy.get_time()
        label = annotation.label
        with self._lock:
            if label == "operating":
                if self.recorder.active:
                    rospy.logwarn("tracekb tactile: operating while a segment records; the segment goes on")
                    return
                self.recorder.start(annotation.stamp)
                self._start, self._heard_until, self._segment = annotation.stamp, annotation.stamp, annotation
                self.state.publish(TactileState(state="operating", since=annotation.stamp))
            elif label == "free" or label in OUTCOMES:
                if self.recorder.active and self._ending is None:
                    self._ending = annotation
                    if self._heard_until >= annotation.stamp:
                        self._finish()
                    else:
                        self._timer = threading.Timer(END_WAIT, self._late)
                        self._timer.start()
                elif label in OUTCOMES:  # the outcome of the segment judged last
                    self._judge.submit(self._annotate, label, annotation.note)
            else:
                rospy.logwarn("tracekb tactile: unknown segment label %r (operating, free, success, failure)", label)

    def _late(self) -> None:
        with self._lock:
            if self._ending is not None:
                self._finish()

    def _finish(self) -> None:
        """End the running segment (with `_lock` held) and judge it on the worker."""
        ending, segment = self._ending, self._segment
        assert ending is not None and segment is not None
        if self._timer is not None:
            self._timer.cancel()
            self._timer = None
        self._ending = None
        recording = self.recorder.stop()
        self.state.publish(TactileState(state="free", since=ending.stamp))
        self._judge.submit(self._verdict, recording, segment)
        if ending.label in OUTCOMES:
            self._judge.submit(self._annotate, ending.label, ending.note)

    def _verdict(self, recording: Any, segment: SegmentAnnotation) -> None:
        samples = int(recording.piezo.shape[1])
        base = dict(detector=self.detector.detector, action=segment.action, start=recording.start_time, samples=samples)
        self._last = None
        try:
            verdict = self.detector.detect(recording)
            verification = tell_verdict(self.episode, verdict, recording=recording,
                                        verifies=segment.action or None,
                                        participants=list(segment.participants), begin=recording.start_time,
                                        end=recording.start_time + recording.duration)
        except RecordingError as exc:
            self.verdicts.publish(TactileVerdict(message=f"domain_error: {exc}", **base))
            return
        except KBError as exc:
            self.verdicts.publish(TactileVerdict(message=f"{exc.type}: {exc.message}", **base))
            return
        except Exception as exc:  # never a segment without an answer; the node's log has the rest
            rospy.logerr("tracekb tactile: %r", exc)
            self.verdicts.publish(TactileVerdict(message=f"system_error: {exc}", **base))
            return
        self._last = str(verification)
        self.verdicts.publish(TactileVerdict(result=verdict.result, score=verdict.score, label=verdict.label,
                                             model_version=verdict.model_version, verification=str(verification),
                                             **base))

    def _annotate(self, outcome: str, note: str) -> None:
        if self._last is None:
            rospy.logwarn("tracekb tactile: %s annotates no judged segment", outcome)
            return
        parameter = [(neem.mint("Parameter"), "annotated_outcome", f"{outcome}: {note}" if note else outcome)]
        # The client's parameter facts (its NEEM vocabulary), on the verification told last.
        self.client.record(neem.project(neem._parameters(IRI(self._last), "tracebot:hasInputParameter", parameter)))

    def shutdown(self) -> None:
        for subscriber in self._subscribers:
            subscriber.unregister()
        with self._lock:
            if self._timer is not None:
                self._timer.cancel()
        self._judge.shutdown(wait=True)
        self.episode.__exit__(None, None, None)
