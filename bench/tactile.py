"""Tactile detectors benchmark, on the simulator (figures on simulated data, not on real sensors).

`python -m bench.tactile [--json] [--save-models DIR] [--only clamp ...]` trains every detector from simulator
seeds and evaluates it on seeds the training never saw, printing each figure beside its
target and the named alternatives:

- clamp click (4.4): a kernel-count/size search for the shallow network, its test accuracy,
  next to an amplitude threshold and the generic residual model (4.6); the transfer test
  (trained on the `panda` setup, evaluated on the `finger` setup); two stress cases outside
  the simulated trials: a click with a knock louder than it (next to the same weights with
  the window on the raw peak) and quiet clicks on noise alone (next to the same network
  trained without the gain augmentation);
- needle insertion (4.5): the residual network's 4-class accuracy (success and the three
  failure modes) and its success/failure accuracy, next to the shallow network; transfer;
- slip (4.7): per-10-ms-decision accuracy and mean detection delay of the 4-layer GRU, next
  to the MLP and TCN baselines;
- grasp presence (4.3): the kinematic check next to counting activated sensels alone;
- latency on one core (NumPy, one decision at a time): clamp and needle decisions, slip steps;
- NumPy inference against PyTorch on the same weights (largest absolute difference of logits).

`--save-models DIR` writes the trained clamp, needle and slip models as the shipped defaults
(`DIR/{clamp,needle,slip}-sim.npz`; with `--only`, those trained). Runs on one thread; a few minutes on one core.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402
from dataclasses import replace  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

from tracekb.client.tactile import clamp, needle, simulator as sim, slip, train  # noqa: E402
from tracekb.client.tactile.grasp import GraspChecker  # noqa: E402
from tracekb.client.tactile.model import EventModel, SlipModel  # noqa: E402
from tracekb.client.tactile.preprocessing import spectra  # noqa: E402

# Seeds: training and validation use x01 and x02; every evaluation uses other seeds.
CLAMP_TRAIN, CLAMP_VAL, CLAMP_TESTS, CLAMP_FINGER, CLAMP_STRESS = 101, 102, (103, 105, 106), 104, 107
NEEDLE_TRAIN, NEEDLE_VAL, NEEDLE_TESTS, NEEDLE_FINGER = 201, 202, (203, 205, 206), 204
SLIP_TRAIN, SLIP_TEST = 301, 303
GRASP_TEST = 403
SIMULATED = {"trained_on_data": "simulator (client.tactile.simulator), not real sensors"}


def _latency(fn: Any, items: list[Any], repeat: int = 3) -> dict[str, float]:
    """Wall-clock and CPU time per call (the CPU time of this thread is what one core spends; the
    wall-clock tail also holds the time other processes on a shared machine took the core)."""
    wall, cpu = [], []
    for _ in range(repeat):
        for item in items:
            started, started_cpu = time.perf_counter(), time.thread_time()
            fn(item)
            cpu.append(time.thread_time() - started_cpu)
            wall.append(time.perf_counter() - started)
    w, c = np.array(wall) * 1e3, np.array(cpu) * 1e3
    return {"p50_ms": float(np.percentile(w, 50)), "p99_ms": float(np.percentile(w, 99)),
            "cpu_p50_ms": float(np.percentile(c, 50)), "cpu_p99_ms": float(np.percentile(c, 99))}


def _latency_text(lat: dict[str, float], target_ms: float) -> str:
    met = "met" if lat["cpu_p99_ms"] <= target_ms else "NOT met"
    return (f"CPU p50 {lat['cpu_p50_ms']:.3f} / p99 {lat['cpu_p99_ms']:.3f} ms (target <= {target_ms:g} ms: {met}),"
            f" wall p50 {lat['p50_ms']:.3f} / p99 {lat['p99_ms']:.3f} ms")


def _threshold_accuracy(train_x: list[np.ndarray], train_y: np.ndarray, x: list[np.ndarray], y: np.ndarray) -> float:
    """The simplest alternative: success when the centred signal's peak exceeds a learned threshold."""
    def peaks(signals: list[np.ndarray]) -> np.ndarray:
        return np.array([np.abs(s - s.mean()).max() for s in signals])

    p = peaks(train_x)
    candidates = np.unique(p)
    best = max(candidates, key=lambda t: ((p >= t) == (train_y == 0)).mean())
    return float(((peaks(x) >= best) == (y == 0)).mean())


def _torch_gap(model: EventModel | SlipModel, inputs: np.ndarray) -> float:
    if isinstance(model, EventModel):
        ours = model.logits(inputs)
    else:
        ours = model.sequence_logits(inputs)
    return float(np.abs(ours - train.torch_logits(model, inputs)).max())


def _tests(dataset: Any, seeds: tuple[int, ...], count: int) -> tuple[list[np.ndarray], np.ndarray]:
    signals: list[np.ndarray] = []
    labels = []
    for seed in seeds:
        x, y = dataset(seed, count)
        signals += x
        labels.append(y)
    return signals, np.concatenate(labels)


def bench_clamp() -> tuple[dict[str, Any], EventModel]:
    xs, ys = sim.clamp_dataset(CLAMP_TRAIN, 120)
    vx, vy = sim.clamp_dataset(CLAMP_VAL, 100)
    tx, ty = _tests(sim.clamp_dataset, CLAMP_TESTS, 400)
    fx, fy = sim.clamp_dataset(CLAMP_FINGER, 400, sim.FINGER)
    started = time.perf_counter()
    model, table = clamp.search(xs, ys, vx, vy, counts=(2, 4, 8), sizes=(5, 9, 15), epochs=4, copies=216, info=SIMULATED)
    search_s = time.perf_counter() - started
    generic = train.train_event_model("clamp-generic", xs, ys, clamp.CLASSES, clamp.PREPROCESSING, arch="residual",
                                      kernels=4, kernel_size=7, hidden=8, l2=1e-4, epochs=4, lr=0.003, copies=216)
    inputs = clamp.PREPROCESSING(np.asarray(tx[:64]))
    # stress cases outside the simulated trials: a knock louder than the click, quiet clicks
    rng = np.random.default_rng(CLAMP_STRESS)
    knocked = [sim.knocked_click(rng) for _ in range(400)]
    quiet = {amp: [sim.quiet_click(rng, amp) for _ in range(200)] for amp in (10, 15, 20, 30, 40)}
    noise = [sim.quiet_click(rng, 0.0) for _ in range(200)]
    raw_peak = EventModel(model.name, model.arch, model.classes, model.weights, model.hyper, model.info,
                          replace(model.preprocessing, peak_low_hz=0.0, peak_high_hz=0.0))
    no_gain = clamp.train(xs, ys, kernels=model.hyper["kernels"], kernel_size=model.hyper["kernel_size"], epochs=4,
                          copies=216, gain=(1.0, 1.0))

    def accepted(m: EventModel, signals: list[np.ndarray]) -> float:
        return train.accuracy(m, signals, np.zeros(len(signals), int))

    result = {
        "test_trials": len(tx), "search": table, "search_s": search_s,
        "chosen": {"kernels": model.hyper["kernels"], "kernel_size": model.hyper["kernel_size"],
                   "parameters": model.parameter_count()},
        "augmented_training_samples": model.info["augmented"],
        "test_accuracy": train.accuracy(model, tx, ty),
        "test_accuracy_threshold": _threshold_accuracy(xs, ys, tx, ty),
        "test_accuracy_generic_residual": train.accuracy(generic, tx, ty),
        "transfer_accuracy_finger": train.accuracy(model, fx, fy),
        "knock_louder_than_click_accepted": accepted(model, knocked),
        "knock_louder_than_click_accepted_raw_peak_window": accepted(raw_peak, knocked),
        "quiet_click_accepted": {amp: accepted(model, s) for amp, s in quiet.items()},
        "quiet_click_accepted_without_gain_augmentation": {amp: accepted(no_gain, s) for amp, s in quiet.items()},
        "noise_only_rejected": 1.0 - accepted(model, noise),
        "latency": _latency(lambda s: model.probabilities(s), tx[:200]),
        "numpy_vs_torch_max_abs": _torch_gap(model, inputs),
        "model_version": model.model_version,
    }
    return result, model


def bench_needle() -> tuple[dict[str, Any], EventModel]:
    xs, ys = sim.needle_dataset(NEEDLE_TRAIN, 240)
    vx, vy = sim.needle_dataset(NEEDLE_VAL, 100)
    tx, ty = _tests(sim.needle_dataset, NEEDLE_TESTS, 400)
    fx, fy = sim.needle_dataset(NEEDLE_FINGER, 200, sim.FINGER)
    inputs = train.event_inputs(xs, ys, needle.PREPROCESSING, copies=36, seed=0)
    model = needle.train(xs, ys, inputs=inputs, copies=36, info=SIMULATED)
    shallow = train.train_event_model("needle-shallow", xs, ys, needle.CLASSES, needle.PREPROCESSING,
                                      arch="shallow", kernels=8, kernel_size=9, hidden=8, epochs=15, lr=0.01,
                                      inputs=inputs, copies=36)

    def predictions(m: EventModel, signals: list[np.ndarray]) -> np.ndarray:
        return np.concatenate([m.probabilities(np.asarray(signals[i:i + 32])).argmax(axis=1)
                               for i in range(0, len(signals), 32)])

    p, ps, pf = predictions(model, tx), predictions(shallow, tx), predictions(model, fx)
    confusion = np.zeros((4, 4), int)
    np.add.at(confusion, (ty, p), 1)
    result = {
        "test_trials": len(tx), "augmented_training_samples": int(len(inputs[0])),
        "parameters": model.parameter_count(),
        "validation_accuracy": float((predictions(model, vx) == vy).mean()),
        "test_accuracy_4class": float((p == ty).mean()),
        "test_accuracy_success_vs_failure": float(((p == 0) == (ty == 0)).mean()),
        "test_confusion": {"rows_true_cols_predicted": list(needle.CLASSES), "counts": confusion.tolist()},
        "test_accuracy_4class_shallow": float((ps == ty).mean()),
        "transfer_accuracy_4class_finger": float((pf == fy).mean()),
        "transfer_accuracy_success_vs_failure_finger": float(((pf == 0) == (fy == 0)).mean()),
        "latency": _latency(lambda s: model.probabilities(s), tx[:200]),
        "numpy_vs_torch_max_abs": _torch_gap(model, needle.PREPROCESSING(np.asarray(tx[:32]))),
        "model_version": model.model_version,
    }
    return result, model


def bench_slip() -> tuple[dict[str, Any], SlipModel]:
    tests_train = sim.slip_dataset(SLIP_TRAIN, 240)
    tests = sim.slip_dataset(SLIP_TEST, 240)
    signals, onsets = [t.piezo for t in tests_train], [t.onset for t in tests_train]
    result: dict[str, Any] = {"training_tests": len(tests_train), "test_tests": len(tests)}
    models: dict[str, SlipModel] = {}
    for arch, layers, epochs in (("gru", 4, 25), ("mlp", 2, 30), ("tcn", 3, 25)):
        started = time.perf_counter()
        model = train.train_slip_model(f"slip-{arch}" if arch != "gru" else "slip", signals, onsets, arch=arch,
                                       hidden=32, layers=layers, epochs=epochs, info=SIMULATED)
        seconds = time.perf_counter() - started
        scores = slip.evaluate(model, [t.piezo for t in tests], [t.onset for t in tests])
        features = spectra(tests[0].piezo)
        state = model.stream()
        result[arch] = {"accuracy": scores.accuracy, "mean_delay_ms": scores.mean_delay_ms,
                        "detected": scores.detected, "missed_within_80ms": scores.missed,
                        "false_alarm_tests": scores.false_alarm_tests, "decisions": scores.decisions,
                        "parameters": model.parameter_count(), "train_s": seconds,
                        "step_latency": _latency(state.step, list(features)),
                        "numpy_vs_torch_max_abs": _torch_gap(model, np.stack([spectra(t.piezo) for t in tests[:8]]))}
        models[arch] = model
    return result, models["gru"]


def bench_grasp() -> dict[str, Any]:
    checker = GraspChecker()
    right = counting = 0
    total = 600
    started = time.perf_counter()
    for i in range(total):
        state = sim.GRASP_STATES[i % 3]
        frames, joints = sim.grasp_scene(GRASP_TEST * 1000 + i, state)
        verdict = checker.check(frames, joints)
        right += verdict.state == state
        # the alternative without kinematics: any contact counts as held
        touching = (frames > checker.threshold).sum() >= checker.min_active
        counting += ("held" if touching else "no_contact") == state
    return {"accuracy": right / total, "accuracy_sensel_count_only": counting / total,
            "ms_per_check": (time.perf_counter() - started) / total * 1e3}


TARGETS = {"clamp": 0.99, "needle": 0.99, "slip_accuracy": 0.986, "slip_delay_ms": 8.5, "event_ms": 1.0, "slip_step_ms": 2.0}


def _ok(good: bool) -> str:
    return "met" if good else "NOT met"


def _clamp_lines(c: dict[str, Any]) -> list[str]:
    return ["clamp click (4.4)",
            "  kernel search (count x size -> val accuracy/log-loss, params): " + "; ".join(
                f"{t['kernels']}x{t['kernel_size']} {t['val_accuracy']:.3f}/{t['val_log_loss']:.4f} {t['parameters']}p"
                for t in c["search"]),
            f"  chosen {c['chosen']['kernels']} kernels of {c['chosen']['kernel_size']}, {c['chosen']['parameters']} parameters,"
            f" {c['augmented_training_samples']} augmented training windows, search {c['search_s']:.0f} s",
            f"  test accuracy on {c['test_trials']} trials {c['test_accuracy']:.4f} (target >= {TARGETS['clamp']}: {_ok(c['test_accuracy'] >= TARGETS['clamp'])})"
            f" | amplitude threshold {c['test_accuracy_threshold']:.4f} | generic residual model {c['test_accuracy_generic_residual']:.4f}",
            f"  transfer panda -> finger {c['transfer_accuracy_finger']:.4f} (the report: 90 % on the real finger)",
            f"  click with a knock 1.5-3x louder, accepted {c['knock_louder_than_click_accepted']:.4f}"
            f" | same weights, window on the raw peak {c['knock_louder_than_click_accepted_raw_peak_window']:.4f}",
            "  quiet clicks on noise (2.5 LSB) accepted: " + ", ".join(
                f"{amp} LSB {share:.3f}" for amp, share in c["quiet_click_accepted"].items())
            + " | trained without the gain augmentation: " + ", ".join(
                f"{amp} LSB {share:.3f}" for amp, share in c["quiet_click_accepted_without_gain_augmentation"].items())
            + f"; noise alone rejected {c['noise_only_rejected']:.3f}",
            f"  per decision {_latency_text(c['latency'], TARGETS['event_ms'])}; NumPy vs torch {c['numpy_vs_torch_max_abs']:.1e}"]


def _needle_lines(n: dict[str, Any]) -> list[str]:
    return ["needle insertion (4.5)",
            f"  residual, {n['parameters']} parameters, {n['augmented_training_samples']} augmented windows;"
            f" validation {n['validation_accuracy']:.4f}",
            f"  test accuracy on {n['test_trials']} trials, 4-class {n['test_accuracy_4class']:.4f} (target >= {TARGETS['needle']}:"
            f" {_ok(n['test_accuracy_4class'] >= TARGETS['needle'])}), success/failure {n['test_accuracy_success_vs_failure']:.4f}"
            f" | shallow network 4-class {n['test_accuracy_4class_shallow']:.4f}",
            f"  confusion (rows true, cols predicted: {', '.join(n['test_confusion']['rows_true_cols_predicted'])}):"
            f" {n['test_confusion']['counts']}",
            f"  transfer panda -> finger 4-class {n['transfer_accuracy_4class_finger']:.4f},"
            f" success/failure {n['transfer_accuracy_success_vs_failure_finger']:.4f}",
            f"  per decision {_latency_text(n['latency'], TARGETS['event_ms'])}; NumPy vs torch {n['numpy_vs_torch_max_abs']:.1e}"]


def _slip_lines(s: dict[str, Any]) -> list[str]:
    lines = [f"slip (4.7), {s['training_tests']} training tests, {s['test_tests']} test tests"]
    for arch in ("gru", "mlp", "tcn"):
        a = s[arch]
        target = ""
        if arch == "gru":
            target = (f" (targets >= 0.986: {_ok(a['accuracy'] >= TARGETS['slip_accuracy'])},"
                      f" <= 8.5 ms: {_ok(a['mean_delay_ms'] <= TARGETS['slip_delay_ms'])})")
        lines.append(f"  {arch:<4} accuracy {a['accuracy']:.4f}, mean delay {a['mean_delay_ms']:.2f} ms{target},"
                     f" missed {a['missed_within_80ms']}/{a['detected'] + a['missed_within_80ms']},"
                     f" tests with a false alarm {a['false_alarm_tests']}/{s['test_tests']}, {a['parameters']} params,"
                     f" NumPy vs torch {a['numpy_vs_torch_max_abs']:.1e}")
        lines.append(f"       per step {_latency_text(a['step_latency'], TARGETS['slip_step_ms'])}")
    gru = s["gru"]["accuracy"]
    lines.append(f"  GRU vs MLP accuracy ratio {gru / s['mlp']['accuracy']:.4f}, GRU vs TCN {gru / s['tcn']['accuracy']:.4f}")
    return lines


def _grasp_lines(g: dict[str, Any]) -> list[str]:
    return ["grasp presence (4.3)",
            f"  kinematic check {g['accuracy']:.4f} | sensel count only {g['accuracy_sensel_count_only']:.4f};"
            f" {g['ms_per_check']:.3f} ms per check"]


SECTIONS = {"clamp": _clamp_lines, "needle": _needle_lines, "slip": _slip_lines, "grasp": _grasp_lines}


def report(r: dict[str, Any]) -> str:
    lines = ["tactile detectors on the SIMULATOR (seeds unseen in training; not figures on real sensors)"]
    for name, section in SECTIONS.items():
        if name in r:
            lines += ["", *section(r[name])]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--save-models", metavar="DIR", help="write the trained models as the shipped defaults")
    parser.add_argument("--only", choices=tuple(SECTIONS), action="append",
                        help="run this detector's part only (repeatable; default: all)")
    args = parser.parse_args()
    only = args.only or tuple(SECTIONS)
    result: dict[str, Any] = {}
    models: dict[str, EventModel | SlipModel] = {}
    for name, run in (("clamp", bench_clamp), ("needle", bench_needle), ("slip", bench_slip)):
        if name in only:
            result[name], models[name] = run()
    if "grasp" in only:
        result["grasp"] = bench_grasp()
    if args.save_models:
        folder = Path(args.save_models)
        folder.mkdir(parents=True, exist_ok=True)
        for name, model in models.items():
            model.save(folder / f"{name}-sim.npz")
    print(json.dumps(result, indent=2) if args.json else report(result))


if __name__ == "__main__":
    main()
