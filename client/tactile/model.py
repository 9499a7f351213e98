"""The detector models: one versioned file each, pure-NumPy inference (D4.2 sections 4.4-4.7).

`EventModel` is the generic parametrised model of section 4.6: the preprocessing parameters
(window size, the band its peak is found in, low-pass bandwidth, decimation, input scale) and
the network weights are one model, saved in one file. The clamp-click detector and the
needle-insertion detector are two instances: the clamp's has a 40-sample window found in the
click's band, no filter and no decimation; the needle's a 10,000-sample window, a 100 Hz
low-pass and decimation by 50. Two network families exist:

- `shallow` (4.4): Conv1d(1->K, S) - ReLU - global average pooling - Dense(K->H) - ReLU -
  Dense(H->classes); with K=8, S=9, H=4 it has 126 parameters;
- `residual` (4.5): Conv1d(1->C, k, same) - ReLU = h1; Conv1d(C->C, k, same) = h2;
  ReLU(h1 + h2) - flatten - Dense(->H) - ReLU - Dense(H->classes); trained with L2.

`SlipModel` (4.7) reads the log power spectrum of 200-sample windows every 100 samples
(`preprocessing.spectra`) and decides every 10 ms: `gru` (4 stacked GRUs and a dense layer), or the
baselines `mlp` (the current and previous spectrum, two hidden layers) and `tcn` (causal
dilated convolutions). `SlipModel.stream()` gives the per-step streaming state.

File format: a NumPy `.npz` (no pickles) holding the weights by name plus `meta`, UTF-8 JSON:
`format`, `version` (of the format), `name`, `kind` (`event` or `slip`), `arch`, `classes`,
`preprocessing`, `hyper` (layer sizes), `info` (how it was trained). `model_version` is
`name@<first 12 hex of SHA-256 over meta and weights>`: it changes with every retraining and
is what a verdict records; `model_digest` is the whole hex SHA-256.

Provenance (issue 19): `info["training_data"]` = `{"kind": "simulated" | "recorded" | "mixed", "digest":
"<hex SHA-256 of the training recordings>"}`, written by `tracekb tactile train`. Older files
(the shipped ones) have only the text `info["trained_on_data"]`; `provenance` reads both, so a
model trained on the simulator says `simulated` either way, and `unknown` when nothing says.
Every verdict carries it, and `client.tactile.verify` tells it with the verdict.
"""

from __future__ import annotations

import hashlib
import io
import json
import warnings
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from . import _npz
from .preprocessing import SPECTRUM_BINS, SPECTRUM_HOP, SPECTRUM_WINDOW, ModelError, Preprocessing

FORMAT = "tracekb-tactile-model"
VERSION = 1
EVENT_ARCHS = ("shallow", "residual")
SLIP_ARCHS = ("gru", "mlp", "tcn")


# ---- NumPy layers (the exact arithmetic of torch's Conv1d, Linear and GRU) -------------------

def conv1d(x: np.ndarray, weight: np.ndarray, bias: np.ndarray, padding: int = 0, dilation: int = 1,
           left_only: bool = False) -> np.ndarray:
    """(B, Cin, L) * (Cout, Cin, k) -> (B, Cout, L'), cross-correlation like torch.nn.Conv1d."""
    k = weight.shape[2]
    if padding:
        x = np.pad(x, ((0, 0), (0, 0), (padding, 0 if left_only else padding)))
    span = dilation * (k - 1) + 1
    windows = sliding_window_view(x, span, axis=2)[..., ::dilation]        # (B, Cin, L', k)
    b, cin, length = windows.shape[:3]
    columns = windows.transpose(0, 2, 1, 3).reshape(b, length, cin * k)
    return (columns @ weight.reshape(weight.shape[0], -1).T).transpose(0, 2, 1) + bias[None, :, None]


def relu(x: np.ndarray) -> np.ndarray:
    return np.maximum(x, 0.0)


def softmax(x: np.ndarray) -> np.ndarray:
    e = np.exp(x - x.max(axis=-1, keepdims=True))
    return e / e.sum(axis=-1, keepdims=True)


def sigmoid(x: np.ndarray) -> np.ndarray:
    return 0.5 * (1.0 + np.tanh(0.5 * x))


# ---- files ----------------------------------------------------------------------------------

def _digest(meta: Mapping[str, Any], weights: Mapping[str, np.ndarray]) -> str:
    h = hashlib.sha256(json.dumps(meta, sort_keys=True).encode())
    for name in sorted(weights):
        h.update(name.encode())
        h.update(np.ascontiguousarray(weights[name], dtype=np.float32).tobytes())
    return h.hexdigest()


TRAINING_KINDS = ("simulated", "recorded", "mixed", "unknown")


@dataclass(frozen=True)
class Provenance:
    """A model's training data: `trained_on` one of `TRAINING_KINDS`, the training recordings'
    `dataset_digest` (hex SHA-256) when known."""

    trained_on: str
    dataset_digest: str | None = None

    @classmethod
    def of(cls, info: Mapping[str, Any]) -> Provenance:
        data = info.get("training_data")
        if isinstance(data, Mapping) and data.get("kind") in TRAINING_KINDS:
            digest = data.get("digest")
            return cls(str(data["kind"]), str(digest) if digest else None)
        legacy = str(info.get("trained_on_data", "")).lower()
        return cls("simulated" if "simulat" in legacy else "unknown")

    def record(self) -> dict[str, str]:
        """The provenance as a verdict carries it (`dataset_digest` only when known)."""
        return {"trained_on": self.trained_on, **({"dataset_digest": self.dataset_digest} if self.dataset_digest else {})}


class SimulatedModelWarning(UserWarning):
    """A shipped model trained on simulated data only was loaded: its verdicts say so, and
    a service in GMP mode lets them decide nothing until a lab validates the model."""


@dataclass
class _Model:
    name: str
    arch: str
    classes: list[str]
    weights: dict[str, np.ndarray]
    hyper: dict[str, Any] = field(default_factory=dict)
    info: dict[str, Any] = field(default_factory=dict)

    kind = ""

    def _meta(self) -> dict[str, Any]:
        return {"format": FORMAT, "version": VERSION, "name": self.name, "kind": self.kind, "arch": self.arch,
                "classes": list(self.classes), "hyper": self.hyper, "info": self.info,
                "preprocessing": self._preprocessing_meta()}

    def _preprocessing_meta(self) -> dict[str, Any]:
        raise NotImplementedError

    @property
    def model_version(self) -> str:
        """`name@<12 hex>`: identifies these exact parameters."""
        return f"{self.name}@{self.model_digest[:12]}"

    @property
    def model_digest(self) -> str:
        """The hex SHA-256 over meta and weights; `model_version` is its first 12 digits."""
        return _digest(self._meta(), self.weights)

    @property
    def provenance(self) -> Provenance:
        """What the model was trained on (module docstring)."""
        return Provenance.of(self.info)

    def parameter_count(self) -> int:
        return int(sum(w.size for name, w in self.weights.items() if not name.startswith("feature_")))

    def to_bytes(self) -> bytes:
        buffer = io.BytesIO()
        meta = np.frombuffer(json.dumps(self._meta(), sort_keys=True).encode(), dtype=np.uint8)
        np.savez(buffer, meta=meta, **{k: np.asarray(v, np.float32) for k, v in self.weights.items()})
        return buffer.getvalue()

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        path.write_bytes(self.to_bytes())
        return path


@dataclass
class EventModel(_Model):
    """The generic piezoelectric event detector (section 4.6); see the module docstring."""

    preprocessing: Preprocessing = field(default_factory=Preprocessing)
    kind = "event"

    def __post_init__(self) -> None:
        if self.arch not in EVENT_ARCHS:
            raise ModelError(f"event model arch {self.arch!r} is not one of {', '.join(EVENT_ARCHS)}")
        self.weights = {k: np.asarray(v, np.float32) for k, v in self.weights.items()}
        needed = {"shallow": ("conv.weight", "conv.bias", "dense.weight", "dense.bias", "out.weight", "out.bias"),
                  "residual": ("conv1.weight", "conv1.bias", "conv2.weight", "conv2.bias", "dense.weight",
                               "dense.bias", "out.weight", "out.bias")}[self.arch]
        missing = [n for n in needed if n not in self.weights]
        if missing:
            raise ModelError(f"{self.arch} model lacks weights {', '.join(missing)}")
        if self.weights["out.weight"].shape[0] != len(self.classes):
            raise ModelError("the output layer does not match the classes")
        if self.preprocessing.candidates > 1 and len(self.classes) != 2:
            raise ModelError("a model reading several candidate windows decides between two classes only")
        try:   # weights whose shapes do not fit together fail here, not at the first decision
            self.logits(np.zeros((1, self.preprocessing.length)))
        except ValueError as exc:
            raise ModelError(f"the {self.arch} weights do not fit together: {exc}") from None

    def _preprocessing_meta(self) -> dict[str, Any]:
        meta = asdict(self.preprocessing)
        # models without a peak band, candidates or normalisation keep the metadata, and so the
        # version, they had before these existed
        if not self.preprocessing.peak_high_hz:
            for key in ("peak_low_hz", "peak_high_hz", "peak_taps"):
                del meta[key]
        for key, default in (("candidates", 1), ("normalise_lsb", 0.0), ("detrend", 0)):
            if meta[key] == default:
                del meta[key]
        return meta

    def logits(self, inputs: np.ndarray) -> np.ndarray:
        """Network input (B, length), already preprocessed, to logits (B, classes)."""
        w = self.weights
        x = np.asarray(inputs, np.float64)[:, None, :]
        if self.arch == "shallow":
            h = relu(conv1d(x, w["conv.weight"], w["conv.bias"])).mean(axis=2)
        else:
            k = w["conv1.weight"].shape[2]
            h1 = relu(conv1d(x, w["conv1.weight"], w["conv1.bias"], padding=k // 2))
            h2 = conv1d(h1, w["conv2.weight"], w["conv2.bias"], padding=k // 2)
            h = relu(h1 + h2).reshape(len(x), -1)
        h = relu(h @ w["dense.weight"].T + w["dense.bias"])
        return h @ w["out.weight"].T + w["out.bias"]

    def probabilities(self, signals: np.ndarray) -> np.ndarray:
        """Raw signals (n,) or (B, n), LSB, to class probabilities (B, classes).

        With several candidate windows, the event (class 0) is there when any window holds it:
        P(class 0) = sigmoid of the largest margin logit0 - logit1 over the windows.
        """
        inputs = self.preprocessing(signals)
        if inputs.ndim == 2:
            return softmax(self.logits(inputs))
        b, k, length = inputs.shape
        z = self.logits(inputs.reshape(b * k, length)).reshape(b, k, -1)
        p = sigmoid((z[..., 0] - z[..., 1]).max(axis=1))
        return np.stack([p, 1.0 - p], axis=1)


def _gru_layer_step(x: np.ndarray, h: np.ndarray, w: Mapping[str, np.ndarray], layer: int) -> np.ndarray:
    gi = x @ w[f"gru.weight_ih_l{layer}"].T + w[f"gru.bias_ih_l{layer}"]
    gh = h @ w[f"gru.weight_hh_l{layer}"].T + w[f"gru.bias_hh_l{layer}"]
    size = h.shape[-1]
    r = sigmoid(gi[..., :size] + gh[..., :size])
    z = sigmoid(gi[..., size:2 * size] + gh[..., size:2 * size])
    n = np.tanh(gi[..., 2 * size:] + r * gh[..., 2 * size:])
    return (1.0 - z) * n + z * h


@dataclass
class SlipModel(_Model):
    """The streaming slip detector and its baselines (section 4.7); see the module docstring.

    Weights `feature_mean` and `feature_std` (101 each) standardise the spectra.
    """

    kind = "slip"

    def __post_init__(self) -> None:
        if self.arch not in SLIP_ARCHS:
            raise ModelError(f"slip model arch {self.arch!r} is not one of {', '.join(SLIP_ARCHS)}")
        self.weights = {k: np.asarray(v, np.float32) for k, v in self.weights.items()}
        for name in ("feature_mean", "feature_std", "out.weight", "out.bias"):
            if name not in self.weights:
                raise ModelError(f"slip model lacks weights {name}")
        try:
            self.sequence_logits(np.zeros((1, 2, SPECTRUM_BINS)))
        except (KeyError, ValueError) as exc:
            raise ModelError(f"the {self.arch} weights or sizes do not fit together: {exc}") from None

    def _preprocessing_meta(self) -> dict[str, Any]:
        return {"window": SPECTRUM_WINDOW, "hop": SPECTRUM_HOP, "bins": SPECTRUM_BINS, "features": "log10(psd+1e-3)"}

    @property
    def layers(self) -> int:
        return int(self.hyper.get("layers", 0))

    def _standardise(self, features: np.ndarray) -> np.ndarray:
        return (features - self.weights["feature_mean"]) / self.weights["feature_std"]

    def sequence_logits(self, features: np.ndarray) -> np.ndarray:
        """Whole sequences of spectra (B, T, 101) to per-step logits (B, T, 2), causally."""
        w = self.weights
        x = self._standardise(np.asarray(features, np.float64))
        if self.arch == "gru":
            hidden = int(self.hyper["hidden"])
            out = np.empty(x.shape[:2] + (hidden,))
            h = [np.zeros((x.shape[0], hidden)) for _ in range(self.layers)]
            for t in range(x.shape[1]):
                v = x[:, t]
                for layer in range(self.layers):
                    h[layer] = _gru_layer_step(v, h[layer], w, layer)
                    v = h[layer]
                out[:, t] = v
            return out @ w["out.weight"].T + w["out.bias"]
        if self.arch == "mlp":
            previous = np.concatenate([x[:, :1], x[:, :-1]], axis=1)
            v = np.concatenate([previous, x], axis=2)
            for layer in range(self.layers):
                v = relu(v @ w[f"hidden{layer}.weight"].T + w[f"hidden{layer}.bias"])
            return v @ w["out.weight"].T + w["out.bias"]
        v = np.transpose(x, (0, 2, 1))
        for layer in range(self.layers):
            weight = w[f"tcn{layer}.weight"]
            dilation = 2 ** layer
            v = relu(conv1d(v, weight, w[f"tcn{layer}.bias"], padding=dilation * (weight.shape[2] - 1),
                            dilation=dilation, left_only=True))
        return np.transpose(v, (0, 2, 1)) @ w["out.weight"].T + w["out.bias"]

    def stream(self) -> SlipState:
        return SlipState(self)


class SlipState:
    """Per-step state of a `SlipModel`: `step(spectrum) -> P(slip)`, one call per 10 ms."""

    def __init__(self, model: SlipModel) -> None:
        self.model = model
        hidden = int(model.hyper.get("hidden", 0))
        self._h = [np.zeros(hidden) for _ in range(model.layers)] if model.arch == "gru" else []
        self._previous: np.ndarray | None = None
        self._buffers: list[np.ndarray] = []
        if model.arch == "tcn":
            for layer in range(model.layers):
                weight = model.weights[f"tcn{layer}.weight"]
                self._buffers.append(np.zeros(((weight.shape[2] - 1) * 2 ** layer + 1, weight.shape[1])))

    def step(self, spectrum: np.ndarray) -> float:
        m, w = self.model, self.model.weights
        x = m._standardise(np.asarray(spectrum, np.float64))
        if m.arch == "gru":
            v = x
            for layer in range(m.layers):
                self._h[layer] = _gru_layer_step(v, self._h[layer], w, layer)
                v = self._h[layer]
            logits = v @ w["out.weight"].T + w["out.bias"]
        elif m.arch == "mlp":
            previous = x if self._previous is None else self._previous
            self._previous = x
            v = np.concatenate([previous, x])
            for layer in range(m.layers):
                v = relu(v @ w[f"hidden{layer}.weight"].T + w[f"hidden{layer}.bias"])
            logits = v @ w["out.weight"].T + w["out.bias"]
        else:
            # each layer keeps the inputs its newest output needs, zeros before the first step,
            # exactly as the whole-sequence convolution pads every layer's input on the left
            v = x
            for layer, buffer in enumerate(self._buffers):
                buffer[:-1] = buffer[1:]
                buffer[-1] = v
                weight = w[f"tcn{layer}.weight"]
                taps = buffer[:: 2 ** layer]                                   # (k, channels)
                v = relu(np.einsum("ock,kc->o", weight, taps) + w[f"tcn{layer}.bias"])
            logits = v @ w["out.weight"].T + w["out.bias"]
        return float(softmax(logits)[1])


# ---- loading ----------------------------------------------------------------------------------

def from_bytes(data: bytes) -> EventModel | SlipModel:
    """Read a model file's bytes."""
    try:
        meta, weights = _npz.read(data)
    except _npz.NpzError as exc:
        raise ModelError(f"not a tactile model file: {exc}") from None
    if meta.get("format") != FORMAT:
        raise ModelError(f"model metadata does not say format {FORMAT!r}")
    if meta.get("version") != VERSION:
        raise ModelError(f"model format version {meta.get('version')!r} is not {VERSION}")
    try:
        common = dict(name=str(meta["name"]), arch=str(meta["arch"]), classes=list(meta["classes"]),
                      weights=weights, hyper=dict(meta.get("hyper", {})), info=dict(meta.get("info", {})))
        if meta["kind"] == "event":
            return EventModel(**common, preprocessing=Preprocessing(**meta["preprocessing"]))
        if meta["kind"] == "slip":
            return SlipModel(**common)
    except ModelError:
        raise
    except (KeyError, TypeError, ValueError) as exc:
        raise ModelError(f"model metadata is malformed: {exc}") from None
    raise ModelError(f"model kind {meta['kind']!r} is not 'event' or 'slip'")


def load(path: str | Path) -> EventModel | SlipModel:
    """Read a model file."""
    path = Path(path)
    try:
        return from_bytes(path.read_bytes())
    except OSError as exc:
        raise ModelError(f"cannot read {path}: {exc.strerror}") from None


DEFAULTS = ("clamp", "needle", "slip")


_warned: set[str] = set()


def load_default(name: str) -> EventModel | SlipModel:
    """A model shipped with the package (`clamp`, `needle`, `slip`), trained on the simulator only.

    Warns `SimulatedModelWarning` once per model and process: the default detectors load these
    silently otherwise, and an auditor must be able to tell (the verdicts record it too)."""
    if name not in DEFAULTS:
        raise ModelError(f"no shipped model {name!r}; shipped: {', '.join(DEFAULTS)}")
    model = from_bytes(resources.files("tracekb.client.tactile").joinpath(f"models/{name}-sim.npz").read_bytes())
    if model.provenance.trained_on == "simulated" and name not in _warned:
        _warned.add(name)
        warnings.warn(f"the shipped {name} model {model.model_version} was trained on simulated data only; "
                      "its verdicts record trained_on 'simulated'. Validate it on your own recordings "
                      "(tracekb tactile validate) before relying on it", SimulatedModelWarning, stacklevel=3)
    return model
