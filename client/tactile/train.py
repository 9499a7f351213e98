"""Training the tactile detectors with PyTorch on the CPU (the optional extra `train`).

Only this module imports torch, and only when a training function runs; inference
(`client.tactile.model`) needs NumPy alone. Every function returns a NumPy model whose
weights are the trained torch parameters, so what was evaluated here is what the robot runs.

```python
from . import recording, train
from .model import Preprocessing

trials = recording.load_trials(["session1.tactile.npz", "session2.tactile.npz"])
signals, labels = train.examples(trials, classes=("success", "failure"))
model = train.train_event_model("clamp", signals, labels, ("success", "failure"),
                                Preprocessing(window=40), arch="shallow", kernels=8, kernel_size=9)
model.save("clamp.npz")
```

Augmentation (4.4): every training signal is copied `copies` times (216 by default, the
report's factor): each copy gets fresh Gaussian noise (sigma `noise_lsb` ~ 2.5 LSB), a random
number (0-3) of random spikes of about `spike_lsb` (~10 LSB), and every other copy is inverted.
With `gain=(lo, hi)` each copy is first scaled by a log-uniform gain in that range, so that the
network sees quieter events than the recordings hold (the clamp's: see `clamp.GAIN`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from .detector import RATE_TOLERANCE
from .model import EventModel, SlipModel
from .preprocessing import SPECTRUM_BINS, ModelError, Preprocessing, spectra
from .recording import PIEZO_RATE_HZ, Trial


def _torch() -> Any:
    try:
        import torch
    except ImportError:
        raise ModelError("training needs PyTorch: pip install 'tracekb[train]'") from None
    return torch


# ---- data ------------------------------------------------------------------------------------

def examples(trials: Sequence[Trial], classes: Sequence[str], patch: int = 0,
             rate_hz: float = PIEZO_RATE_HZ) -> tuple[list[np.ndarray], np.ndarray]:
    """Signals and class indices of annotated trials (`Recording.trials()`), all at `rate_hz`.

    With classes `("success", "failure")` the label is the trial's outcome; with more classes
    (e.g. `("success", "border", "miss", "cap")`) a failure's label is its segment `note`.
    """
    classes = list(classes)
    signals, labels = [], []
    for trial in trials:
        if not math.isclose(trial.piezo_rate_hz, rate_hz, rel_tol=RATE_TOLERANCE):
            raise ModelError(f"trial at {trial.start:.3f} s is sampled at {trial.piezo_rate_hz:g} Hz, not the"
                             f" model's {rate_hz:g} Hz; resample the recording to {rate_hz:g} Hz")
        label = trial.outcome if len(classes) == 2 or trial.outcome == "success" else trial.note
        if label not in classes:
            raise ModelError(f"trial at {trial.start:.3f} s is labelled {label!r}, not one of {', '.join(classes)}")
        signals.append(trial.piezo[patch])
        labels.append(classes.index(label))
    return signals, np.array(labels, dtype=np.int64)


def augment(signal: np.ndarray, rng: np.random.Generator, copies: int = 216, noise_lsb: float = 2.5,
            spike_lsb: float = 10.0, max_spikes: int = 3, gain: tuple[float, float] = (1.0, 1.0)) -> np.ndarray:
    """`copies` augmented versions of one signal, (copies, n) (see the module docstring)."""
    x = np.asarray(signal, np.float64)
    out = np.repeat(x[None, :], copies, axis=0)
    if tuple(gain) != (1.0, 1.0):       # (no draw otherwise: the other models' data stay as they were)
        out *= np.exp(rng.uniform(np.log(gain[0]), np.log(gain[1]), copies))[:, None]
    out += rng.normal(0.0, noise_lsb, (copies, x.shape[0]))
    for i in range(copies):
        count = int(rng.integers(0, max_spikes + 1))
        where = rng.integers(0, x.shape[0], count)
        out[i, where] += rng.choice([-1.0, 1.0], count) * spike_lsb * rng.uniform(0.8, 1.2, count)
    out[1::2] *= -1.0
    return out


def event_inputs(signals: Sequence[np.ndarray], labels: np.ndarray, preprocessing: Preprocessing,
                 copies: int = 216, seed: int = 0,
                 gain: tuple[float, float] = (1.0, 1.0)) -> tuple[np.ndarray, np.ndarray]:
    """Augmented, preprocessed network inputs (N * copies, length) and their labels."""
    rng = np.random.default_rng(seed)
    xs, ys = [], []
    for signal, label in zip(signals, labels):
        batch = augment(signal, rng, copies, gain=gain) if copies > 1 else np.asarray(signal, np.float64)[None]
        for chunk in range(0, len(batch), 32):          # bounds the FIR's working memory
            xs.append(preprocessing(batch[chunk:chunk + 32]))
        ys.append(np.full(len(batch), label))
    return np.concatenate(xs), np.concatenate(ys)


# ---- networks ----------------------------------------------------------------------------------

def _bag(window: Any, x: Any) -> Any:
    """Logits of windows (B, L), or of bags of candidate windows (B, K, L): the bag's class-0
    margin is its best window's, so that softmax gives `EventModel.probabilities`' answer."""
    if x.dim() == 2:
        return window(x)
    b, k, length = x.shape
    z = window(x.reshape(b * k, length)).reshape(b, k, -1)
    margin = (z[..., 0] - z[..., 1]).max(dim=1).values
    return _torch().stack([margin, _torch().zeros_like(margin)], dim=1)


def _event_network(arch: str, length: int, classes: int, kernels: int, kernel_size: int, hidden: int) -> Any:
    torch = _torch()
    nn = torch.nn

    class Shallow(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.conv = nn.Conv1d(1, kernels, kernel_size)
            self.dense = nn.Linear(kernels, hidden)
            self.out = nn.Linear(hidden, classes)

        def window(self, x: torch.Tensor) -> torch.Tensor:
            h = torch.relu(self.conv(x[:, None, :])).mean(dim=2)
            return self.out(torch.relu(self.dense(h)))

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            return _bag(self.window, x)

    class Residual(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.conv1 = nn.Conv1d(1, kernels, kernel_size, padding=kernel_size // 2)
            self.conv2 = nn.Conv1d(kernels, kernels, kernel_size, padding=kernel_size // 2)
            self.dense = nn.Linear(kernels * length, hidden)
            self.out = nn.Linear(hidden, classes)

        def window(self, x: torch.Tensor) -> torch.Tensor:
            h1 = torch.relu(self.conv1(x[:, None, :]))
            h = torch.relu(h1 + self.conv2(h1)).flatten(1)
            return self.out(torch.relu(self.dense(h)))

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            return _bag(self.window, x)

    if arch == "shallow":
        return Shallow()
    if arch == "residual":
        if kernel_size % 2 == 0:
            raise ModelError("the residual network needs an odd kernel size")
        return Residual()
    raise ModelError(f"event model arch {arch!r} is not 'shallow' or 'residual'")


def _slip_network(arch: str, hidden: int, layers: int, kernel_size: int) -> Any:
    torch = _torch()
    nn = torch.nn
    functional = torch.nn.functional

    class GRU(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.gru = nn.GRU(SPECTRUM_BINS, hidden, num_layers=layers, batch_first=True)
            self.out = nn.Linear(hidden, 2)

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            return self.out(self.gru(x)[0])

    class MLP(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            sizes = [2 * SPECTRUM_BINS] + [hidden] * layers
            for i in range(layers):
                setattr(self, f"hidden{i}", nn.Linear(sizes[i], sizes[i + 1]))
            self.out = nn.Linear(hidden, 2)

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            v = torch.cat([torch.cat([x[:, :1], x[:, :-1]], dim=1), x], dim=2)
            for i in range(layers):
                v = torch.relu(getattr(self, f"hidden{i}")(v))
            return self.out(v)

    class TCN(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            for i in range(layers):
                setattr(self, f"tcn{i}", nn.Conv1d(SPECTRUM_BINS if i == 0 else hidden, hidden, kernel_size,
                                                   dilation=2 ** i))
            self.out = nn.Linear(hidden, 2)

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            v = x.transpose(1, 2)
            for i in range(layers):
                v = torch.relu(getattr(self, f"tcn{i}")(functional.pad(v, ((kernel_size - 1) * 2 ** i, 0))))
            return self.out(v.transpose(1, 2))

    networks = {"gru": GRU, "mlp": MLP, "tcn": TCN}
    if arch not in networks:
        raise ModelError(f"slip model arch {arch!r} is not one of {', '.join(networks)}")
    return networks[arch]()


def _weights(network: Any) -> dict[str, np.ndarray]:
    return {name: value.detach().cpu().numpy().astype(np.float32) for name, value in network.state_dict().items()}


def _fit(network: Any, x: np.ndarray, y: np.ndarray, epochs: int, batch: int, lr: float, weight_decay: float,
         seed: int, mask: np.ndarray | None = None) -> None:
    torch = _torch()
    torch.manual_seed(seed)
    optimiser = torch.optim.Adam(network.parameters(), lr=lr, weight_decay=weight_decay)
    scheduler = torch.optim.lr_scheduler.CosineAnnealingLR(optimiser, max(epochs, 1))
    xt, yt = torch.from_numpy(np.ascontiguousarray(x, np.float32)), torch.from_numpy(np.asarray(y, np.int64))
    mt = None if mask is None else torch.from_numpy(np.asarray(mask, np.float32))
    generator = torch.Generator().manual_seed(seed)
    network.train()
    for _ in range(epochs):
        order = torch.randperm(len(xt), generator=generator)
        for start in range(0, len(xt), batch):
            index = order[start:start + batch]
            logits = network(xt[index])
            loss = torch.nn.functional.cross_entropy(logits.reshape(-1, logits.shape[-1]), yt[index].reshape(-1),
                                                     reduction="none")
            if mt is not None:
                m = mt[index].reshape(-1)
                loss = (loss * m).sum() / m.sum().clamp(min=1.0)
            else:
                loss = loss.mean()
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
        scheduler.step()
    network.eval()


def train_event_model(name: str, signals: Sequence[np.ndarray], labels: np.ndarray, classes: Sequence[str],
                      preprocessing: Preprocessing, *, arch: str = "shallow", kernels: int = 8, kernel_size: int = 9,
                      hidden: int = 4, copies: int = 216, gain: tuple[float, float] = (1.0, 1.0), epochs: int = 8,
                      batch: int = 128, lr: float = 0.01, l2: float = 0.0, seed: int = 0,
                      info: dict[str, Any] | None = None,
                      inputs: tuple[np.ndarray, np.ndarray] | None = None) -> EventModel:
    """Augment, preprocess and fit an event model; `inputs` reuses already augmented inputs."""
    torch = _torch()
    torch.set_num_threads(1)
    x, y = inputs if inputs is not None else event_inputs(signals, labels, preprocessing, copies, seed, gain)
    torch.manual_seed(seed)     # the initial weights too: torch's own seed is random per process
    network = _event_network(arch, preprocessing.length, len(classes), kernels, kernel_size, hidden)
    _fit(network, x, y, epochs, batch, lr, l2, seed)
    return EventModel(name, arch, list(classes), _weights(network),
                      {"kernels": kernels, "kernel_size": kernel_size, "hidden": hidden},
                      {"trained_on": len(signals), "augmented": len(x), "copies": copies, "epochs": epochs,
                       "l2": l2, "seed": seed, **({"gain": list(gain)} if tuple(gain) != (1.0, 1.0) else {}),
                       **(info or {})}, preprocessing)


def _probabilities(model: EventModel, signals: Sequence[np.ndarray] | np.ndarray) -> np.ndarray:
    return np.concatenate([model.probabilities(np.asarray(signals[i:i + 64])) for i in range(0, len(signals), 64)])


def accuracy(model: EventModel, signals: Sequence[np.ndarray] | np.ndarray, labels: np.ndarray) -> float:
    """Share of signals whose most probable class is the label."""
    return float((_probabilities(model, signals).argmax(axis=1) == np.asarray(labels)).mean())


def log_loss(model: EventModel, signals: Sequence[np.ndarray] | np.ndarray, labels: np.ndarray) -> float:
    """Mean negative log-probability of the labels (tells models apart when accuracy saturates)."""
    p = _probabilities(model, signals)[np.arange(len(labels)), np.asarray(labels)]
    return float(-np.log(np.clip(p, 1e-12, 1.0)).mean())


def search_kernels(signals: Sequence[np.ndarray], labels: np.ndarray, val_signals: Sequence[np.ndarray],
                   val_labels: np.ndarray, classes: Sequence[str], preprocessing: Preprocessing,
                   counts: Sequence[int], sizes: Sequence[int], **fit: Any) -> tuple[EventModel, list[dict[str, Any]]]:
    """Grid search of kernel count and size (4.4): the best validation accuracy, then the lowest
    validation log-loss (on a simulator accuracy often saturates), then the fewest parameters."""
    inputs = event_inputs(signals, labels, preprocessing, fit.pop("copies", 216), fit.get("seed", 0),
                          fit.get("gain", (1.0, 1.0)))
    table, best, best_key = [], None, None
    for count in counts:
        for size in sizes:
            model = train_event_model("search", signals, labels, classes, preprocessing, kernels=count,
                                      kernel_size=size, inputs=inputs, **fit)
            score, loss = accuracy(model, val_signals, val_labels), log_loss(model, val_signals, val_labels)
            table.append({"kernels": count, "kernel_size": size, "parameters": model.parameter_count(),
                          "val_accuracy": score, "val_log_loss": loss})
            key = (score, -round(loss, 4), -model.parameter_count())
            if best_key is None or key > best_key:
                best, best_key = model, key
    assert best is not None
    return best, table


# ---- slip --------------------------------------------------------------------------------------

def slip_labels(steps: int, onset: float | None, rate_hz: float = 10_000.0) -> np.ndarray:
    """Per-step labels: step k (decided at sample 100 k + 200) is slip once it is past the onset."""
    times = (np.arange(steps) * 100 + 200) / rate_hz
    return (np.zeros(steps) if onset is None else (times > onset)).astype(np.int64)


def train_slip_model(name: str, signals: Sequence[np.ndarray], onsets: Sequence[float | None], *,
                     arch: str = "gru", hidden: int = 32, layers: int = 4, kernel_size: int = 3,
                     epochs: int = 30, batch: int = 16, lr: float = 0.005, seed: int = 0,
                     info: dict[str, Any] | None = None) -> SlipModel:
    """Fit a slip model on signals (each one test) and their slip onsets (s, or None for no slip)."""
    torch = _torch()
    torch.set_num_threads(1)
    feats = [spectra(s) for s in signals]
    steps = max(len(f) for f in feats)
    x = np.zeros((len(feats), steps, SPECTRUM_BINS), np.float32)
    y = np.zeros((len(feats), steps), np.int64)
    mask = np.zeros((len(feats), steps), np.float32)
    for i, (f, onset) in enumerate(zip(feats, onsets)):
        x[i, :len(f)], y[i, :len(f)], mask[i, :len(f)] = f, slip_labels(len(f), onset), 1.0
    flat = np.concatenate(feats)
    mean, std = flat.mean(axis=0), flat.std(axis=0) + 1e-3
    torch.manual_seed(seed)
    network = _slip_network(arch, hidden, layers, kernel_size)
    _fit(network, (x - mean) / std, y, epochs, batch, lr, 0.0, seed, mask)
    weights = _weights(network)
    weights.update(feature_mean=mean.astype(np.float32), feature_std=std.astype(np.float32))
    return SlipModel(name, arch, ["no_slip", "slip"], weights,
                     {"hidden": hidden, "layers": layers, "kernel_size": kernel_size},
                     {"trained_on": len(signals), "epochs": epochs, "seed": seed, **(info or {})})


def torch_logits(model: EventModel | SlipModel, inputs: np.ndarray) -> np.ndarray:
    """The same model's logits computed by PyTorch (for checking the NumPy inference)."""
    torch = _torch()
    if isinstance(model, EventModel):
        h = model.hyper
        network = _event_network(model.arch, model.preprocessing.length, len(model.classes), h["kernels"],
                                 h["kernel_size"], h["hidden"])
        x = inputs
    else:
        h = model.hyper
        network = _slip_network(model.arch, h["hidden"], h["layers"], h["kernel_size"])
        x = (np.asarray(inputs, np.float64) - model.weights["feature_mean"]) / model.weights["feature_std"]
    # in double precision, as the NumPy inference computes: what is compared is the arithmetic
    # of the two implementations, not float32 rounding
    network.double()
    state = {k: torch.from_numpy(v) for k, v in model.weights.items() if not k.startswith("feature_")}
    network.load_state_dict(state)
    network.eval()
    with torch.no_grad():
        return network(torch.from_numpy(np.ascontiguousarray(x, np.float64))).numpy()
