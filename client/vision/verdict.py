"""What every check returns: a `Verdict` with its result, score, metrics and raw evidence.

Scores are in [0, 1] and follow one convention, so verdicts can be compared and combined:
a measured error equal to its tolerance scores 0.5, no error scores 1, and the result is
true exactly when every criterion is within its tolerance (score ≥ 0.5). `combine` takes the
minimum, i.e. a conjunction of checks is as confident as its weakest member.
"""

from __future__ import annotations

import io
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

Metric = float | int | bool | str


@dataclass(frozen=True)
class Evidence:
    """Raw data a verdict was computed from: `data` bytes of `media_type`, named `name`."""

    name: str
    data: bytes
    media_type: str


@dataclass(frozen=True)
class Verdict:
    """`check` (e.g. `vision.silhouette`) at `version` found `result` with `score`.

    `metrics` are the measured numbers (metres, degrees, pixels), named with their unit;
    they are told to the KB as the verification's parameters. `evidence` is stored by digest.
    """

    check: str
    version: str
    result: bool
    score: float
    metrics: Mapping[str, Metric] = field(default_factory=dict)
    evidence: tuple[Evidence, ...] = ()

    def parameters(self) -> dict[str, Metric]:
        """The check, its version and the metrics, as flat verification parameters."""
        return {"check": self.check, "check_version": self.version, **self.metrics}


def tolerance_score(error: float, tolerance: float) -> float:
    """2^-(error/tolerance)²: 1 for no error, 0.5 at the tolerance, → 0 beyond."""
    return float(2.0 ** (-(error / tolerance) ** 2))


def threshold_score(value: float, minimum: float) -> float:
    """For a quality in [0, 1] that must reach `minimum`: piecewise linear, 0.5 at `minimum`."""
    if value >= minimum:
        return float(0.5 + 0.5 * (value - minimum) / (1.0 - minimum)) if minimum < 1 else 1.0
    return float(0.5 * max(value, 0.0) / minimum)


def combine(check: str, version: str, verdicts: Sequence[Verdict]) -> Verdict:
    """All of `verdicts` at once: true when all are, the minimum score, metrics prefixed by
    each verdict's check name, all the evidence."""
    if not verdicts:
        raise ValueError("combine needs at least one verdict")
    metrics: dict[str, Metric] = {}
    for v in verdicts:
        short = v.check.rsplit(".", 1)[-1]
        metrics[f"{short}.result"] = v.result
        metrics[f"{short}.score"] = v.score
        metrics[f"{short}.version"] = v.version
        metrics.update({f"{short}.{k}": m for k, m in v.metrics.items()})
    return Verdict(check, version, all(v.result for v in verdicts), min(v.score for v in verdicts), metrics,
                   tuple(e for v in verdicts for e in v.evidence))


def npz_evidence(name: str, **arrays: np.ndarray) -> Evidence:
    """Arrays (masks, depth maps) as one compressed `.npz` (read back with `numpy.load`)."""
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **arrays)
    return Evidence(name, buffer.getvalue(), "application/x-npz")


def mask_evidence(name: str, masks: Mapping[str, np.ndarray]) -> Evidence:
    """Boolean images of one shape as a compressed `.npz`, losslessly cropped to the box that
    holds all their true pixels (`offset` = x0, y0; `shape` = H, W); `read_masks` restores them."""
    arrays = [np.asarray(m, dtype=bool) for m in masks.values()]
    shape = arrays[0].shape
    rows = np.flatnonzero(np.any([a.any(axis=1) for a in arrays], axis=0))
    cols = np.flatnonzero(np.any([a.any(axis=0) for a in arrays], axis=0))
    y0, y1 = (int(rows[0]), int(rows[-1]) + 1) if rows.size else (0, 0)
    x0, x1 = (int(cols[0]), int(cols[-1]) + 1) if cols.size else (0, 0)
    crops = {k: a[y0:y1, x0:x1] for k, a in zip(masks, arrays)}
    return npz_evidence(name, offset=np.array([x0, y0]), shape=np.array(shape), **crops)


def read_masks(data: bytes) -> dict[str, np.ndarray]:
    """The full-size masks of a `mask_evidence` blob."""
    with np.load(io.BytesIO(data)) as npz:
        (x0, y0), shape = npz["offset"], tuple(npz["shape"])
        out = {}
        for key in npz.files:
            if key in ("offset", "shape"):
                continue
            full = np.zeros(shape, dtype=bool)
            crop = npz[key]
            full[y0:y0 + crop.shape[0], x0:x0 + crop.shape[1]] = crop
            out[key] = full
        return out


def json_evidence(name: str, value: Any) -> Evidence:
    """A JSON document (poses as nested lists, settings); keys sorted, so equal data has one digest."""
    return Evidence(name, json.dumps(value, sort_keys=True, default=_plain).encode(), "application/json")


def _plain(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"cannot write {type(value).__name__} as JSON evidence")
