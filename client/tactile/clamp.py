"""Clamp-closure verification by its click (D4.2 section 4.4).

Activate a `SegmentRecorder` before closing the clamp, deactivate it after; the detector
centres the piezoelectric signal, cuts 40 samples around its largest absolute value in the
click's band (1.8-4.5 kHz, so that a louder knock, ringing at 400-900 Hz, does not take the
window), removes their mean and feeds them to the tiny network (`shallow`: the report's has
~128 parameters; the shipped one, chosen by `search`, 94). The result is "the clamp closed"
(the click was there) with the model's probability as its score.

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
                              peak_low_hz=1800.0, peak_high_hz=4500.0)
GAIN = (0.2, 1.0)
"""The augmentation's random gain: the training clicks (50-200 LSB in the simulator) are also
shown down to a fifth, 4x the noise, or the network learns a minimum amplitude, not the click."""


class ClampDetector(EventDetector):
    """The clamp-click detector; `model` defaults to the shipped `clamp` model."""

    def __init__(self, model: EventModel | None = None) -> None:
        super().__init__("clamp_click", model if model is not None else _default())


def _default() -> EventModel:
    model = load_default("clamp")
    assert isinstance(model, EventModel)
    return model


def train(signals: Sequence[np.ndarray], labels: np.ndarray, *, kernels: int = 8, kernel_size: int = 9,
          hidden: int = 4, preprocessing: Preprocessing = PREPROCESSING, name: str = "clamp", **fit: Any) -> EventModel:
    """A clamp model from signals and labels (0 = success, 1 = failure); see `train.train_event_model`."""
    from . import train as training

    fit.setdefault("gain", GAIN)
    return training.train_event_model(name, signals, labels, CLASSES, preprocessing, arch="shallow",
                                      kernels=kernels, kernel_size=kernel_size, hidden=hidden, **fit)


def search(signals: Sequence[np.ndarray], labels: np.ndarray, val_signals: Sequence[np.ndarray],
           val_labels: np.ndarray, counts: Sequence[int] = (2, 4, 8), sizes: Sequence[int] = (5, 9, 15),
           **fit: Any) -> tuple[EventModel, list[dict[str, Any]]]:
    """Kernel count and size by grid search on validation accuracy (4.4); returns the best model and the table."""
    from . import train as training

    fit.setdefault("gain", GAIN)
    best, table = training.search_kernels(signals, labels, val_signals, val_labels, CLASSES, PREPROCESSING,
                                          counts, sizes, arch="shallow", **fit)
    best.name = "clamp"
    return best, table
