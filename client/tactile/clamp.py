"""Clamp-closure verification by its click (D4.2 section 4.4).

Activate a `SegmentRecorder` before closing the clamp, deactivate it after; the detector
centres the piezoelectric signal and finds the 6 highest peaks, at least 40 samples apart, of
the signal band-passed to the click's band (1.8-4.5 kHz: a knock ringing at 400-900 Hz does not
take a window, and a knock in the band takes one but leaves the click another). It cuts 40
unfiltered samples around each, removes their mean, scales each to its own peak (at least
10 LSB, so noise stays small) and feeds them to the tiny network (`shallow`: the report's has
~128 parameters; the shipped one, chosen by `search` on harder simulated data, more: see
`docs/verification-clients.md`). The clamp closed when any window holds the click; the score
is the model's probability of its answer.

```python
detector = ClampDetector()                  # the shipped model, trained on the simulator only
verdict = detector.detect(segment.recording)
```

Train on your own recordings with `train(...)` (the kernel count and size by `search(...)`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from .detector import EventDetector
from .model import EventModel, load_default
from .preprocessing import Preprocessing

CLASSES = ("success", "failure")
PREPROCESSING = Preprocessing(window=40, lowpass_hz=0.0, decimation=1, scale=50.0,
                              peak_low_hz=1800.0, peak_high_hz=4500.0, candidates=6, normalise_lsb=10.0)
GAIN = (1.0, 1.0)
"""The augmentation's random gain (none by default). The first simulator's clicks were all
50-200 LSB, and a gain of 0.2-1 kept the network from learning that minimum; the harder
conditions' clicks go down to 12 LSB and each window is scaled to its own peak, so the data
themselves show weak clicks. Pass `gain=(0.2, 1.0)` for recordings with only loud clicks."""


class ClampDetector(EventDetector):
    """The clamp-click detector; `model` defaults to the shipped `clamp` model."""

    def __init__(self, model: EventModel | None = None) -> None:
        super().__init__("clamp_click", model if model is not None else _default())


def _default() -> EventModel:
    model = load_default("clamp")
    assert isinstance(model, EventModel)
    return model


def train(signals: Sequence[np.ndarray], labels: np.ndarray, *, kernels: int = 16, kernel_size: int = 15,
          hidden: int = 16, preprocessing: Preprocessing = PREPROCESSING, name: str = "clamp", **fit: Any) -> EventModel:
    """A clamp model from signals and labels (0 = success, 1 = failure); see `train.train_event_model`."""
    from . import train as training

    fit.setdefault("gain", GAIN)
    return training.train_event_model(name, signals, labels, CLASSES, preprocessing, arch="shallow",
                                      kernels=kernels, kernel_size=kernel_size, hidden=hidden, **fit)


def search(signals: Sequence[np.ndarray], labels: np.ndarray, val_signals: Sequence[np.ndarray],
           val_labels: np.ndarray, counts: Sequence[int] = (4, 8, 16), sizes: Sequence[int] = (9, 15),
           **fit: Any) -> tuple[EventModel, list[dict[str, Any]]]:
    """Kernel count and size by grid search on validation accuracy (4.4); returns the best model and the table."""
    from . import train as training

    fit.setdefault("gain", GAIN)
    fit.setdefault("hidden", 16)
    best, table = training.search_kernels(signals, labels, val_signals, val_labels, CLASSES, PREPROCESSING,
                                          counts, sizes, arch="shallow", **fit)
    best.name = "clamp"
    return best, table
