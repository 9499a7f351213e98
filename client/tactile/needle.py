"""Needle-insertion verification (D4.2 section 4.5).

The same generic model as the clamp's (4.6) with other parameters: a 1 s window (10,000
samples) around the largest absolute value of the signal band-passed to 20-100 Hz (a knock,
ringing at hundreds of Hz, does not take it), a 100 Hz low-pass, decimation by 50 to 200
samples, the window's quadratic trend removed (a slow drift), and the residual network (two convolutions with a skip connection, flatten, two dense
layers, softmax; L2 regularised). It tells the success from the three failure modes:

- `border`: the needle hits the bottle's border and is crushed (a very high spike);
- `miss`: the needle misses the bottle (no significant disturbance);
- `cap`: the needle presses the rubber cap without going through.

The verdict's `result` is "the needle went in"; its `label` names the failure mode.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from .detector import EventDetector
from .model import EventModel, load_default
from .preprocessing import Preprocessing

CLASSES = ("success", "border", "miss", "cap")
PREPROCESSING = Preprocessing(window=10_000, lowpass_hz=100.0, decimation=50, scale=50.0,
                              peak_low_hz=20.0, peak_high_hz=100.0, peak_taps=401, detrend=2)


class NeedleDetector(EventDetector):
    """The needle-insertion detector; `model` defaults to the shipped `needle` model."""

    def __init__(self, model: EventModel | None = None) -> None:
        super().__init__("needle_insertion", model if model is not None else _default())


def _default() -> EventModel:
    model = load_default("needle")
    assert isinstance(model, EventModel)
    return model


def train(signals: Sequence[np.ndarray], labels: np.ndarray, *, kernels: int = 8, kernel_size: int = 7,
          hidden: int = 16, l2: float = 1e-3, preprocessing: Preprocessing = PREPROCESSING, name: str = "needle",
          **fit: Any) -> EventModel:
    """A needle model from signals and labels (indices into `CLASSES`); see `train.train_event_model`."""
    from . import train as training

    fit.setdefault("lr", 0.003)
    fit.setdefault("epochs", 15)
    return training.train_event_model(name, signals, labels, CLASSES, preprocessing, arch="residual",
                                      kernels=kernels, kernel_size=kernel_size, hidden=hidden, l2=l2, **fit)
