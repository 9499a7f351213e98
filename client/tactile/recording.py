"""The annotated tactile recording format, its loader, and the segment recorder.

A recording is what a Tactipatch-like hybrid sensor produced during a session, with the
experimenter's (or the robot program's) annotations. It is the equivalent of the Tactipatch
software's "Reshape db" output (D4.2 section 4.2): both signals, their sample rates, the
sensor ids, and labelled segments that cut the session into trials.

On disk it is one NumPy `.npz` archive (no pickles; `numpy.load(..., allow_pickle=False)`):

| array      | dtype     | shape          | holds |
|------------|-----------|----------------|-------|
| `piezo`    | float32   | (P, N)         | piezoelectric signal of each of the P patches, LSB, at `piezo_rate_hz` (10 kHz) |
| `frames`   | float32   | (P, M, 8, 8)   | piezoresistive frames (8x8 sensels) of each patch, at `frames_rate_hz` (100 Hz) |
| `joints`   | float32   | (M, J)         | joint positions (rad) sampled with the frames; J may be 0 |
| `meta`     | uint8     | (K,)           | UTF-8 JSON: `format`, `version`, `sensor_ids` (P names), `piezo_rate_hz`, `frames_rate_hz`, `start_time` (Unix s), `segments`, `info` |

`segments` is a list of `{"label", "start", "end", "note"}` with times in seconds from the
first sample, `label` one of `LABELS`:

- `free`: the default state, nothing to verify;
- `operating`: the task runs; a detector reads this stretch;
- `success` / `failure`: the annotated outcome of the operating segment that ends where it
  begins (the Tactipatch UI's buttons pressed after "free"); `note` may say more (e.g. the
  needle failure mode `border`, `miss`, `cap`);
- `slip`: the object slipped from `start` to `end` (slip databases; onset = `start`).

`Recording.trials()` pairs every `operating` segment with the outcome that follows it: that is
what training reads. Files written by `save` load back equal; any other input is refused with
`RecordingError` naming what is wrong.
"""

from __future__ import annotations

import io
import json
import threading
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import _npz

FORMAT = "tracekb-tactile-recording"
VERSION = 1
LABELS = ("free", "operating", "success", "failure", "slip")
OUTCOMES = ("success", "failure")
PIEZO_RATE_HZ = 10_000.0
FRAMES_RATE_HZ = 100.0
SENSELS = (8, 8)


class RecordingError(ValueError):
    """A recording that does not follow the format (the message says what is wrong)."""


@dataclass(frozen=True)
class Segment:
    """A labelled stretch of a recording, in seconds from its first sample."""

    label: str
    start: float
    end: float
    note: str = ""

    def __post_init__(self) -> None:
        if self.label not in LABELS:
            raise RecordingError(f"segment label {self.label!r} is not one of {', '.join(LABELS)}")
        if not (np.isfinite(self.start) and np.isfinite(self.end)) or self.end < self.start:
            raise RecordingError(f"segment {self.label!r} has start {self.start} after end {self.end}")


@dataclass(frozen=True)
class Trial:
    """One operating segment cut out of a recording, with its annotated outcome."""

    piezo: np.ndarray            # (P, n) LSB
    frames: np.ndarray           # (P, m, 8, 8)
    joints: np.ndarray           # (m, J)
    outcome: str                 # "success" or "failure"
    note: str
    start: float                 # seconds from the recording's first sample
    piezo_rate_hz: float
    frames_rate_hz: float


@dataclass
class Recording:
    """Both signals of P patches, their rates, sensor ids and segments (see the module docstring)."""

    piezo: np.ndarray
    frames: np.ndarray
    sensor_ids: list[str]
    piezo_rate_hz: float = PIEZO_RATE_HZ
    frames_rate_hz: float = FRAMES_RATE_HZ
    segments: list[Segment] = field(default_factory=list)
    joints: np.ndarray | None = None
    start_time: float = 0.0
    info: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.piezo = np.asarray(self.piezo, dtype=np.float32)
        if self.piezo.ndim == 1:
            self.piezo = self.piezo[None, :]
        self.frames = np.asarray(self.frames, dtype=np.float32)
        if self.frames.ndim == 3:
            self.frames = self.frames[None]
        patches = len(self.sensor_ids)
        if patches == 0 or len(set(self.sensor_ids)) != patches:
            raise RecordingError("sensor_ids must name each patch once")
        if self.piezo.ndim != 2 or self.piezo.shape[0] != patches:
            raise RecordingError(f"piezo must have shape (patches={patches}, samples), not {self.piezo.shape}")
        if self.frames.ndim != 4 or self.frames.shape[0] != patches or self.frames.shape[2:] != SENSELS:
            raise RecordingError(f"frames must have shape ({patches}, frames, 8, 8), not {self.frames.shape}")
        if not (self.piezo_rate_hz > 0 and self.frames_rate_hz > 0):
            raise RecordingError("sample rates must be positive")
        if not (np.isfinite(self.piezo).all() and np.isfinite(self.frames).all()):
            raise RecordingError("signals must be finite")
        m = self.frames.shape[1]
        if self.joints is None:
            self.joints = np.zeros((m, 0), dtype=np.float32)
        self.joints = np.asarray(self.joints, dtype=np.float32)
        if self.joints.ndim != 2 or self.joints.shape[0] != m:
            raise RecordingError(f"joints must have shape (frames={m}, joints), not {self.joints.shape}")
        self.segments = sorted((s if isinstance(s, Segment) else Segment(**s) for s in self.segments),
                               key=lambda s: (s.start, s.end))
        if self.segments and self.segments[-1].end > self.duration + 1.0 / self.piezo_rate_hz:
            raise RecordingError(f"segment ends at {self.segments[-1].end} s, after the recording ({self.duration} s)")

    @property
    def duration(self) -> float:
        """Seconds covered by the longer of the two signals."""
        return max(self.piezo.shape[1] / self.piezo_rate_hz, self.frames.shape[1] / self.frames_rate_hz)

    def piezo_between(self, start: float, end: float, patch: int = 0) -> np.ndarray:
        """The piezoelectric samples of one patch in [start, end) seconds."""
        a, b = (int(round(t * self.piezo_rate_hz)) for t in (start, end))
        return self.piezo[patch, max(a, 0):max(b, 0)]

    def operating(self) -> list[tuple[Segment, Segment | None]]:
        """Every `operating` segment, in time order, with the outcome (`success`/`failure`)
        segment that follows it before the next operating one, or None when it has none."""
        result: list[tuple[Segment, Segment | None]] = []
        ordered = self.segments
        for i, seg in enumerate(ordered):
            if seg.label != "operating":
                continue
            outcome = None
            for later in ordered[i + 1:]:
                if later.label == "operating":
                    break
                if later.label in OUTCOMES:
                    outcome = later
                    break
            result.append((seg, outcome))
        return result

    def trials(self) -> list[Trial]:
        """Every `operating` segment with the outcome (`success`/`failure`) that follows it.

        An operating segment with no outcome after it, before the next operating one, is not a
        trial (it was not annotated) and is skipped.
        """
        result: list[Trial] = []
        for seg, outcome in self.operating():
            if outcome is None:
                continue
            a, b = (int(round(t * self.piezo_rate_hz)) for t in (seg.start, seg.end))
            fa, fb = (int(round(t * self.frames_rate_hz)) for t in (seg.start, seg.end))
            result.append(Trial(self.piezo[:, a:b], self.frames[:, fa:fb], self.joints[fa:fb],
                                outcome.label, outcome.note or seg.note, seg.start,
                                self.piezo_rate_hz, self.frames_rate_hz))
        return result

    def slip_onsets(self) -> list[float]:
        """Start times (s) of the `slip` segments."""
        return [s.start for s in self.segments if s.label == "slip"]

    def meta(self) -> dict[str, Any]:
        return {"format": FORMAT, "version": VERSION, "sensor_ids": list(self.sensor_ids),
                "piezo_rate_hz": float(self.piezo_rate_hz), "frames_rate_hz": float(self.frames_rate_hz),
                "start_time": float(self.start_time),
                "segments": [{"label": s.label, "start": float(s.start), "end": float(s.end), "note": s.note}
                             for s in self.segments],
                "info": self.info}

    def to_bytes(self) -> bytes:
        """The `.npz` file's bytes (what `save` writes, what evidence blobs hold)."""
        buffer = io.BytesIO()
        meta = np.frombuffer(json.dumps(self.meta(), sort_keys=True).encode(), dtype=np.uint8)
        np.savez_compressed(buffer, piezo=self.piezo, frames=self.frames, joints=self.joints, meta=meta)
        return buffer.getvalue()

    def save(self, path: str | Path) -> Path:
        """Write the recording to `path` (conventionally `*.tactile.npz`)."""
        path = Path(path)
        path.write_bytes(self.to_bytes())
        return path


def from_bytes(data: bytes) -> Recording:
    """Read a recording from the bytes of its `.npz` file."""
    try:
        meta, arrays = _npz.read(data)
    except _npz.NpzError as exc:
        raise RecordingError(f"not a tactile recording: {exc}") from None
    missing = {"piezo", "frames", "joints"} - set(arrays)
    if missing:
        raise RecordingError(f"recording lacks {', '.join(sorted(missing))}")
    if meta.get("format") != FORMAT:
        raise RecordingError(f"recording metadata does not say format {FORMAT!r}")
    if meta.get("version") != VERSION:
        raise RecordingError(f"recording format version {meta.get('version')!r} is not {VERSION}")
    try:
        return Recording(arrays["piezo"], arrays["frames"], list(meta["sensor_ids"]),
                         float(meta["piezo_rate_hz"]), float(meta["frames_rate_hz"]),
                         [Segment(**s) for s in meta.get("segments", [])], arrays["joints"],
                         float(meta.get("start_time", 0.0)), dict(meta.get("info", {})))
    except RecordingError:
        raise
    except (KeyError, TypeError, ValueError) as exc:
        raise RecordingError(f"recording data or metadata is malformed: {exc}") from None


def load(path: str | Path) -> Recording:
    """Read a recording file written by `Recording.save` (or any tool writing this format)."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise RecordingError(f"cannot read {path}: {exc.strerror}") from None
    return from_bytes(data)


def load_trials(paths: Sequence[str | Path]) -> list[Trial]:
    """The annotated trials of several recording files, in order."""
    return [trial for path in paths for trial in load(path).trials()]


class SegmentRecorder:
    """Buffers both signals between `start()` and `stop()` (section 4.4's "segment" mode).

    The sensor driver calls `push_piezo` (P x n blocks at 10 kHz) and `push_frames`
    (P x m x 8 x 8 blocks at 100 Hz, with optional m x J joint positions) from any thread;
    nothing is kept while the recorder is inactive. `stop()` returns the buffered stretch as a
    `Recording` whose one `operating` segment covers it, ready for a detector.

    ```python
    recorder = SegmentRecorder(["finger_left_distal"])
    with recorder.segment() as segment:     # activate before the task ...
        close_clamp()                       # ... the driver pushes samples meanwhile
    verdict = detector.detect(segment.recording)
    ```
    """

    def __init__(self, sensor_ids: Sequence[str], piezo_rate_hz: float = PIEZO_RATE_HZ,
                 frames_rate_hz: float = FRAMES_RATE_HZ) -> None:
        self.sensor_ids = list(sensor_ids)
        self.piezo_rate_hz = piezo_rate_hz
        self.frames_rate_hz = frames_rate_hz
        self._lock = threading.Lock()
        self._active = False
        self._piezo: list[np.ndarray] = []
        self._frames: list[np.ndarray] = []
        self._joints: list[np.ndarray] = []
        self._start_time = 0.0

    @property
    def active(self) -> bool:
        return self._active

    def start(self, start_time: float | None = None) -> None:
        """Activate: forget anything buffered and start buffering."""
        with self._lock:
            if self._active:
                raise RuntimeError("segment recorder is already active")
            self._piezo, self._frames, self._joints = [], [], []
            self._start_time = time.time() if start_time is None else start_time
            self._active = True

    def push_piezo(self, block: np.ndarray) -> None:
        """Piezoelectric samples, shape (P, n) (or (n,) for one patch); ignored when inactive."""
        block = np.asarray(block, dtype=np.float32)
        block = block[None, :] if block.ndim == 1 else block
        if block.ndim != 2 or block.shape[0] != len(self.sensor_ids):
            raise RecordingError(f"piezo block must have shape ({len(self.sensor_ids)}, n), not {block.shape}")
        with self._lock:
            if self._active:
                self._piezo.append(block.copy())

    def push_frames(self, block: np.ndarray, joints: np.ndarray | None = None) -> None:
        """Piezoresistive frames, shape (P, m, 8, 8) (or (P, 8, 8) for one frame); ignored when inactive."""
        block = np.asarray(block, dtype=np.float32)
        block = block[:, None] if block.ndim == 3 else block
        if block.ndim != 4 or block.shape[0] != len(self.sensor_ids) or block.shape[2:] != SENSELS:
            raise RecordingError(f"frame block must have shape ({len(self.sensor_ids)}, m, 8, 8), not {block.shape}")
        m = block.shape[1]
        j = np.zeros((m, 0), np.float32) if joints is None else np.asarray(joints, np.float32).reshape(m, -1)
        with self._lock:
            if self._active:
                self._frames.append(block.copy())
                self._joints.append(j)

    def stop(self) -> Recording:
        """Deactivate and return what was buffered, as one `operating` segment."""
        with self._lock:
            if not self._active:
                raise RuntimeError("segment recorder is not active")
            self._active = False
            p = len(self.sensor_ids)
            piezo = np.concatenate(self._piezo, axis=1) if self._piezo else np.zeros((p, 0), np.float32)
            frames = np.concatenate(self._frames, axis=1) if self._frames else np.zeros((p, 0, 8, 8), np.float32)
            widths = {j.shape[1] for j in self._joints}
            if len(widths) > 1:
                raise RecordingError("joint blocks of different widths were pushed")
            joints = np.concatenate(self._joints, axis=0) if self._joints else np.zeros((0, 0), np.float32)
            self._piezo, self._frames, self._joints = [], [], []
        recording = Recording(piezo, frames, self.sensor_ids, self.piezo_rate_hz, self.frames_rate_hz,
                              [], joints, self._start_time)
        recording.segments = [Segment("operating", 0.0, recording.duration)]
        return recording

    def segment(self) -> _ActiveSegment:
        """`with recorder.segment() as s:` activates on entry; `s.recording` is set on exit."""
        return _ActiveSegment(self)


class _ActiveSegment:
    def __init__(self, recorder: SegmentRecorder) -> None:
        self.recorder = recorder
        self.recording: Recording | None = None

    def __enter__(self) -> _ActiveSegment:
        self.recorder.start()
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.recording = self.recorder.stop()


def iter_piezo_blocks(recording: Recording, block: int, patch: int = 0) -> Iterator[np.ndarray]:
    """The piezo signal of one patch in consecutive blocks of `block` samples (streaming replay)."""
    signal = recording.piezo[patch]
    for i in range(0, signal.shape[0] - block + 1, block):
        yield signal[i:i + block]
