"""What every segment detector returns, and the generic detector the clamp and needle ones are.

A detector's `detect` reads the one `operating` segment of a recording (what a
`SegmentRecorder` returns) and returns a `Verdict`; `detect_trials` reads a session of
several trials and returns a verdict per operating segment. A verdict holds the verified
condition (`result`), a score in [0, 1] (the model's probability of its answer), the label
(e.g. the needle's failure mode), and the model's version, which `client.tactile.verify`
tells the KB.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .model import EventModel, SlipModel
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
    provenance: Mapping[str, str] = field(default_factory=dict)  # the model's: `model_digest`, `trained_on`, ...

    def evidence(self) -> dict[str, Any]:
        """The verdict as plain JSON-able values (stored as evidence beside the raw recording)."""
        return {"detector": self.detector, "result": self.result, "score": self.score, "label": self.label,
                "model": self.model, "model_version": self.model_version, **dict(self.details),
                **({"provenance": dict(self.provenance)} if self.provenance else {})}


def model_provenance(model: EventModel | SlipModel) -> dict[str, str]:
    """What a verdict records of its model: the whole digest and the training data's provenance."""
    return {"model_digest": model.model_digest, **model.provenance.record()}


RATE_TOLERANCE = 1e-3
"""Relative difference between a recording's piezo rate and a model's that is still the same rate."""


def check_rate(recording: Recording, rate_hz: float, what: str) -> None:
    """Refuse a recording whose piezoelectric rate is not `rate_hz` (within `RATE_TOLERANCE`).

    A model's window, filters and kernels count samples at the rate it was trained at, so
    another rate would silently mean another signal; it is refused rather than resampled
    (at 5 kHz the 2.8 kHz click is above the Nyquist frequency, lost to aliasing).
    """
    if not math.isclose(recording.piezo_rate_hz, rate_hz, rel_tol=RATE_TOLERANCE):
        raise RecordingError(f"the recording's piezo signal is sampled at {recording.piezo_rate_hz:g} Hz, but the "
                             f"{what} model reads {rate_hz:g} Hz; resample the recording to {rate_hz:g} Hz")


def _patch_index(recording: Recording, patch: int | str) -> int:
    index = recording.sensor_ids.index(patch) if isinstance(patch, str) and patch in recording.sensor_ids else patch
    if not isinstance(index, int) or not 0 <= index < len(recording.sensor_ids):
        raise RecordingError(f"recording has no patch {patch!r}")
    return index


@dataclass(frozen=True)
class Stretch:
    """What a detector reads: one operating segment's signal (or the whole recording's)."""

    signal: np.ndarray
    details: Mapping[str, Any]     # the segment's index, start and end, and its annotated outcome


def operating_stretches(recording: Recording, patch: int | str = 0) -> list[Stretch]:
    """The piezoelectric signal of every `operating` segment, in time order; the whole recording,
    as one stretch, when it has none."""
    index = _patch_index(recording, patch)
    operating = recording.operating()
    if not operating:
        return [Stretch(recording.piezo[index], {})]
    stretches = []
    for number, (seg, outcome) in enumerate(operating):
        details: dict[str, Any] = {"segment": number, "start_s": seg.start, "end_s": seg.end}
        if outcome is not None:
            details["annotated"] = outcome.label
            if outcome.note or seg.note:
                details["annotated_note"] = outcome.note or seg.note
        stretches.append(Stretch(recording.piezo_between(seg.start, seg.end, index), details))
    return stretches


def operating_signal(recording: Recording, patch: int | str = 0) -> np.ndarray:
    """The piezoelectric signal of the recording's one `operating` segment (all of it if none).

    A recording with several operating segments (a session of trials) is refused: one verdict
    cannot stand for several trials (`detect_trials` gives one per segment).
    """
    stretches = operating_stretches(recording, patch)
    if len(stretches) > 1:
        raise RecordingError(f"the recording holds {len(stretches)} operating segments (trials); "
                             "detect_trials gives a verdict for each")
    return stretches[0].signal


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
        """The verdict on one piezoelectric signal (LSB), sampled at the model's rate."""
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
                        "samples": int(np.asarray(signal).shape[-1]), "inference_ms": round(elapsed * 1e3, 4)},
                       model_provenance(self.model))

    def detect(self, recording: Recording, patch: int | str = 0) -> Verdict:
        """The verdict on a recording's one operating segment (all of it if it has none).

        A recording with several operating segments is refused with `RecordingError`
        (`detect_trials` gives a verdict per segment), as is one sampled at another rate than
        the model's.
        """
        check_rate(recording, self.model.preprocessing.rate_hz, self.model.name)
        return self._verdict(recording, patch, Stretch(operating_signal(recording, patch), {}))

    def detect_trials(self, recording: Recording, patch: int | str = 0) -> list[Verdict]:
        """A verdict per operating segment, in time order (one, on all of it, if it has none).

        Each verdict's details add the segment's index among the operating segments
        (`segment`), its `start_s` and `end_s`, and its annotated outcome (`annotated`, and
        `annotated_note`), if any, beside the model's answer.
        """
        check_rate(recording, self.model.preprocessing.rate_hz, self.model.name)
        return [self._verdict(recording, patch, stretch) for stretch in operating_stretches(recording, patch)]

    def _verdict(self, recording: Recording, patch: int | str, stretch: Stretch) -> Verdict:
        if stretch.signal.shape[0] == 0:
            where = f" {stretch.details['segment']}" if "segment" in stretch.details else ""
            raise RecordingError(f"the recording's operating segment{where} holds no piezoelectric samples")
        verdict = self.detect_signal(stretch.signal)
        sensor = recording.sensor_ids[_patch_index(recording, patch)]
        return Verdict(verdict.detector, verdict.result, verdict.score, verdict.label, verdict.model,
                       verdict.model_version, {**verdict.details, **stretch.details, "sensor_id": sensor},
                       verdict.provenance)
