"""What every segment detector returns, and the generic detector the clamp and needle ones are.

A detector reads the `operating` segment of a recording (what a `SegmentRecorder` returns, or
an annotated trial of a session) and returns a `Verdict`: the verified condition (`result`),
a score in [0, 1] (the model's probability of its answer), the label (e.g. the needle's
failure mode), and the model's version, which `client.tactile.verify` tells the KB.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .model import EventModel
from .recording import Recording, RecordingError


@dataclass(frozen=True)
class Verdict:
    """A detector's answer about one segment."""

    detector: str              # e.g. "clamp_click"
    result: bool               # the verified condition holds (the clamp closed, the needle went in, ...)
    score: float               # confidence in `result`, 0..1
    label: str                 # the predicted class ("success", "border", "no_slip", ...)
    model: str                 # the model's name
    model_version: str         # `name@digest`
    details: Mapping[str, Any] = field(default_factory=dict)

    def evidence(self) -> dict[str, Any]:
        """The verdict as plain JSON-able values (stored as evidence beside the raw recording)."""
        return {"detector": self.detector, "result": self.result, "score": self.score, "label": self.label,
                "model": self.model, "model_version": self.model_version, **dict(self.details)}


def operating_signal(recording: Recording, patch: int | str = 0) -> np.ndarray:
    """The piezoelectric signal of the recording's last `operating` segment (all of it if none)."""
    index = recording.sensor_ids.index(patch) if isinstance(patch, str) else patch
    if not 0 <= index < len(recording.sensor_ids):
        raise RecordingError(f"recording has no patch {patch!r}")
    operating = [s for s in recording.segments if s.label == "operating"]
    if not operating:
        return recording.piezo[index]
    return recording.piezo_between(operating[-1].start, operating[-1].end, index)


class EventDetector:
    """Runs an `EventModel` on a segment; `success_class` is the class meaning "it worked"."""

    def __init__(self, detector: str, model: EventModel, success_class: str = "success") -> None:
        if success_class not in model.classes:
            raise ValueError(f"model {model.name!r} has no class {success_class!r}")
        self.detector = detector
        self.model = model
        self.success_class = success_class
        self.model_version = model.model_version

    def detect_signal(self, signal: np.ndarray) -> Verdict:
        """The verdict on one piezoelectric signal (LSB)."""
        started = time.perf_counter()
        probabilities = self.model.probabilities(np.asarray(signal, np.float32))[0]
        elapsed = time.perf_counter() - started
        best = int(probabilities.argmax())
        label = self.model.classes[best]
        result = label == self.success_class
        p_success = float(probabilities[self.model.classes.index(self.success_class)])
        return Verdict(self.detector, result, p_success if result else 1.0 - p_success, label, self.model.name,
                       self.model_version,
                       {"probabilities": {c: round(float(p), 6) for c, p in zip(self.model.classes, probabilities)},
                        "samples": int(np.asarray(signal).shape[-1]), "inference_ms": round(elapsed * 1e3, 4)})

    def detect(self, recording: Recording, patch: int | str = 0) -> Verdict:
        """The verdict on a recording's operating segment (see `operating_signal`)."""
        signal = operating_signal(recording, patch)
        if signal.shape[0] == 0:
            raise RecordingError("the recording's operating segment holds no piezoelectric samples")
        verdict = self.detect_signal(signal)
        sensor = recording.sensor_ids[patch] if isinstance(patch, int) else patch
        return Verdict(verdict.detector, verdict.result, verdict.score, verdict.label, verdict.model,
                       verdict.model_version, {**verdict.details, "sensor_id": sensor})
