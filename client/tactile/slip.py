"""Streaming slip detection (D4.2 section 4.7).

Every 10 ms (100 new samples at 10 kHz) the monitor takes the power spectrum of the last 200
samples (20 ms; 101 bins of 50 Hz, 0-5 kHz) and feeds it to the model, which keeps its state
between steps: a 4-layer GRU by default, or the MLP and TCN baselines the report compares it
with. Each step yields a `SlipDecision`; the first one above the threshold is the detected
onset, which the controller can act on at once.

```python
monitor = SlipMonitor()                      # the shipped GRU, trained on the simulator only
for block in driver.piezo_blocks():          # any block size
    for decision in monitor.push(block):
        if decision.slip:
            controller.tighten()
verdict = monitor.verdict()                  # result: the object did not slip
```

`evaluate` scores a model on tests with known onsets: the per-decision accuracy and the mean
delay from the onset to the first slip decision after it (the decision's time is the end of
its window: the newest sample it saw).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .detector import (
    RATE_TOLERANCE,
    Stretch,
    Verdict,
    check_rate,
    model_provenance,
    operating_signal,
    operating_stretches,
)
from .model import SlipModel, load_default
from .preprocessing import SPECTRUM_HOP, SPECTRUM_WINDOW, spectra
from .recording import PIEZO_RATE_HZ, Recording, RecordingError


@dataclass(frozen=True)
class SlipDecision:
    """One 10 ms decision: its time (s from the monitor's first sample), P(slip), and the call."""

    time: float
    p_slip: float
    slip: bool


def _default() -> SlipModel:
    model = load_default("slip")
    assert isinstance(model, SlipModel)
    return model


class SlipMonitor:
    """Per-step slip decisions from a stream of piezoelectric samples (see the module docstring)."""

    def __init__(self, model: SlipModel | None = None, threshold: float = 0.5, rate_hz: float = PIEZO_RATE_HZ) -> None:
        """`rate_hz` is the stream's sample rate: the model's spectra count 10 kHz samples, so any
        other rate is refused with `RecordingError` (as `detect` refuses such a recording)."""
        if not math.isclose(rate_hz, PIEZO_RATE_HZ, rel_tol=RATE_TOLERANCE):
            raise RecordingError(f"the stream is sampled at {rate_hz:g} Hz, but the slip model reads "
                                 f"{PIEZO_RATE_HZ:g} Hz; resample it to {PIEZO_RATE_HZ:g} Hz")
        self.model = model if model is not None else _default()
        self.threshold = threshold
        self.rate_hz = rate_hz
        self._state = self.model.stream()
        self._buffer = np.zeros(0, np.float64)
        self._seen = 0                   # samples pushed so far
        self._next = SPECTRUM_WINDOW     # sample count at which the next decision falls due
        self.decisions: list[SlipDecision] = []

    def push(self, samples: np.ndarray) -> list[SlipDecision]:
        """Add samples; returns the decisions that fell due (one per 100 samples once 200 are in)."""
        samples = np.asarray(samples, np.float64).reshape(-1)
        self._buffer = np.concatenate([self._buffer, samples])[-(SPECTRUM_WINDOW + len(samples)):]
        self._seen += len(samples)
        made = []
        while self._next <= self._seen:
            end = len(self._buffer) - (self._seen - self._next)
            p = self._state.step(spectra(self._buffer[end - SPECTRUM_WINDOW:end])[0])
            made.append(SlipDecision(self._next / self.rate_hz, p, p >= self.threshold))
            self._next += SPECTRUM_HOP
        self._buffer = self._buffer[-SPECTRUM_WINDOW:]
        self.decisions += made
        return made

    @property
    def onset(self) -> float | None:
        """Time of the first slip decision, if any."""
        return next((d.time for d in self.decisions if d.slip), None)

    def verdict(self) -> Verdict:
        """"The object did not slip": true when no decision called slip; score = confidence in that."""
        if not self.decisions:
            raise ValueError("no slip decision yet: push at least 200 samples")
        peak = max(d.p_slip for d in self.decisions)
        onset = self.onset
        return Verdict("slip", onset is None, 1.0 - peak if onset is None else peak,
                       "no_slip" if onset is None else "slip", self.model.name, self.model.model_version,
                       {"onset_s": onset, "decisions": len(self.decisions),
                        "slip_decisions": sum(d.slip for d in self.decisions), "threshold": self.threshold},
                       model_provenance(self.model))


def tests_from(recordings: Sequence[Recording], patch: int = 0) -> tuple[list[np.ndarray], list[float | None]]:
    """The slip tests of annotated recordings: every `operating` segment's signal, and the onset
    (s from the segment's start) of the first `slip` segment beginning inside it, or None."""
    signals: list[np.ndarray] = []
    onsets: list[float | None] = []
    for recording in recordings:
        check_rate(recording, PIEZO_RATE_HZ, "slip")
        slips = [s.start for s in recording.segments if s.label == "slip"]
        for seg in recording.segments:
            if seg.label != "operating":
                continue
            signals.append(recording.piezo_between(seg.start, seg.end, patch))
            inside = [t for t in slips if seg.start <= t < seg.end]
            onsets.append(min(inside) - seg.start if inside else None)
    return signals, onsets


def _replay(stretch: Stretch, model: SlipModel | None) -> Verdict:
    signal = stretch.signal
    if len(signal) < SPECTRUM_WINDOW:
        raise RecordingError(f"slip detection needs at least {SPECTRUM_WINDOW} piezoelectric samples, not {len(signal)}")
    monitor = SlipMonitor(model)
    for start in range(0, len(signal), SPECTRUM_HOP):
        monitor.push(signal[start:start + SPECTRUM_HOP])
    verdict = monitor.verdict()
    return Verdict(verdict.detector, verdict.result, verdict.score, verdict.label, verdict.model,
                   verdict.model_version, {**verdict.details, **stretch.details}, verdict.provenance)


def detect(recording: Recording, model: SlipModel | None = None, patch: int | str = 0) -> Verdict:
    """Replay a recording's one operating segment (all of it if none) through a `SlipMonitor`, in
    100-sample blocks; several operating segments, or a rate other than 10 kHz, are refused."""
    check_rate(recording, PIEZO_RATE_HZ, "slip")
    return _replay(Stretch(operating_signal(recording, patch), {}), model)


def detect_trials(recording: Recording, model: SlipModel | None = None, patch: int | str = 0) -> list[Verdict]:
    """`detect` on every operating segment, in time order (details as `EventDetector.detect_trials`)."""
    check_rate(recording, PIEZO_RATE_HZ, "slip")
    return [_replay(stretch, model) for stretch in operating_stretches(recording, patch)]


@dataclass(frozen=True)
class SlipScores:
    """How a slip model did on tests with known onsets."""

    accuracy: float            # share of correct 10 ms decisions
    mean_delay_ms: float       # over slips detected within `window_s` of their onset
    detected: int
    missed: int                # slips with no slip decision within `window_s` after the onset
    false_alarm_tests: int     # tests with a slip decision before any slip
    decisions: int


def decision_times(steps: int, rate_hz: float = 10_000.0) -> np.ndarray:
    """Times (s) of the decisions of a test: the end of each window."""
    return (np.arange(steps) * SPECTRUM_HOP + SPECTRUM_WINDOW) / rate_hz


def evaluate(model: SlipModel, signals: Sequence[np.ndarray], onsets: Sequence[float | None],
             threshold: float = 0.5, window_s: float = 0.08) -> SlipScores:
    """Per-decision accuracy and mean detection delay (see `SlipScores`); decisions are slip after the onset."""
    correct = total = missed = false_alarms = 0
    delays: list[float] = []
    features = [spectra(s) for s in signals]
    for start in range(0, len(features), 32):
        chunk = features[start:start + 32]
        steps = max(len(f) for f in chunk)
        batch = np.zeros((len(chunk), steps, features[0].shape[1]), np.float32)
        for i, f in enumerate(chunk):
            batch[i, :len(f)] = f
        logits = model.sequence_logits(batch)
        for i, f in enumerate(chunk):
            onset = onsets[start + i]
            z = logits[i, :len(f)]
            p = np.exp(z[:, 1] - z.max(axis=1)) / np.exp(z - z.max(axis=1, keepdims=True)).sum(axis=1)
            call = p >= threshold
            times = decision_times(len(f))
            truth = np.zeros(len(f), bool) if onset is None else times > onset
            correct += int((call == truth).sum())
            total += len(f)
            if call[~truth].any():
                false_alarms += 1
            if onset is not None:
                hits = np.nonzero(call & truth)[0]
                if len(hits) and times[hits[0]] - onset <= window_s:
                    delays.append(times[hits[0]] - onset)
                else:
                    missed += 1
    return SlipScores(correct / max(total, 1), float(np.mean(delays) * 1e3) if delays else float("nan"),
                      len(delays), missed, false_alarms, total)
