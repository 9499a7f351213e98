"""Tactile detectors benchmark, on the simulator (figures on simulated data, not on real sensors).

`python -m bench.tactile [--json] [--save-models DIR] [--only clamp ...]` trains every detector
on the simulator's `train` condition family (training and model selection see nothing else)
and measures it on the held-out family (`simulator.HELD_OUT`), which nothing before the final
figures drew from, and on another system (the `transfer` family, the finger). Every accuracy
comes with its 95 % Wilson interval, beside the four no-learning baselines of
`client.tactile.baselines` fitted on the training split, and with the margin over the best one:

- clamp click (4.4): a kernel-count search for the shallow network on candidate windows, its
  held-out accuracy, the same network on one window, the previously shipped model, the train
  family's unseen seeds, the transfer; stress cases outside the simulated trials (a click with
  a knock louder than it, quiet clicks, noise alone);
- needle insertion (4.5): the residual network's 4-class and success/failure accuracy, its
  confusion matrix, the previously shipped model, the transfer;
- slip (4.7): per-10-ms-decision accuracy and mean detection delay of the 4-layer GRU, next
  to the MLP and TCN, the baselines per decision and the previously shipped GRU;
- grasp presence (4.3): the kinematic check next to counting activated sensels alone;
- latency on one core (NumPy, one decision at a time): clamp and needle decisions, slip steps;
- NumPy inference against PyTorch on the same weights (largest absolute difference of logits).

`--family sealed` trains nothing: it evaluates the SHIPPED models, beside the baselines fitted on
the same training split, on the `sealed` family (`simulator.SEALED`, fixed before any figure on
it) from its own seeds, the whole family and each condition, with the margin over the best
baseline (issue 19 item 5: the one look at that family). `--needle-speed` times the shipped
needle model's decision with the current preprocessing beside the previous one (`_previous_pipeline`),
interleaved in one run, and checks their verdicts agree.

`--save-models DIR` writes the trained clamp, needle and slip models as the shipped defaults
(`DIR/{clamp,needle,slip}-sim.npz`; with `--only`, those trained). Seeded and on one thread:
the same run writes the same files. About 5 minutes per detector on one free core.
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

from tracekb.client.tactile import baselines, clamp, needle, simulator as sim, slip, train  # noqa: E402
from tracekb.client.tactile.grasp import GraspChecker  # noqa: E402
from tracekb.client.tactile.model import EventModel, SlipModel, load_default, softmax  # noqa: E402
from tracekb.client.tactile.preprocessing import spectra  # noqa: E402

# Seeds: training and validation use x01 and x02; every evaluation uses other seeds.
CLAMP_TRAIN, CLAMP_VAL, CLAMP_TESTS, CLAMP_FINGER, CLAMP_STRESS = 101, 102, (103, 105, 106), 104, 107
NEEDLE_TRAIN, NEEDLE_VAL, NEEDLE_TESTS, NEEDLE_FINGER = 201, 202, (203, 205, 206), 204
SLIP_TRAIN, SLIP_TEST = 301, 303
GRASP_TEST = 403
SIMULATED = {"trained_on_data": "simulator (client.tactile.simulator), not real sensors"}
# Conditions: training and model selection see the `train` family only; the final figures are
# on the held-out family, which nothing before them has seen, and on another system (`transfer`).
TRAIN, HELD, TRANSFER = sim.family("train"), sim.family(sim.HELD_OUT), sim.family("transfer")
CLAMP_BAND, NEEDLE_BAND, SLIP_BAND = (1800.0, 4500.0), (0.0, 100.0), (1000.0, 4000.0)
GOAL_CLAMP = 0.95
# The sealed family's seeds (fixed with the family, before any figure on it; no other part of the
# project uses 5xx): 5 x 400 clamp trials, 5 x 400 needle trials, 2 x 240 slip tests.
SEALED_CLAMP, SEALED_NEEDLE, SEALED_SLIP = (511, 512, 513, 514, 515), (521, 522, 523, 524, 525), (531, 532)
SEALED_COUNTS = {"clamp": 400, "needle": 400, "slip": 240}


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


def _torch_gap(model: EventModel | SlipModel, inputs: np.ndarray) -> float:
    if isinstance(model, EventModel):
        ours = model.logits(inputs)
    else:
        ours = model.sequence_logits(inputs)
    return float(np.abs(ours - train.torch_logits(model, inputs)).max())


def _tests(dataset: Any, seeds: tuple[int, ...], count: int, conditions: tuple[sim.Condition, ...]
           ) -> tuple[list[np.ndarray], np.ndarray]:
    signals: list[np.ndarray] = []
    labels = []
    for seed in seeds:
        x, y = dataset(seed, count, conditions=conditions)
        signals += x
        labels.append(y)
    return signals, np.concatenate(labels)


def _score(correct: int, total: int) -> dict[str, Any]:
    """An accuracy with its 95 % Wilson interval."""
    low, high = baselines.wilson(int(correct), int(total))
    return {"accuracy": correct / max(total, 1), "ci95": [low, high], "n": int(total)}


def _scored(predicted: np.ndarray, truth: np.ndarray) -> dict[str, Any]:
    return _score(int((np.asarray(predicted) == np.asarray(truth)).sum()), len(truth))


def _versus(model: dict[str, Any], base: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """The model's margin over the best baseline on the same data, and whether it is clear: the
    model's interval lies wholly above the best baseline's."""
    best = max(base, key=lambda name: base[name]["accuracy"])
    return {"best_baseline": best, "margin": model["accuracy"] - base[best]["accuracy"],
            "clear": model["ci95"][0] > base[best]["ci95"][1]}


def _evaluate_event(model: EventModel, fitted: dict[str, baselines.Baseline], x: list[np.ndarray], y: np.ndarray,
                    binary: bool = False) -> dict[str, Any]:
    """The model and every baseline on (x, y); `binary` scores success against any failure."""
    def as_task(labels: np.ndarray) -> np.ndarray:
        return (np.asarray(labels) != 0).astype(int) if binary else np.asarray(labels)

    model_score = _scored(as_task(_predictions(model, x)), as_task(y))
    base = {name: _scored(as_task(b.predict(x)), as_task(y)) for name, b in fitted.items()}
    return {"model": model_score, "baselines": base, **_versus(model_score, base)}


def _predictions(m: EventModel, signals: list[np.ndarray]) -> np.ndarray:
    return np.concatenate([m.probabilities(np.asarray(signals[i:i + 32])).argmax(axis=1)
                           for i in range(0, len(signals), 32)])


def _names(conditions: tuple[sim.Condition, ...]) -> list[str]:
    return [c.name for c in conditions]


def bench_clamp() -> tuple[dict[str, Any], EventModel]:
    xs, ys = sim.clamp_dataset(CLAMP_TRAIN, 1440, conditions=TRAIN)
    vx, vy = sim.clamp_dataset(CLAMP_VAL, 400, conditions=TRAIN)
    seen_x, seen_y = _tests(sim.clamp_dataset, CLAMP_TESTS, 400, TRAIN)
    held_x, held_y = _tests(sim.clamp_dataset, CLAMP_TESTS, 400, HELD)
    fx, fy = sim.clamp_dataset(CLAMP_FINGER, 600, conditions=TRANSFER)
    started = time.perf_counter()
    model, table = clamp.search(xs, ys, vx, vy, counts=(8, 16), sizes=(15,), epochs=16, copies=48,
                                info={**SIMULATED, "conditions": _names(TRAIN), "family": "train"})
    search_s = time.perf_counter() - started
    fitted = baselines.fit_all(xs, ys, CLAMP_BAND)          # the training split only
    one_window = train.train_event_model(
        "clamp-one-window", xs, ys, clamp.CLASSES, replace(clamp.PREPROCESSING, candidates=1), arch="shallow",
        kernels=model.hyper["kernels"], kernel_size=model.hyper["kernel_size"], hidden=model.hyper["hidden"],
        epochs=16, copies=48)
    previous = load_default("clamp")        # the shipped model before this run (--save-models writes after)
    # stress cases outside the simulated trials: a knock louder than the click, quiet clicks
    rng = np.random.default_rng(CLAMP_STRESS)
    knocked = [sim.knocked_click(rng) for _ in range(400)]
    quiet = {amp: [sim.quiet_click(rng, amp) for _ in range(200)] for amp in (10, 15, 20, 30, 40)}
    noise = [sim.quiet_click(rng, 0.0) for _ in range(200)]

    def accepted(m: EventModel, signals: list[np.ndarray]) -> float:
        return train.accuracy(m, signals, np.zeros(len(signals), int))

    held = _evaluate_event(model, fitted, held_x, held_y)
    result = {
        "training": {"trials": len(xs), "conditions": _names(TRAIN), "validation_trials": len(vx)},
        "search": table, "search_s": search_s,
        "chosen": {"kernels": model.hyper["kernels"], "kernel_size": model.hyper["kernel_size"],
                   "hidden": model.hyper["hidden"], "parameters": model.parameter_count()},
        "augmented_training_samples": model.info["augmented"],
        "baseline_thresholds": {name: b.thresholds for name, b in fitted.items()},
        "held_out": {"conditions": _names(HELD), **held},
        "held_out_one_window": _scored(_predictions(one_window, held_x), held_y),
        "held_out_previous_model": _scored(_predictions(previous, held_x), held_y),
        "seen_conditions_unseen_seeds": _evaluate_event(model, fitted, seen_x, seen_y),
        "transfer_finger": {"conditions": _names(TRANSFER), **_evaluate_event(model, fitted, fx, fy)},
        "knock_louder_than_click_accepted": accepted(model, knocked),
        "quiet_click_accepted": {amp: accepted(model, s) for amp, s in quiet.items()},
        "noise_only_rejected": 1.0 - accepted(model, noise),
        "latency": _latency(lambda s: model.probabilities(s), held_x[:200]),
        "numpy_vs_torch_max_abs": _torch_gap(model, clamp.PREPROCESSING(np.asarray(held_x[:16])).reshape(
            -1, clamp.PREPROCESSING.length)),
        "model_version": model.model_version,
    }
    return result, model


def bench_needle() -> tuple[dict[str, Any], EventModel]:
    xs, ys = sim.needle_dataset(NEEDLE_TRAIN, 480, conditions=TRAIN)
    vx, vy = sim.needle_dataset(NEEDLE_VAL, 200, conditions=TRAIN)
    held_x, held_y = _tests(sim.needle_dataset, NEEDLE_TESTS, 400, HELD)
    fx, fy = sim.needle_dataset(NEEDLE_FINGER, 200, conditions=TRANSFER)
    inputs = train.event_inputs(xs, ys, needle.PREPROCESSING, copies=36, seed=0)
    model = needle.train(xs, ys, inputs=inputs, copies=36,
                         info={**SIMULATED, "conditions": _names(TRAIN), "family": "train"})
    fitted = baselines.fit_all(xs, ys, NEEDLE_BAND)
    p = _predictions(model, held_x)
    confusion = np.zeros((4, 4), int)
    np.add.at(confusion, (held_y, p), 1)
    result = {
        "training": {"trials": len(xs), "conditions": _names(TRAIN)},
        "augmented_training_samples": int(len(inputs[0])), "parameters": model.parameter_count(),
        "validation": _scored(_predictions(model, vx), vy),
        "held_out": {"conditions": _names(HELD), **_evaluate_event(model, fitted, held_x, held_y)},
        "held_out_success_vs_failure": _evaluate_event(model, fitted, held_x, held_y, binary=True),
        "held_out_previous_model": _scored(_predictions(load_default("needle"), held_x), held_y),
        "held_out_confusion": {"rows_true_cols_predicted": list(needle.CLASSES), "counts": confusion.tolist()},
        "transfer_finger": {"conditions": _names(TRANSFER), **_evaluate_event(model, fitted, fx, fy)},
        "latency": _latency(lambda s: model.probabilities(s), held_x[:100]),
        "numpy_vs_torch_max_abs": _torch_gap(model, needle.PREPROCESSING(np.asarray(held_x[:16]))),
        "model_version": model.model_version,
    }
    return result, model


def _slip_windows(tests: list[sim.SlipTrial]) -> tuple[list[np.ndarray], np.ndarray]:
    """Every decision's 200-sample window and its label (slip once past the annotated onset)."""
    windows, labels = [], []
    for t in tests:
        steps = len(spectra(t.piezo))
        windows += [t.piezo[k * 100:k * 100 + 200] for k in range(steps)]
        labels.append(train.slip_labels(steps, t.onset))
    return windows, np.concatenate(labels)


def bench_slip() -> tuple[dict[str, Any], SlipModel]:
    tests_train = sim.slip_dataset(SLIP_TRAIN, 960, conditions=TRAIN)
    held = sim.slip_dataset(SLIP_TEST, 240, conditions=HELD)
    signals, onsets = [t.piezo for t in tests_train], [t.onset for t in tests_train]
    train_w, train_y = _slip_windows(tests_train)
    held_w, held_y = _slip_windows(held)
    fitted = baselines.fit_all(train_w, train_y, SLIP_BAND)
    base = {name: _scored(b.predict(held_w), held_y) for name, b in fitted.items()}
    result: dict[str, Any] = {"training": {"tests": len(tests_train), "conditions": _names(TRAIN),
                                           "tips": sorted({t.tip for t in tests_train})},
                              "held_out": {"conditions": _names(HELD), "tests": len(held),
                                           "tips": sorted({t.tip for t in held}), "baselines": base}}
    models: dict[str, SlipModel] = {}
    for arch, layers, epochs in (("gru", 4, 25), ("mlp", 2, 30), ("tcn", 3, 25)):
        started = time.perf_counter()
        model = train.train_slip_model(f"slip-{arch}" if arch != "gru" else "slip", signals, onsets, arch=arch,
                                       hidden=32, layers=layers, epochs=epochs,
                                       info={**SIMULATED, "conditions": _names(TRAIN), "family": "train"})
        seconds = time.perf_counter() - started
        scores = slip.evaluate(model, [t.piezo for t in held], [t.onset for t in held])
        features = spectra(held[0].piezo)
        state = model.stream()
        decisions = _score(round(scores.accuracy * scores.decisions), scores.decisions)
        result[arch] = {"decisions": decisions, **_versus(decisions, base),
                        "mean_delay_ms": scores.mean_delay_ms, "detected": scores.detected,
                        "missed_within_80ms": scores.missed, "false_alarm_tests": scores.false_alarm_tests,
                        "parameters": model.parameter_count(), "train_s": seconds,
                        "step_latency": _latency(state.step, list(features)),
                        "numpy_vs_torch_max_abs": _torch_gap(model, np.stack([spectra(t.piezo) for t in held[:8]]))}
        models[arch] = model
    previous = slip.evaluate(load_default("slip"), [t.piezo for t in held], [t.onset for t in held])
    result["previous_model"] = _score(round(previous.accuracy * previous.decisions), previous.decisions)
    return result, models["gru"]


def _per_condition(conditions: tuple[sim.Condition, ...], group: int, total: int) -> dict[str, np.ndarray]:
    """Which of `total` dataset items each condition drew (the datasets cycle conditions by `group`)."""
    index = (np.arange(total) // group) % len(conditions)
    return {c.name: index == k for k, c in enumerate(conditions)}


def _event_on_family(model: EventModel, fitted: dict[str, baselines.Baseline], x: list[np.ndarray], y: np.ndarray,
                     conditions: tuple[sim.Condition, ...], group: int, binary: bool = False) -> dict[str, Any]:
    """`_evaluate_event` on the whole family and on each of its conditions (the dataset gives each
    group of `group` items to the next condition in turn; a seed's block keeps the cycle, as its
    size is a multiple of `group` x the condition count)."""
    whole = _evaluate_event(model, fitted, x, y, binary)
    per: dict[str, Any] = {}
    for name, mask in _per_condition(conditions, group, len(y)).items():
        chosen = np.nonzero(mask)[0]
        per[name] = _evaluate_event(model, fitted, [x[i] for i in chosen], y[chosen], binary)
    return {**whole, "per_condition": per}


def bench_family(family: str, only: tuple[str, ...]) -> dict[str, Any]:
    """The SHIPPED models (no training) and the baselines (fitted on the bench's training split)
    on `family`, from the sealed seeds; one look: nothing is chosen from it."""
    conditions = sim.family(family)
    result: dict[str, Any] = {"family": family, "conditions": _names(conditions)}
    if "clamp" in only:
        model = load_default("clamp")
        fitted = baselines.fit_all(*sim.clamp_dataset(CLAMP_TRAIN, 1440, conditions=TRAIN), CLAMP_BAND)
        x, y = _tests(sim.clamp_dataset, SEALED_CLAMP, SEALED_COUNTS["clamp"], conditions)
        result["clamp"] = {"model_version": model.model_version,
                           **_event_on_family(model, fitted, x, y, conditions, 2)}
    if "needle" in only:
        model = load_default("needle")
        fitted = baselines.fit_all(*sim.needle_dataset(NEEDLE_TRAIN, 480, conditions=TRAIN), NEEDLE_BAND)
        x, y = _tests(sim.needle_dataset, SEALED_NEEDLE, SEALED_COUNTS["needle"], conditions)
        p = _predictions(model, x)
        confusion = np.zeros((4, 4), int)
        np.add.at(confusion, (y, p), 1)
        result["needle"] = {"model_version": model.model_version,
                            "four_classes": _event_on_family(model, fitted, x, y, conditions, 4),
                            "success_vs_failure": _event_on_family(model, fitted, x, y, conditions, 4, binary=True),
                            "confusion": {"rows_true_cols_predicted": list(needle.CLASSES),
                                          "counts": confusion.tolist()}}
    if "slip" in only:
        model = load_default("slip")
        train_w, train_y = _slip_windows(sim.slip_dataset(SLIP_TRAIN, 960, conditions=TRAIN))
        fitted = baselines.fit_all(train_w, train_y, SLIP_BAND)
        tests = [t for seed in SEALED_SLIP for t in sim.slip_dataset(seed, SEALED_COUNTS["slip"], conditions=conditions)]

        def on(subset: list[sim.SlipTrial]) -> dict[str, Any]:
            windows, labels = _slip_windows(subset)
            base = {name: _scored(b.predict(windows), labels) for name, b in fitted.items()}
            scores = slip.evaluate(model, [t.piezo for t in subset], [t.onset for t in subset])
            decisions = _score(round(scores.accuracy * scores.decisions), scores.decisions)
            return {"decisions": decisions, "baselines": base, **_versus(decisions, base),
                    "tests": len(subset), "mean_delay_ms": scores.mean_delay_ms, "detected": scores.detected,
                    "missed_within_80ms": scores.missed, "false_alarm_tests": scores.false_alarm_tests}

        masks = _per_condition(conditions, 6, SEALED_COUNTS["slip"])
        result["slip"] = {"model_version": model.model_version, **on(tests),
                          "per_condition": {name: on([t for i, t in enumerate(tests)
                                                      if mask[i % SEALED_COUNTS["slip"]]])
                                            for name, mask in masks.items()}}
    return result


def _previous_pipeline(p: Any, signal: np.ndarray) -> np.ndarray:
    """`Preprocessing.__call__` as it was before the polyphase low-pass and the precomputed
    detrend solver (one window, no candidates): the alternative of `bench_needle_speed`."""
    from numpy.lib.stride_tricks import sliding_window_view

    x = np.atleast_2d(np.asarray(signal, dtype=np.float64))
    x = x - x.mean(axis=1, keepdims=True)
    peak = p.peaks(x).reshape(len(x), -1)
    reach = p.taps // 2 if p.lowpass_hz > 0 else 0
    span = p.window + 2 * reach
    starts = peak - p.window // 2 - reach
    region = np.zeros((len(x) * peak.shape[1], span))
    for row, (i, start) in enumerate((i, int(s)) for i in range(len(x)) for s in starts[i]):
        a, b = max(start, 0), min(start + span, x.shape[1])
        region[row, a - start:b - start] = x[i, a:b]
    out = sliding_window_view(region, p.taps, axis=1)[:, : p.window : p.decimation] @ p.fir[::-1]
    out = out - out.mean(axis=1, keepdims=True)
    if p.detrend:
        basis = np.vander(np.linspace(-1.0, 1.0, out.shape[1]), p.detrend + 1)
        out = out - (basis @ np.linalg.lstsq(basis, out.T, rcond=None)[0]).T
    return (out / p.scale).astype(np.float32)


def bench_needle_speed() -> dict[str, Any]:
    """The shipped needle model's CPU time per decision with the current pipeline and with the
    previous one, interleaved item by item in the same run, on 200 held-out trials; their
    verdicts must be the same."""
    model = load_default("needle")
    x, _ = sim.needle_dataset(NEEDLE_TESTS[0], 200, conditions=HELD)
    p = model.preprocessing
    now = np.concatenate([model.probabilities(s) for s in x])
    before = np.concatenate([softmax(model.logits(_previous_pipeline(p, s))) for s in x])
    if not np.array_equal(now.argmax(axis=1), before.argmax(axis=1)):
        raise AssertionError("the two pipelines disagree on a verdict")
    cpu: dict[str, list[float]] = {"previous": [], "current": []}
    for _ in range(5):
        for s in x:
            for name, run in (("previous", lambda s: model.logits(_previous_pipeline(p, s))),
                              ("current", model.probabilities)):
                started = time.thread_time()
                run(s)
                cpu[name].append(time.thread_time() - started)
    stats = {name: {"cpu_p50_ms": float(np.percentile(c, 50) * 1e3), "cpu_p99_ms": float(np.percentile(c, 99) * 1e3)}
             for name, c in cpu.items()}
    return {"trials": len(x), "same_verdicts": True, "max_abs_probability_gap": float(np.abs(now - before).max()),
            "load_average_1min": os.getloadavg()[0], **stats}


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


def _acc(score: dict[str, Any]) -> str:
    low, high = score["ci95"]
    return f"{score['accuracy']:.4f} [{low:.3f}, {high:.3f}]"


def _against(e: dict[str, Any], what: str = "model") -> list[str]:
    """The model's line, every baseline's, and the margin over the best one."""
    return [f"    {what:<22} {_acc(e['model'] if 'model' in e else e['decisions'])}",
            "    baselines (fitted on the training split): " + ", ".join(
                f"{name} {_acc(score)}" for name, score in e["baselines"].items()),
            f"    margin over the best baseline ({e['best_baseline']}): {e['margin']:+.4f}"
            f" ({'clear: the intervals do not overlap' if e['clear'] else 'NOT clear: the intervals overlap'})"]


def _clamp_lines(c: dict[str, Any]) -> list[str]:
    held = c["held_out"]
    goal = held["model"]["accuracy"] >= GOAL_CLAMP
    return ["clamp click (4.4); accuracy [95 % Wilson interval]",
            f"  trained on {c['training']['trials']} trials of the train family ({', '.join(c['training']['conditions'])}),"
            f" selected on {c['training']['validation_trials']} more of it",
            "  kernel search (count x size -> val accuracy/log-loss, params): " + "; ".join(
                f"{t['kernels']}x{t['kernel_size']} {t['val_accuracy']:.3f}/{t['val_log_loss']:.4f} {t['parameters']}p"
                for t in c["search"]),
            f"  chosen {c['chosen']['kernels']} kernels of {c['chosen']['kernel_size']}, {c['chosen']['hidden']} hidden,"
            f" {c['chosen']['parameters']} parameters, {c['augmented_training_samples']} augmented training bags,"
            f" search {c['search_s']:.0f} s",
            f"  HELD-OUT family ({', '.join(held['conditions'])}; never in training or selection),"
            f" {held['model']['n']} trials:",
            *_against(held),
            f"    goal >= {GOAL_CLAMP} on the held-out family: {_ok(goal)}; the report's target {TARGETS['clamp']}:"
            f" {_ok(held['model']['accuracy'] >= TARGETS['clamp'])}",
            f"    same network on one window (the report's pipeline) {_acc(c['held_out_one_window'])};"
            f" the previously shipped model {_acc(c['held_out_previous_model'])}",
            f"  train-family conditions, unseen seeds, {c['seen_conditions_unseen_seeds']['model']['n']} trials:",
            *_against(c["seen_conditions_unseen_seeds"]),
            f"  transfer panda -> finger ({', '.join(c['transfer_finger']['conditions'])}; the report: 90 % on the real finger):",
            *_against(c["transfer_finger"]),
            f"  stress: click with a knock 1.5-3x louder accepted {c['knock_louder_than_click_accepted']:.4f};"
            " quiet clicks on noise accepted: " + ", ".join(
                f"{amp} LSB {share:.3f}" for amp, share in c["quiet_click_accepted"].items())
            + f"; noise alone rejected {c['noise_only_rejected']:.3f}",
            f"  per decision {_latency_text(c['latency'], TARGETS['event_ms'])}; NumPy vs torch {c['numpy_vs_torch_max_abs']:.1e}"]


def _needle_lines(n: dict[str, Any]) -> list[str]:
    held = n["held_out"]
    return ["needle insertion (4.5); accuracy [95 % Wilson interval]",
            f"  residual, {n['parameters']} parameters, {n['augmented_training_samples']} augmented windows from"
            f" {n['training']['trials']} train-family trials; validation {_acc(n['validation'])}",
            f"  HELD-OUT family ({', '.join(held['conditions'])}), {held['model']['n']} trials, 4 classes"
            f" (target >= {TARGETS['needle']}: {_ok(held['model']['accuracy'] >= TARGETS['needle'])}):",
            *_against(held),
            "  the same, success against any failure:",
            *_against(n["held_out_success_vs_failure"]),
            f"    the previously shipped model, 4 classes {_acc(n['held_out_previous_model'])}",
            f"  held-out confusion (rows true, cols predicted: {', '.join(n['held_out_confusion']['rows_true_cols_predicted'])}):"
            f" {n['held_out_confusion']['counts']}",
            "  transfer panda -> finger, 4 classes:",
            *_against(n["transfer_finger"]),
            f"  per decision {_latency_text(n['latency'], TARGETS['event_ms'])}; NumPy vs torch {n['numpy_vs_torch_max_abs']:.1e}"]


def _slip_lines(s: dict[str, Any]) -> list[str]:
    held = s["held_out"]
    lines = ["slip (4.7); per-10-ms-decision accuracy [95 % Wilson interval over decisions, which within a test"
             " are correlated: too narrow]",
             f"  trained on {s['training']['tests']} tests of the train family (tips {', '.join(s['training']['tips'])});"
             f" HELD-OUT family: {held['tests']} tests ({', '.join(held['conditions'])}; tips {', '.join(held['tips'])})",
             "    baselines per decision (fitted on the training decisions): " + ", ".join(
                 f"{name} {_acc(score)}" for name, score in held["baselines"].items())]
    for arch in ("gru", "mlp", "tcn"):
        a = s[arch]
        target = ""
        if arch == "gru":
            target = (f" (targets >= 0.986: {_ok(a['decisions']['accuracy'] >= TARGETS['slip_accuracy'])},"
                      f" <= 8.5 ms: {_ok(a['mean_delay_ms'] <= TARGETS['slip_delay_ms'])})")
        lines.append(f"  {arch:<4} {_acc(a['decisions'])}, mean delay {a['mean_delay_ms']:.2f} ms{target},"
                     f" margin over {a['best_baseline']} {a['margin']:+.4f} ({'clear' if a['clear'] else 'NOT clear'}),"
                     f" missed {a['missed_within_80ms']}/{a['detected'] + a['missed_within_80ms']},"
                     f" tests with a false alarm {a['false_alarm_tests']}/{held['tests']}, {a['parameters']} params,"
                     f" NumPy vs torch {a['numpy_vs_torch_max_abs']:.1e}")
        lines.append(f"       per step {_latency_text(a['step_latency'], TARGETS['slip_step_ms'])}")
    lines.append(f"  the previously shipped GRU {_acc(s['previous_model'])}")
    return lines


def _grasp_lines(g: dict[str, Any]) -> list[str]:
    return ["grasp presence (4.3)",
            f"  kinematic check {g['accuracy']:.4f} | sensel count only {g['accuracy_sensel_count_only']:.4f};"
            f" {g['ms_per_check']:.3f} ms per check"]


def _per_condition_lines(per: dict[str, Any], key: str = "model") -> list[str]:
    return [f"    {name}: {_acc(e[key])} ({e[key]['n']}), best baseline {e['best_baseline']}"
            f" {_acc(e['baselines'][e['best_baseline']])}, margin {e['margin']:+.4f}"
            f" ({'clear' if e['clear'] else 'NOT clear'})" for name, e in per.items()]


def family_report(r: dict[str, Any]) -> str:
    """The one look at the shipped models on a family (`bench_family`)."""
    lines = [f"the SHIPPED tactile models on the condition family '{r['family']}' ({', '.join(r['conditions'])}),"
             " SIMULATED data (not real sensors), no training; baselines fitted on the training split;"
             " accuracy [95 % Wilson interval]"]
    if "clamp" in r:
        c = r["clamp"]
        lines += ["", f"clamp click ({c['model_version']}), {c['model']['n']} trials:", *_against(c),
                  f"    goal >= {GOAL_CLAMP}: point estimate {_ok(c['model']['accuracy'] >= GOAL_CLAMP)},"
                  f" whole interval {_ok(c['model']['ci95'][0] >= GOAL_CLAMP)}", *_per_condition_lines(c["per_condition"])]
    if "needle" in r:
        n = r["needle"]
        lines += ["", f"needle insertion ({n['model_version']}), {n['four_classes']['model']['n']} trials, 4 classes:",
                  *_against(n["four_classes"]), *_per_condition_lines(n["four_classes"]["per_condition"]),
                  "  success against any failure:", *_against(n["success_vs_failure"]),
                  *_per_condition_lines(n["success_vs_failure"]["per_condition"]),
                  f"  confusion (rows true, cols predicted: {', '.join(n['confusion']['rows_true_cols_predicted'])}):"
                  f" {n['confusion']['counts']}"]
    if "slip" in r:
        s = r["slip"]
        lines += ["", f"slip GRU ({s['model_version']}), {s['tests']} tests, per 10 ms decision [interval over"
                  " decisions, which within a test are correlated: too narrow]:", *_against(s, "GRU"),
                  f"    mean delay {s['mean_delay_ms']:.2f} ms, missed {s['missed_within_80ms']}/"
                  f"{s['detected'] + s['missed_within_80ms']} within 80 ms, tests with a false alarm"
                  f" {s['false_alarm_tests']}/{s['tests']}", *_per_condition_lines(s["per_condition"], "decisions")]
    return "\n".join(lines)


SECTIONS = {"clamp": _clamp_lines, "needle": _needle_lines, "slip": _slip_lines, "grasp": _grasp_lines}


def report(r: dict[str, Any]) -> str:
    lines = ["tactile detectors on the SIMULATOR (not figures on real sensors); final figures on the held-out"
             f" condition family '{sim.HELD_OUT}' and on seeds that training never saw"]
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
    parser.add_argument("--family", choices=tuple(sim.FAMILIES),
                        help="evaluate the SHIPPED models on this family's sealed seeds (no training)")
    parser.add_argument("--needle-speed", action="store_true",
                        help="the shipped needle model's CPU time per decision, current and previous pipeline")
    args = parser.parse_args()
    only = args.only or tuple(SECTIONS)
    if args.needle_speed:
        r = bench_needle_speed()
        print(json.dumps(r, indent=2) if args.json else
              f"needle decision, CPU per decision on one core, {r['trials']} held-out trials, interleaved"
              f" (load {r['load_average_1min']:.1f}): previous pipeline p50 {r['previous']['cpu_p50_ms']:.3f}"
              f" / p99 {r['previous']['cpu_p99_ms']:.3f} ms; current p50 {r['current']['cpu_p50_ms']:.3f}"
              f" / p99 {r['current']['cpu_p99_ms']:.3f} ms (target <= {TARGETS['event_ms']:g} ms at p99:"
              f" {_ok(r['current']['cpu_p99_ms'] <= TARGETS['event_ms'])}); same verdicts, largest probability"
              f" gap {r['max_abs_probability_gap']:.1e}")
        return
    if args.family:
        if args.save_models:
            parser.error("--family evaluates the shipped models; it trains nothing to save")
        r = bench_family(args.family, only)
        print(json.dumps(r, indent=2) if args.json else family_report(r))
        return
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
