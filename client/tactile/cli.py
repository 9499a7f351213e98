"""`tracekb tactile ...`: inspect recordings and run a detector on them.

```sh
tracekb tactile inspect session.tactile.npz           # sensors, rates, segments, trials
tracekb tactile inspect session.tactile.npz --json
tracekb tactile detect clamp segment.tactile.npz      # the verdict as JSON (shipped or --model FILE)
tracekb tactile detect clamp session.tactile.npz      # several trials: a JSON list, a verdict per trial
tracekb tactile simulate clamp out.tactile.npz --trials 10 --seed 1
tracekb tactile train clamp model.npz a.tactile.npz b.tactile.npz   # needs the `train` extra (torch)
tracekb tactile validate model.npz lab-1.tactile.npz lab-2.tactile.npz --out report   # report.json, report.txt
tracekb tactile mark-validated report.json --signer ada --url URL --token T   # the signed act; asks the password
```

`validate` writes the validation report (`client.tactile.validation`): the confusion matrix, the
accuracy with its 95 % Wilson interval, the recordings' and the model's digests. A signer marks
the model validated with it (`mark-validated`, or `POST /models/{model_digest}/validation`); the
password is asked for on the terminal, or read from stdin's first line, never an argument.

Errors are one line on stderr and exit code 1 (2 for usage errors, from argparse, and for a
missing token or password).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from .model import EventModel, ModelError, SlipModel
from .recording import Recording, RecordingError, load


def summary(recording: Recording) -> dict[str, Any]:
    """What `inspect` prints: the recording's make-up, its segments and its annotated trials."""
    trials = recording.trials()
    return {
        "sensor_ids": recording.sensor_ids,
        "piezo_rate_hz": recording.piezo_rate_hz,
        "frames_rate_hz": recording.frames_rate_hz,
        "duration_s": round(recording.duration, 6),
        "piezo_samples": int(recording.piezo.shape[1]),
        "frames": int(recording.frames.shape[1]),
        "joints": int(recording.joints.shape[1]),
        "segments": dict(Counter(s.label for s in recording.segments)),
        "trials": dict(Counter(t.outcome + (f"/{t.note}" if t.note else "") for t in trials)),
        "slip_onsets_s": recording.slip_onsets(),
        "piezo_lsb": [{"sensor_id": sid, "rms": round(float(np.sqrt(np.mean(p ** 2))) if p.size else 0.0, 3),
                       "peak": round(float(np.abs(p).max()) if p.size else 0.0, 3)}
                      for sid, p in zip(recording.sensor_ids, recording.piezo)],
        "info": recording.info,
    }


def _text(info: dict[str, Any]) -> str:
    lines = [f"sensors     {', '.join(info['sensor_ids'])}",
             f"piezo       {info['piezo_samples']} samples at {info['piezo_rate_hz']:g} Hz ({info['duration_s']:.3f} s)",
             f"frames      {info['frames']} of 8x8 at {info['frames_rate_hz']:g} Hz, {info['joints']} joints",
             "segments    " + (", ".join(f"{k} {v}" for k, v in info["segments"].items()) or "none"),
             "trials      " + (", ".join(f"{k} {v}" for k, v in info["trials"].items()) or "none")]
    if info["slip_onsets_s"]:
        lines.append("slip onsets " + ", ".join(f"{t:.4f} s" for t in info["slip_onsets_s"]))
    for p in info["piezo_lsb"]:
        lines.append(f"piezo of {p['sensor_id']}: rms {p['rms']} LSB, peak {p['peak']} LSB")
    return "\n".join(lines)


def _detect(kind: str, path: str, model_path: str | None) -> dict[str, Any] | list[dict[str, Any]]:
    """One verdict for a recording with at most one operating segment, a list (one per segment,
    in time order) for a session of several trials."""
    from . import clamp, grasp, needle, slip
    from .model import load as load_model

    recording = load(path)
    model = load_model(model_path) if model_path else None
    if kind == "grasp":
        return grasp.GraspChecker().detect(recording).evidence()
    several = len(recording.operating()) > 1
    if kind == "slip":
        if model is not None and not isinstance(model, SlipModel):
            raise ModelError(f"{model_path} is not a slip model")
        if several:
            return [verdict.evidence() for verdict in slip.detect_trials(recording, model)]
        return slip.detect(recording, model).evidence()
    if model is not None and not isinstance(model, EventModel):
        raise ModelError(f"{model_path} is not an event model")
    detector = clamp.ClampDetector(model) if kind == "clamp" else needle.NeedleDetector(model)
    if several:
        return [verdict.evidence() for verdict in detector.detect_trials(recording)]
    return detector.detect(recording).evidence()


def _training_data(paths: list[str], recordings: list[Recording]) -> dict[str, str]:
    """The provenance a trained model records (`model.Provenance`): simulated, recorded or mixed,
    and the digest of the training recordings."""
    from .validation import dataset_digest

    simulated = [bool(r.info.get("simulated", False)) for r in recordings]
    kind = "simulated" if all(simulated) else "recorded" if not any(simulated) else "mixed"
    digests = []
    for path in paths:
        with open(path, "rb") as f:
            digests.append(hashlib.sha256(f.read()).hexdigest())
    return {"kind": kind, "digest": dataset_digest(digests)}


def _validate(args: argparse.Namespace) -> str:
    from . import validation
    from .model import load as load_model

    report = validation.validate(load_model(args.model), args.files)
    text = validation.text(report)
    if args.out:
        out = Path(args.out)
        out.with_suffix(".json").write_text(json.dumps(report, indent=2, sort_keys=True) + "\n")
        out.with_suffix(".txt").write_text(text + "\n")
        return (f"wrote {out.with_suffix('.json')} and {out.with_suffix('.txt')}: accuracy {report['accuracy']:.3f} "
                f"on {report['trials']} trials, 95 % CI [{report['accuracy_ci95'][0]:.3f}, "
                f"{report['accuracy_ci95'][1]:.3f}]")
    return json.dumps(report, indent=2, sort_keys=True) if args.json else text


def _mark_validated(args: argparse.Namespace) -> int:
    from ..errors import KBError
    from ..signer_admin import NoPassword, read_passwords
    from ..sync_client import KBClient

    if not args.token:
        print("tracekb tactile: mark-validated needs --token (or TRACEKB_TOKEN)", file=sys.stderr)
        return 2
    try:
        report = json.loads(Path(args.report).read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        print(f"tracekb tactile: cannot read the report {args.report}: {exc}".replace("\n", " "), file=sys.stderr)
        return 1
    digest = report.get("model_digest") if isinstance(report, dict) else None
    if not isinstance(digest, str):
        print(f"tracekb tactile: {args.report} is not a validation report (no model_digest)", file=sys.stderr)
        return 1
    try:
        (password,) = read_passwords(1, [f"signing password of {args.signer}: "])
        with KBClient(args.url, args.token, retries=0) as kb:
            done = kb.validate_model(digest, report, signer=args.signer, password=password, reason=args.reason)
    except NoPassword as exc:
        print(f"tracekb tactile: mark-validated: {exc}", file=sys.stderr)
        return 2
    except KBError as exc:
        print(f"tracekb tactile: mark-validated: {exc}".replace("\n", " "), file=sys.stderr)
        return 1
    print(f"model {digest[:12]} validated, signed by {done['printed_name']} ({done['signer']}); "
          f"journal entries {done['tx']} and {done['record_tx']}")
    return 0


def _train(args: argparse.Namespace) -> EventModel | SlipModel:
    from . import clamp, needle, slip, train as training

    recordings = [load(path) for path in args.files]
    fit: dict[str, Any] = {"seed": args.seed, "info": {"recordings": [str(p) for p in args.files],
                                                       "training_data": _training_data(args.files, recordings)}}
    if args.epochs is not None:
        if args.epochs < 1:
            raise ModelError("--epochs must be at least 1")
        fit["epochs"] = args.epochs
    if args.detector == "slip":
        signals, onsets = slip.tests_from(recordings)
        if not signals:
            raise RecordingError("the recordings hold no operating segments")
        return training.train_slip_model("slip", signals, onsets, **fit)
    if args.copies < 1:
        raise ModelError("--copies must be at least 1")
    task = clamp if args.detector == "clamp" else needle
    trials = [trial for recording in recordings for trial in recording.trials()]
    if not trials:
        raise RecordingError("the recordings hold no annotated trials (operating segments followed by an outcome)")
    signals, labels = training.examples(trials, task.CLASSES, rate_hz=task.PREPROCESSING.rate_hz)
    return task.train(signals, labels, copies=args.copies, **fit)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="tracekb tactile", description="tactile recordings and detectors")
    commands = parser.add_subparsers(dest="command", required=True)
    inspect = commands.add_parser("inspect", help="describe a recording file")
    inspect.add_argument("file")
    inspect.add_argument("--json", action="store_true", help="print JSON")
    detect = commands.add_parser("detect", help="run a detector on each of a recording's operating segments")
    detect.add_argument("detector", choices=("clamp", "needle", "slip", "grasp"))
    detect.add_argument("file")
    detect.add_argument("--model", help="a model file (default: the shipped one, trained on the simulator)")
    learn = commands.add_parser("train", help="train a detector on annotated recordings (needs torch)")
    learn.add_argument("detector", choices=("clamp", "needle", "slip"))
    learn.add_argument("out", help="the model file to write")
    learn.add_argument("files", nargs="+", help="annotated recordings")
    learn.add_argument("--epochs", type=int, help="training epochs (default: the detector's)")
    learn.add_argument("--copies", type=int, default=216, help="augmented copies per trial (clamp/needle; default 216)")
    learn.add_argument("--seed", type=int, default=0)
    check = commands.add_parser("validate", help="validate a model on annotated recordings: the validation report")
    check.add_argument("model", help="the model file")
    check.add_argument("files", nargs="+", help="annotated recordings (the lab's own)")
    check.add_argument("--out", help="write OUT.json and OUT.txt instead of printing the text")
    check.add_argument("--json", action="store_true", help="print the report's JSON")
    mark = commands.add_parser("mark-validated", help="mark a model validated with a validation report: a "
                                                      "signed act on a running service")
    mark.add_argument("report", help="the report's JSON (validate --out)")
    mark.add_argument("--signer", required=True, help="the signer's id; the password is asked for")
    mark.add_argument("--reason", help="journaled with the act")
    mark.add_argument("--url", default="http://127.0.0.1:8000")
    mark.add_argument("--token", default=os.environ.get("TRACEKB_TOKEN"), help="an auditor's or admin's token")
    simulate = commands.add_parser("simulate", help="write a simulated, annotated session")
    simulate.add_argument("task", choices=("clamp", "needle", "slip"))
    simulate.add_argument("file")
    simulate.add_argument("--trials", type=int, default=10)
    simulate.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    if args.command == "mark-validated":
        return _mark_validated(args)
    try:
        if args.command == "inspect":
            info = summary(load(args.file))
            print(json.dumps(info, indent=2) if args.json else _text(info))
        elif args.command == "detect":
            print(json.dumps(_detect(args.detector, args.file, args.model), indent=2))
        elif args.command == "validate":
            print(_validate(args))
        elif args.command == "train":
            model = _train(args)
            model.save(args.out)
            print(f"wrote {model.model_version} ({model.parameter_count()} parameters) to {args.out}")
        else:
            from .simulator import session

            if args.trials < 1:
                raise RecordingError("--trials must be at least 1")
            session(args.seed, args.task, args.trials).save(args.file)
            print(f"wrote {args.trials} simulated {args.task} trials to {args.file}")
    except (RecordingError, ModelError, OSError) as exc:
        print(f"tracekb tactile: {exc}".replace("\n", " "), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
