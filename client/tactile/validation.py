"""Validating a model on a lab's own annotated recordings (issue 19; GAMP 5 style).

`validate(model, paths)` runs the model on every annotated trial of the recordings and returns
the validation report, a JSON object (`format` `tracekb-model-validation`, `version` 1):

| key                      | what                                                              |
|--------------------------|-------------------------------------------------------------------|
| `model`, `model_version`, `model_digest` | the model validated (its whole hex SHA-256)        |
| `trained_on`, `training_data_digest` | the model's own training-data provenance              |
| `classes`                | the labels, in the confusion matrix's order                       |
| `confusion`              | `confusion[i][j]`: trials annotated `classes[i]`, predicted `classes[j]` |
| `trials`, `correct`, `accuracy` | counts and the fraction right                              |
| `accuracy_ci95`          | the Wilson score interval at 95 % (`ci_method`)                   |
| `recordings`             | per file: `file` (its name), `sha256`, `simulated`, `trials`      |
| `recordings_digest`      | hex SHA-256 over the files' digests, sorted: the data set's digest |
| `created`                | RFC 3339 UTC                                                      |

`text(report)` is the same as a page a person reads. A signer then marks the model validated
with `POST /models/{model_digest}/validation` (the service refuses a report whose recordings are
all simulated): that act, not the report file, is what a service in GMP mode reads.

Event models (clamp, needle) are judged per trial with the label the training uses (the outcome,
or a failure's note for more than two classes); slip models per operating segment, `slip` when a
slip segment begins inside it, else `no_slip`.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Sequence
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from .detector import Stretch
from .model import EventModel, ModelError, SlipModel
from .recording import RecordingError, load

FORMAT = "tracekb-model-validation"
Z95 = 1.959963984540054


def wilson(correct: int, total: int, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval of a proportion `correct / total` (0..1 both ends)."""
    if total <= 0:
        raise ValueError("a confidence interval needs at least one trial")
    p = correct / total
    denominator = 1 + z * z / total
    centre = (p + z * z / (2 * total)) / denominator
    half = z * math.sqrt(p * (1 - p) / total + z * z / (4 * total * total)) / denominator
    return max(0.0, centre - half), min(1.0, centre + half)


def _event_cases(model: EventModel, recording: Any) -> list[tuple[str, str]]:
    from .train import examples

    signals, labels = examples(recording.trials(), model.classes, rate_hz=model.preprocessing.rate_hz)
    out = []
    for signal, label in zip(signals, labels):
        predicted = int(model.probabilities(np.asarray(signal, np.float32))[0].argmax())
        out.append((model.classes[int(label)], model.classes[predicted]))
    return out


def _slip_cases(model: SlipModel, recording: Any) -> list[tuple[str, str]]:
    from .slip import _replay, tests_from

    signals, onsets = tests_from([recording])
    return [("no_slip" if onset is None else "slip", _replay(Stretch(signal, {}), model).label)
            for signal, onset in zip(signals, onsets)]


def validate(model: EventModel | SlipModel, paths: Sequence[str | Path]) -> dict[str, Any]:
    """The validation report of `model` on the annotated recordings at `paths` (module docstring)."""
    if not paths:
        raise RecordingError("validation needs at least one recording")
    classes = list(model.classes) if isinstance(model, EventModel) else ["no_slip", "slip"]
    matrix = [[0] * len(classes) for _ in classes]
    files = []
    for path in paths:
        path = Path(path)
        try:
            data = path.read_bytes()
        except OSError as exc:
            raise RecordingError(f"cannot read {path}: {exc.strerror}") from None
        recording = load(path)
        cases = _event_cases(model, recording) if isinstance(model, EventModel) else _slip_cases(model, recording)
        for truth, predicted in cases:
            matrix[classes.index(truth)][classes.index(predicted)] += 1
        files.append({"file": path.name, "sha256": hashlib.sha256(data).hexdigest(),
                      "simulated": bool(recording.info.get("simulated", False)), "trials": len(cases)})
    total = sum(map(sum, matrix))
    if total == 0:
        raise RecordingError("the recordings hold no annotated trials (operating segments followed by an outcome)")
    correct = sum(matrix[i][i] for i in range(len(classes)))
    low, high = wilson(correct, total)
    provenance = model.provenance
    return {
        "format": FORMAT, "version": 1, "model": model.name, "model_version": model.model_version,
        "model_digest": model.model_digest, "trained_on": provenance.trained_on,
        "training_data_digest": provenance.dataset_digest, "classes": classes, "confusion": matrix,
        "trials": total, "correct": correct, "accuracy": round(correct / total, 6),
        "accuracy_ci95": [round(low, 6), round(high, 6)], "ci_method": "Wilson score interval, 95 %",
        "recordings": files, "recordings_digest": dataset_digest(f["sha256"] for f in files),
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds").replace("+00:00", "Z"),
    }


def dataset_digest(digests: Any) -> str:
    """Hex SHA-256 over recordings' hex digests, sorted and one a line: a data set's digest,
    whatever the order or the names of its files."""
    return hashlib.sha256("".join(d + "\n" for d in sorted(digests)).encode()).hexdigest()


def text(report: dict[str, Any]) -> str:
    """The report as a page a person reads."""
    classes = report["classes"]
    width = max(9, *(len(c) for c in classes)) + 2
    low, high = report["accuracy_ci95"]
    lines = [f"Validation of {report['model_version']}",
             f"model digest   {report['model_digest']}",
             f"trained on     {report['trained_on']} data"
             + (f", dataset {report['training_data_digest']}" if report.get("training_data_digest") else ""),
             f"recordings     {len(report['recordings'])}, data set digest {report['recordings_digest']}"]
    for f in report["recordings"]:
        lines.append(f"  {f['sha256']}  {f['trials']:4d} trials  {'SIMULATED' if f['simulated'] else 'recorded '}"
                     f"  {f['file']}")
    lines += ["", f"accuracy       {report['accuracy']:.3f} ({report['correct']} of {report['trials']} trials), "
                  f"95 % CI [{low:.3f}, {high:.3f}] ({report['ci_method']})",
              "", "confusion matrix (rows: annotated, columns: predicted)",
              " " * width + "".join(f"{c:>{width}}" for c in classes)]
    for c, row in zip(classes, report["confusion"]):
        lines.append(f"{c:<{width}}" + "".join(f"{n:>{width}}" for n in row))
    if all(f["simulated"] for f in report["recordings"]):
        lines += ["", "All recordings are simulated: this report cannot mark the model validated."]
    lines += ["", f"created {report['created']}; mark validated: POST /models/{report['model_digest']}/validation"]
    return "\n".join(lines)


__all__ = ["FORMAT", "ModelError", "dataset_digest", "text", "validate", "wilson"]
