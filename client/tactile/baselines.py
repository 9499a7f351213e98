"""No-learning baselines: one number per signal, cut by thresholds fitted on training data only.

A detector's figure means something only beside what a feature anyone would try first scores
on the same data. Each baseline computes one scalar `feature` of a signal and cuts its range,
at the quantiles of the *training* values, into `bins` intervals, each voting the majority
class of the training signals that fell in it (adjacent intervals of one class make one
threshold). With two classes and a monotone feature this is the best single threshold; with
more it is the best any thresholds on that one number can do, up to the bins' resolution.
`fit` sees only what it is given: the bench gives it the training split.

Features (`FEATURES`), on the mean-removed signal:

- `amplitude`: the largest absolute value (the report's "simple threshold on the amplitude");
- `band_peak`: the largest absolute value of the signal band-passed to `band` (FFT, ideal);
- `band_share`: the share of the signal's energy inside `band`;
- `dominant_hz`: the frequency of the largest bin of the power spectrum (above 20 Hz).

`wilson` gives the 95 % interval the bench prints around every accuracy.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .recording import PIEZO_RATE_HZ

FEATURES = ("amplitude", "band_peak", "band_share", "dominant_hz")


def _spectrum(signal: np.ndarray, rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
    x = np.asarray(signal, np.float64)
    x = x - x.mean()
    return np.fft.rfftfreq(len(x), 1 / rate_hz), np.fft.rfft(x)


def feature(name: str, signal: np.ndarray, band: tuple[float, float] = (0.0, 0.0),
            rate_hz: float = PIEZO_RATE_HZ) -> float:
    """The scalar `name` (one of `FEATURES`) of one signal."""
    if name == "amplitude":
        x = np.asarray(signal, np.float64)
        return float(np.abs(x - x.mean()).max())
    f, spectrum = _spectrum(signal, rate_hz)
    inside = (f >= band[0]) & (f <= band[1])
    if name == "band_peak":
        return float(np.abs(np.fft.irfft(np.where(inside, spectrum, 0.0), len(signal))).max())
    power = np.abs(spectrum) ** 2
    if name == "band_share":
        return float(power[inside].sum() / max(power.sum(), 1e-12))
    if name == "dominant_hz":
        above = f > 20.0
        return float(f[above][power[above].argmax()]) if above.any() else 0.0
    raise ValueError(f"baseline feature {name!r} is not one of {', '.join(FEATURES)}")


@dataclass(frozen=True)
class Baseline:
    """A fitted baseline: `feature` (in `band`), the interval edges and each interval's class."""

    feature: str
    band: tuple[float, float]
    edges: np.ndarray          # (bins - 1,) increasing inner edges
    votes: np.ndarray          # (bins,) class index of each interval

    @classmethod
    def fit(cls, name: str, signals: Sequence[np.ndarray], labels: np.ndarray,
            band: tuple[float, float] = (0.0, 0.0), bins: int = 16) -> Baseline:
        """Fit on `signals` and `labels` (class indices): the training split, nothing else."""
        return cls.fit_values(name, features(name, signals, band), labels, band, bins)

    @classmethod
    def fit_values(cls, name: str, values: np.ndarray, labels: np.ndarray,
                   band: tuple[float, float] = (0.0, 0.0), bins: int = 16) -> Baseline:
        """`fit` on already computed feature values (e.g. one per slip decision)."""
        values, labels = np.asarray(values, np.float64), np.asarray(labels, np.int64)
        if len(values) == 0 or len(values) != len(labels):
            raise ValueError("a baseline needs as many labels as training signals, and at least one")
        edges = np.unique(np.quantile(values, np.linspace(0, 1, bins + 1)[1:-1]))
        where = np.searchsorted(edges, values, side="right")
        overall = np.bincount(labels).argmax()
        votes = np.array([np.bincount(labels[where == b]).argmax() if (where == b).any() else overall
                          for b in range(len(edges) + 1)])
        return cls(name, band, edges, votes)

    def predict_values(self, values: np.ndarray) -> np.ndarray:
        return self.votes[np.searchsorted(self.edges, np.asarray(values, np.float64), side="right")]

    def predict(self, signals: Sequence[np.ndarray]) -> np.ndarray:
        """The class index of each signal."""
        return self.predict_values(features(self.feature, signals, self.band))

    def accuracy(self, signals: Sequence[np.ndarray], labels: np.ndarray) -> float:
        return float((self.predict(signals) == np.asarray(labels)).mean())

    @property
    def thresholds(self) -> list[float]:
        """The edges where the vote changes: the thresholds this baseline amounts to."""
        return [float(e) for e, a, b in zip(self.edges, self.votes[:-1], self.votes[1:]) if a != b]


def features(name: str, signals: Sequence[np.ndarray], band: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
    return np.array([feature(name, s, band) for s in signals])


def fit_all(signals: Sequence[np.ndarray], labels: np.ndarray, band: tuple[float, float]) -> dict[str, Baseline]:
    """Every feature's baseline, fitted on the same training signals."""
    return {name: Baseline.fit(name, signals, labels, band) for name in FEATURES}


def wilson(correct: int, total: int, z: float = 1.96) -> tuple[float, float]:
    """The Wilson score interval of a proportion (95 % for z = 1.96): (low, high)."""
    if total <= 0:
        return (0.0, 1.0)
    p = correct / total
    centre = (p + z * z / (2 * total)) / (1 + z * z / total)
    half = z * math.sqrt(p * (1 - p) / total + z * z / (4 * total * total)) / (1 + z * z / total)
    return (max(0.0, centre - half), min(1.0, centre + half))
