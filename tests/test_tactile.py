"""The tactile library (`client/tactile/`): the recording format, the simulator, preprocessing,
the four detectors, NumPy inference against PyTorch, training, the transfer test and the CLI.

Everything runs on simulated data; accuracy checks use seeds (7xxx) that no shipped model was
trained on (they were trained on 1xx-3xx, see bench/tactile.py).
"""

from __future__ import annotations

import json
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

from tracekb.client.tactile import baselines, clamp, needle, simulator as sim, slip, train
from tracekb.client.tactile.cli import main as tactile_cli
from tracekb.client.tactile.grasp import GraspChecker, sensel_positions
from tracekb.client.tactile.model import EventModel, ModelError, SlipModel, from_bytes, load_default
from tracekb.client.tactile.preprocessing import Preprocessing, spectra
from tracekb.client.tactile.recording import (
    Recording,
    RecordingError,
    Segment,
    SegmentRecorder,
    from_bytes as recording_from_bytes,
    load,
)

TRACEKB = Path(sys.executable).with_name("tracekb")


# ---- the recording format --------------------------------------------------------------------

def test_recording_round_trip_and_trials(tmp_path: Path) -> None:
    session = sim.session(7001, "needle", 8)
    path = session.save(tmp_path / "s.tactile.npz")
    back = load(path)
    assert back.sensor_ids == session.sensor_ids and back.piezo_rate_hz == 10_000 and back.frames_rate_hz == 100
    assert np.array_equal(back.piezo, session.piezo) and np.array_equal(back.frames, session.frames)
    assert back.segments == session.segments and back.info["seed"] == 7001
    trials = back.trials()
    assert [t.outcome for t in trials] == ["success", "failure", "failure", "failure"] * 2
    assert [t.note for t in trials][:4] == ["", "border", "miss", "cap"]
    assert all(t.piezo.shape == (1, 20_000) for t in trials)
    signals, labels = train.examples(trials, needle.CLASSES)
    assert labels.tolist() == [0, 1, 2, 3] * 2
    assert train.examples(trials, clamp.CLASSES)[1].tolist() == [0, 1, 1, 1] * 2


def test_operating_without_outcome_is_not_a_trial() -> None:
    rec = Recording(np.zeros(10_000), np.zeros((100, 8, 8)), ["p0"],
                    segments=[Segment("operating", 0.1, 0.2), Segment("operating", 0.3, 0.4),
                              Segment("failure", 0.4, 0.4, "miss")])
    assert [(t.start, t.outcome, t.note) for t in rec.trials()] == [(0.3, "failure", "miss")]


@pytest.mark.parametrize("make, message", [
    (lambda: Recording(np.zeros(10), np.zeros((1, 8, 8)), []), "sensor_ids"),
    (lambda: Recording(np.zeros((2, 10)), np.zeros((1, 8, 8)), ["a"]), "piezo must have shape"),
    (lambda: Recording(np.zeros(10), np.zeros((1, 4, 4)), ["a"]), "frames must have shape"),
    (lambda: Recording(np.zeros(10), np.zeros((1, 8, 8)), ["a"], segments=[Segment("operating", 0, 5)]), "after the recording"),
    (lambda: Segment("pressed", 0, 1), "not one of"),
    (lambda: Segment("free", 2, 1), "after end"),
    (lambda: Recording(np.full(10, np.nan), np.zeros((1, 8, 8)), ["a"]), "finite"),
])
def test_bad_recordings_are_refused(make, message: str) -> None:
    with pytest.raises(RecordingError, match=message):
        make()


def test_bad_files_are_refused(tmp_path: Path) -> None:
    with pytest.raises(RecordingError, match="not a tactile recording"):
        recording_from_bytes(b"not an npz")
    with pytest.raises(RecordingError, match="cannot read"):
        load(tmp_path / "missing.npz")
    np.savez(tmp_path / "other.npz", piezo=np.zeros(3))
    with pytest.raises(RecordingError, match="lacks"):
        load(tmp_path / "other.npz")
    good = sim.session(7004, "clamp", 1).to_bytes()
    with pytest.raises(RecordingError, match="not a tactile recording"):
        recording_from_bytes(good[: len(good) // 2])                       # truncated
    np.savez(tmp_path / "pickled.npz", meta=np.array([{"format": 1}], dtype=object))
    with pytest.raises(RecordingError, match="not a tactile recording"):
        load(tmp_path / "pickled.npz")                                      # object arrays are never unpickled


def test_segment_recorder_buffers_only_while_active() -> None:
    recorder = SegmentRecorder(["a", "b"])
    recorder.push_piezo(np.ones((2, 100)))                         # inactive: dropped
    with recorder.segment() as segment:
        pushers = [threading.Thread(target=recorder.push_piezo, args=(np.ones((2, 500)),)) for _ in range(4)]
        for t in pushers:
            t.start()
        for t in pushers:
            t.join()
        recorder.push_frames(np.ones((2, 3, 8, 8)), joints=np.zeros((3, 4)))
    rec = segment.recording
    assert rec is not None and rec.piezo.shape == (2, 2000) and rec.frames.shape == (2, 3, 8, 8)
    assert rec.joints.shape == (3, 4) and [s.label for s in rec.segments] == ["operating"]
    assert not recorder.active
    with pytest.raises(RecordingError, match="piezo block"):
        recorder.push_piezo(np.ones((3, 10)))
    with pytest.raises(RuntimeError):
        recorder.stop()


# ---- simulator and preprocessing ---------------------------------------------------------------

def test_simulator_is_seeded_and_setups_differ() -> None:
    assert np.array_equal(sim.clamp_trial(5, True), sim.clamp_trial(5, True))
    assert not np.array_equal(sim.clamp_trial(5, True), sim.clamp_trial(6, True))
    assert not np.array_equal(sim.clamp_trial(5, True), sim.clamp_trial(5, True, sim.FINGER))
    border, miss = sim.needle_trial(1, "border"), sim.needle_trial(1, "miss")
    assert np.abs(border).max() > 5 * np.abs(miss).max()          # the crushed needle's very high spike
    with pytest.raises(ValueError, match="needle outcome"):
        sim.needle_trial(1, "sideways")
    test = sim.slip_trial(3, "slip")
    assert test.onset is not None and test.kind == "slip" and sim.slip_trial(3, "still").onset is None


def test_preprocessing_windows_the_peak() -> None:
    x = np.zeros(5000)
    x[1234] = 100.0
    out = Preprocessing(window=40)(x)[0]
    assert out.shape == (40,) and out.argmax() == 20 and abs(out.mean()) < 1e-6
    near_edge = np.zeros(5000)
    near_edge[3] = -80.0                                          # zero-padded before the start
    assert Preprocessing(window=40)(near_edge)[0].argmin() == 20


def test_the_peak_window_survives_a_louder_knock() -> None:
    rng = np.random.default_rng(7120)
    x = rng.normal(0.0, 2.5, 5000)
    x[2000:2200] += sim.click(rng, sim.PANDA, 60.0)
    x[4000:4080] += sim.impact(rng, sim.PANDA, 150.0)               # 2.5x the click, rings at 400-900 Hz
    assert np.abs(x).argmax() >= 4000                               # the loudest sample is the knock's ...
    assert Preprocessing(window=40).peaks(x[None])[0] >= 4000       # ... where the plain window goes
    assert 2000 <= clamp.PREPROCESSING.peaks(x[None])[0, 0] < 2040  # the click's band finds the click first
    clean = x.copy()
    clean[4000:4080] = rng.normal(0.0, 2.5, 80)
    assert clamp.PREPROCESSING.peaks(clean[None])[0, 0] == Preprocessing(window=40).peaks(clean[None])[0]
    with pytest.raises(ModelError, match="peak band"):
        Preprocessing(peak_low_hz=3000.0, peak_high_hz=2000.0)


def test_lowpass_and_decimation() -> None:
    p = Preprocessing(window=10_000, lowpass_hz=100.0, decimation=50)
    t = np.arange(20_000) / 10_000
    envelope = np.exp(-(((t - 1.0) / 0.2) ** 2))                # the peak, and the window, at 1 s
    slow, fast = envelope * np.sin(2 * np.pi * 20 * t + 0.3), envelope * np.sin(2 * np.pi * 1000 * t)
    out_slow, out_fast = p(50 * slow)[0], p(50 * fast)[0]
    assert out_slow.shape == (200,)
    assert np.abs(out_slow).max() > 0.8                           # 20 Hz passes (scale 50 -> ~1)
    assert np.abs(out_fast).max() < 0.01                          # 1 kHz is gone
    with pytest.raises(ModelError):
        Preprocessing(window=10_001, decimation=50)


@pytest.mark.parametrize(("window", "decimation", "taps"), [(10_000, 50, 401), (400, 8, 63), (300, 3, 7), (60, 20, 101)])
def test_the_polyphase_lowpass_is_the_fir_at_every_decimated_sample(window: int, decimation: int, taps: int) -> None:
    """The low-pass evaluated in polyphase form gives what the FIR gives sample by sample
    (whatever taps and decimation, taps longer than a block or not), and the shipped needle
    model's verdicts are those of the direct FIR."""
    from numpy.lib.stride_tricks import sliding_window_view

    p = Preprocessing(window=window, lowpass_hz=1000.0, decimation=decimation, taps=taps)
    region = np.random.default_rng(7080).normal(0.0, 30.0, (3, window + taps - 1))
    direct = sliding_window_view(region, taps, axis=1)[:, :window:decimation] @ p.fir[::-1]
    assert np.allclose(p._lowpassed(region), direct, rtol=0, atol=1e-10)
    if window == 10_000:
        model = load_default("needle")
        signals, _ = sim.needle_dataset(7081, 24, conditions=sim.family("train"))
        q = model.preprocessing
        x = np.asarray(signals, np.float64)
        x = x - x.mean(axis=1, keepdims=True)
        starts = q.peaks(x) - q.window // 2 - q.taps // 2
        span = q.window + q.taps - 1
        region = np.zeros((len(x), span))
        for row, start in enumerate(int(s) for s in starts):
            a, b = max(start, 0), min(start + span, x.shape[1])
            region[row, a - start:b - start] = x[row, a:b]
        out = sliding_window_view(region, q.taps, axis=1)[:, :q.window:q.decimation] @ q.fir[::-1]
        out = out - out.mean(axis=1, keepdims=True)
        basis = np.vander(np.linspace(-1.0, 1.0, out.shape[1]), q.detrend + 1)
        out = (out - (basis @ np.linalg.lstsq(basis, out.T, rcond=None)[0]).T) / q.scale
        assert np.allclose(q(np.asarray(signals)), out, rtol=0, atol=1e-6)
        assert np.array_equal(model.probabilities(np.asarray(signals)).argmax(axis=1),
                              model.logits(out.astype(np.float32)).argmax(axis=1))


def test_augmentation_multiplies_by_216() -> None:
    rng = np.random.default_rng(0)
    signal = np.zeros(4000)
    copies = train.augment(signal, rng)
    assert copies.shape == (216, 4000)
    noise = copies[copies.std(axis=1).argmin()]
    quieter = train.augment(np.ones(10), np.random.default_rng(2), copies=50, noise_lsb=0.0, spike_lsb=0.0,
                            gain=(0.2, 1.0))
    assert 0.2 <= np.abs(quieter).min() and np.abs(quieter).max() <= 1.0 and np.abs(quieter).min() < 0.3
    assert 2.2 < np.median(np.abs(copies - np.median(copies)) / 0.6745) < 2.8     # sigma ~2.5 LSB
    assert 8.0 < np.abs(copies).max() < 25.0                     # ~10 LSB spikes on ~2.5 LSB noise
    base = sim.clamp_trial(1, True)
    aug = train.augment(base, np.random.default_rng(1), copies=4, noise_lsb=0.0, spike_lsb=0.0)
    assert np.allclose(aug[0], base) and np.allclose(aug[1], -base)              # every other copy inverted
    assert noise.shape == (4000,)


def test_spectra_bins() -> None:
    t = np.arange(2000) / 10_000
    f = spectra(100 * np.sin(2 * np.pi * 1500 * t))
    assert f.shape == (19, 101)                                   # (2000 - 200) / 100 + 1 steps, 0..5 kHz
    assert set(f.argmax(axis=1)) == {30}                          # 1500 Hz / 50 Hz


# ---- the detectors on the shipped models --------------------------------------------------------

def test_clamp_detector_on_unseen_seeds() -> None:
    detector = clamp.ClampDetector()
    model = detector.model
    # a tiny network (4.4): the report's ~128 parameters did not suffice on the harder conditions
    # of issue 19, which chose a few hundred (bench/tactile.py's search)
    assert model.arch == "shallow" and model.parameter_count() <= 600
    signals, labels = sim.clamp_dataset(7101, 200)
    assert train.accuracy(model, signals, labels) >= 0.99
    session = sim.session(7102, "clamp", 4)
    verdicts = [detector.detect_signal(t.piezo[0]) for t in session.trials()]
    assert [v.result for v in verdicts] == [True, False, True, False]
    assert all(0.5 <= v.score <= 1.0 and v.model_version.startswith("clamp@") for v in verdicts)


def _at_rate(recording: Recording, rate_hz: float) -> Recording:
    """The same samples and segments, labelled with another piezo rate (what a 5 or 20 kHz lab file holds)."""
    seconds = rate_hz / recording.piezo_rate_hz
    return Recording(recording.piezo, recording.frames, recording.sensor_ids, rate_hz, recording.frames_rate_hz,
                     [Segment(s.label, s.start / seconds, s.end / seconds, s.note) for s in recording.segments])


@pytest.mark.parametrize("rate_hz", [5_000.0, 20_000.0])
def test_a_recording_at_another_rate_is_refused(rate_hz: float, tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    one = Recording(sim.clamp_trial(7111, True), np.zeros((50, 8, 8)), ["p0"])
    wrong = _at_rate(one, rate_hz)
    expected = f"sampled at {rate_hz:g} Hz, but the clamp model reads 10000 Hz"
    for detect in (clamp.ClampDetector().detect, clamp.ClampDetector().detect_trials):
        with pytest.raises(RecordingError, match=expected):
            detect(wrong)
    with pytest.raises(RecordingError, match="needle model reads 10000 Hz"):
        needle.NeedleDetector().detect(wrong)
    with pytest.raises(RecordingError, match="slip model reads 10000 Hz"):
        slip.detect(_at_rate(sim.session(7112, "slip", 1), rate_hz))
    with pytest.raises(ModelError, match=f"sampled at {rate_hz:g} Hz, not the model's 10000 Hz"):
        train.examples(_at_rate(sim.session(7113, "clamp", 2), rate_hz).trials(), clamp.CLASSES)
    path = wrong.save(tmp_path / "wrong.tactile.npz")
    assert tactile_cli(["detect", "clamp", str(path)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and expected in err
    # a clock a little off its nominal rate is still that rate
    assert clamp.ClampDetector().detect(_at_rate(one, 10_000.5)).result is True


def test_a_verdict_per_trial() -> None:
    detector = clamp.ClampDetector()
    session = sim.session(7102, "clamp", 4)
    with pytest.raises(RecordingError, match="4 operating segments .*detect_trials"):
        detector.detect(session)                   # one verdict cannot stand for four trials
    verdicts = detector.detect_trials(session)
    operating = [s for s in session.segments if s.label == "operating"]
    assert [v.result for v in verdicts] == [True, False, True, False]
    assert [v.details["annotated"] for v in verdicts] == ["success", "failure"] * 2
    assert [(v.details["segment"], v.details["start_s"], v.details["end_s"]) for v in verdicts] == [
        (i, s.start, s.end) for i, s in enumerate(operating)]
    # a single segment (what a SegmentRecorder returns) or none: one verdict, as before
    one = Recording(session.trials()[1].piezo, np.zeros((1, 50, 8, 8)), ["p0"])
    alone = detector.detect(one)
    assert alone.result is False and "segment" not in alone.details
    assert [v.result for v in detector.detect_trials(one)] == [False]
    slips = slip.detect_trials(sim.session(7114, "slip", 4))                  # slip, still, slip, vibration
    assert len(slips) == 4 and [v.details["segment"] for v in slips] == [0, 1, 2, 3]
    assert [slips[0].result, slips[2].result] == [False, False]               # both slips are caught
    with pytest.raises(RecordingError, match="4 operating segments"):
        slip.detect(sim.session(7114, "slip", 4))


def test_clamp_detector_is_not_an_amplitude_threshold() -> None:
    """Issue 19: a click louder than the noise but quieter than the training clicks, and a click
    beside a louder knock, are clicks; noise alone is not."""
    model = load_default("clamp")
    rng = np.random.default_rng(7130)
    quiet = [sim.quiet_click(rng, 20.0) for _ in range(100)]          # 8x the noise; trained on 50-200 LSB
    knocked = [sim.knocked_click(rng) for _ in range(100)]
    noise = [sim.quiet_click(rng, 0.0) for _ in range(100)]
    assert train.accuracy(model, quiet, np.zeros(100, int)) >= 0.9
    assert train.accuracy(model, knocked, np.zeros(100, int)) >= 0.95
    assert train.accuracy(model, noise, np.ones(100, int)) >= 0.95     # each of 6 windows is a chance


def test_needle_detector_separates_the_failure_modes() -> None:
    detector = needle.NeedleDetector()
    signals, labels = sim.needle_dataset(7201, 80)
    predicted = [detector.detect_signal(s).label for s in signals]
    assert np.mean([p == needle.CLASSES[y] for p, y in zip(predicted, labels)]) >= 0.9      # the first simulator
    signals, labels = sim.needle_dataset(7203, 120, conditions=sim.family("train"))       # the harder one
    predicted = [detector.detect_signal(s).label for s in signals]
    assert np.mean([p == needle.CLASSES[y] for p, y in zip(predicted, labels)]) >= 0.7
    assert np.mean([(p == "success") == (y == 0) for p, y in zip(predicted, labels)]) >= 0.93
    verdict = detector.detect_signal(sim.needle_trial(7202, "border"))
    assert (verdict.result, verdict.label) == (False, "border")
    assert set(verdict.details["probabilities"]) == set(needle.CLASSES)


def test_transfer_to_another_setup() -> None:
    """Trained on the train family only, evaluated on the finger (section 4.6), a system with
    another coating, click, structure and amplifier (test_tactile_conditions checks how): the
    detector still beats every no-learning baseline fitted on the training family."""
    model = load_default("clamp")
    assert isinstance(model, EventModel)
    xs, ys = sim.clamp_dataset(7301, 200, conditions=sim.family("train"))
    fx, fy = sim.clamp_dataset(7302, 300, conditions=sim.family("transfer"))
    ours = train.accuracy(model, fx, fy)
    best = max(b.accuracy(fx, fy) for b in baselines.fit_all(xs, ys, (1800.0, 4500.0)).values())
    assert ours >= 0.7 and ours - best >= 0.05, (ours, best)


def test_slip_monitor_on_unseen_seeds() -> None:
    """On the train family's conditions (unseen seeds) the GRU beats calling every decision
    'no slip', which is what every one-feature baseline ends up doing (bench/tactile.py)."""
    model = load_default("slip")
    assert isinstance(model, SlipModel) and model.arch == "gru" and model.layers == 4
    tests = sim.slip_dataset(7401, 96, conditions=sim.family("train"))
    scores = slip.evaluate(model, [t.piezo for t in tests], [t.onset for t in tests])
    majority = 1.0 - float(np.mean(np.concatenate([train.slip_labels(len(spectra(t.piezo)), t.onset) for t in tests])))
    assert scores.accuracy >= majority + 0.03 and scores.missed <= 0.4 * 48, (scores, majority)


def test_slip_stream_matches_the_whole_sequence() -> None:
    model = load_default("slip")
    test = sim.slip_trial(7402, "slip")
    monitor = slip.SlipMonitor(model)
    rng = np.random.default_rng(0)
    at = 0
    while at < len(test.piezo):                        # blocks of any size
        size = int(rng.integers(1, 700))
        monitor.push(test.piezo[at:at + size])
        at += size
    features = spectra(test.piezo)
    logits = model.sequence_logits(features[None])[0]
    expected = np.exp(logits[:, 1]) / np.exp(logits).sum(axis=1)
    assert len(monitor.decisions) == len(features)
    assert np.allclose([d.p_slip for d in monitor.decisions], expected, atol=1e-5)
    assert [d.time for d in monitor.decisions[:2]] == [0.02, 0.03]
    verdict = monitor.verdict()
    assert verdict.result is False and verdict.label == "slip"
    assert 0.0 <= verdict.details["onset_s"] - test.onset <= 0.08


def test_grasp_states_from_kinematics() -> None:
    checker = GraspChecker()
    for i in range(150):
        state = sim.GRASP_STATES[i % 3]
        frames, joints = sim.grasp_scene(7500 + i, state)
        verdict = checker.check(frames, joints)
        assert verdict.state == state, (i, verdict)
        assert verdict.held == (state == "held")
    frames, joints = sim.grasp_scene(7600, "fingers_touching")
    counts = [p.active for p in checker.check(frames, joints).phalanges]
    assert counts[1] > 0 and counts[3] > 0 and counts[0] == counts[2] == 0     # the distal phalanges
    with pytest.raises(ValueError, match="frames must have shape"):
        checker.check(np.zeros((3, 8, 8)), joints)


def test_sensel_positions_follow_the_joints() -> None:
    straight = sensel_positions(np.zeros(4))
    assert straight.shape == (4, 8, 8, 3)
    assert np.allclose(straight[0, ..., 0], -26.0) and np.allclose(straight[2, ..., 0], 26.0)   # base - thickness/2
    assert np.allclose(straight[1, 0, 0, 2], 45.0 + 30.0 / 16)                                    # distal row 0
    bent = sensel_positions(np.array([0.3, 0.0, 0.3, 0.0]))
    assert (bent[1, ..., 0] > straight[1, ..., 0]).all() and (bent[3, ..., 0] < straight[3, ..., 0]).all()


# ---- the models: NumPy against PyTorch, files, training ---------------------------------------

def test_numpy_inference_matches_torch_for_every_arch() -> None:
    pytest.importorskip("torch")
    inputs = clamp.PREPROCESSING(np.asarray(sim.clamp_dataset(7701, 16)[0])).reshape(-1, clamp.PREPROCESSING.length)
    assert np.abs(load_default("clamp").logits(inputs) - train.torch_logits(load_default("clamp"), inputs)).max() < 1e-5
    needle_model = load_default("needle")
    inputs = needle.PREPROCESSING(np.asarray(sim.needle_dataset(7702, 8)[0]))
    assert np.abs(needle_model.logits(inputs) - train.torch_logits(needle_model, inputs)).max() < 1e-5
    tests = sim.slip_dataset(7703, 4)
    features = np.stack([spectra(t.piezo) for t in tests])
    models = [load_default("slip")] + [train.train_slip_model(f"x-{arch}", [t.piezo for t in tests],
                                                              [t.onset for t in tests], arch=arch, hidden=16,
                                                              layers=3, epochs=0) for arch in ("gru", "mlp", "tcn")]
    for model in models:
        gap = np.abs(model.sequence_logits(features) - train.torch_logits(model, features)).max()
        assert gap < 1e-5, (model.arch, gap)
        state = model.stream()                                    # the per-step path, too
        stepped = [state.step(f) for f in features[0]]
        logits = model.sequence_logits(features[:1])[0]
        assert np.allclose(stepped, np.exp(logits[:, 1]) / np.exp(logits).sum(axis=1), atol=1e-5), model.arch


def test_model_files_round_trip_and_version(tmp_path: Path) -> None:
    model = load_default("needle")
    path = model.save(tmp_path / "needle.npz")
    back = from_bytes(path.read_bytes())
    assert isinstance(back, EventModel) and back.model_version == model.model_version
    assert back.preprocessing == needle.PREPROCESSING and back.classes == list(needle.CLASSES)
    # a model without a peak band, candidates or detrend keeps the metadata (so the version) it had
    # before they existed
    plain = EventModel(model.name, model.arch, model.classes, model.weights, model.hyper, model.info,
                       Preprocessing(window=10_000, lowpass_hz=100.0, decimation=50, scale=50.0))
    assert not {"peak_high_hz", "candidates", "normalise_lsb", "detrend"} & set(plain._meta()["preprocessing"])
    banded = load_default("clamp")
    assert from_bytes(banded.to_bytes()).preprocessing == banded.preprocessing == clamp.PREPROCESSING
    back.weights["out.bias"] = back.weights["out.bias"] + 1.0
    assert back.model_version != model.model_version
    with pytest.raises(ModelError, match="not a tactile model"):
        from_bytes(b"garbage")
    meta = json.loads(np.load(path)["meta"].tobytes())
    meta["version"] = 99
    arrays = dict(np.load(path))
    arrays["meta"] = np.frombuffer(json.dumps(meta).encode(), np.uint8)
    np.savez(tmp_path / "future.npz", **arrays)
    with pytest.raises(ModelError, match="version 99"):
        from_bytes((tmp_path / "future.npz").read_bytes())
    with pytest.raises(ModelError, match="no shipped model"):
        load_default("toaster")
    arrays = dict(np.load(path))
    arrays["dense.weight"] = arrays["dense.weight"][:, :10]
    np.savez(tmp_path / "misfit.npz", **arrays)
    with pytest.raises(ModelError, match="do not fit together"):
        from_bytes((tmp_path / "misfit.npz").read_bytes())


def test_training_and_kernel_search_on_a_tiny_set() -> None:
    pytest.importorskip("torch")
    xs, ys = sim.clamp_dataset(7801, 40)
    vx, vy = sim.clamp_dataset(7802, 60)
    best, table = clamp.search(xs, ys, vx, vy, counts=(2, 6), sizes=(9,), copies=24, epochs=6)
    assert [(row["kernels"], row["kernel_size"]) for row in table] == [(2, 9), (6, 9)]
    assert best.hyper["kernels"] in (2, 6) and best.name == "clamp"
    assert max(row["val_accuracy"] for row in table) == train.accuracy(best, vx, vy) >= 0.9
    assert best.info["augmented"] == 40 * 24


def test_training_is_deterministic() -> None:
    """The same data and seed give the same model, whatever ran before in the process."""
    torch = pytest.importorskip("torch")
    xs, ys = sim.clamp_dataset(7811, 8)
    first = clamp.train(xs, ys, kernels=2, kernel_size=5, copies=4, epochs=1)
    torch.rand(5)                                                   # other torch work in between
    again = clamp.train(xs, ys, kernels=2, kernel_size=5, copies=4, epochs=1)
    assert first.model_version == again.model_version
    tests = sim.slip_dataset(7812, 2)
    slips = [train.train_slip_model("s", [t.piezo for t in tests], [t.onset for t in tests], hidden=4, layers=1,
                                    epochs=0) for _ in range(2)]
    assert slips[0].model_version == slips[1].model_version


def test_training_needs_labels_it_knows() -> None:
    trials = sim.session(7803, "needle", 2).trials()
    with pytest.raises(ModelError, match="not one of"):
        train.examples(trials, ("success", "border"))


# ---- the command line -------------------------------------------------------------------------

def test_cli_inspect_detect_simulate(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "c.tactile.npz"
    assert tactile_cli(["simulate", "clamp", str(path), "--trials", "4", "--seed", "7901"]) == 0
    assert tactile_cli(["inspect", str(path), "--json"]) == 0
    info = json.loads(capsys.readouterr().out.split("\n", 1)[1])
    assert info["trials"] == {"success": 2, "failure": 2} and info["sensor_ids"] == ["tactipatch-sim-0"]
    assert tactile_cli(["inspect", str(path)]) == 0
    assert "trials      success 2, failure 2" in capsys.readouterr().out
    segment = sim.session(7902, "clamp", 1)
    segment.segments = [s for s in segment.segments if s.label == "operating"]
    segment.save(tmp_path / "one.tactile.npz")
    assert tactile_cli(["detect", "clamp", str(tmp_path / "one.tactile.npz")]) == 0
    verdict = json.loads(capsys.readouterr().out)
    assert verdict["result"] is True and verdict["model_version"].startswith("clamp@")
    assert tactile_cli(["detect", "clamp", str(path)]) == 0                       # a session: one per trial
    verdicts = json.loads(capsys.readouterr().out)
    assert [(v["segment"], v["result"], v["annotated"]) for v in verdicts] == [
        (0, True, "success"), (1, False, "failure"), (2, True, "success"), (3, False, "failure")]
    assert tactile_cli(["detect", "slip", str(tmp_path / "one.tactile.npz"),
                        "--model", str(tmp_path / "c.tactile.npz")]) == 1
    assert capsys.readouterr().err == "tracekb tactile: model metadata does not say format 'tracekb-tactile-model'\n"


def test_cli_trains_on_annotated_recordings(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("torch")
    sessions = [sim.session(seed, "needle", 8).save(tmp_path / f"n{seed}.tactile.npz") for seed in (7904, 7905)]
    out = tmp_path / "needle.npz"
    assert tactile_cli(["train", "needle", str(out), *map(str, sessions), "--copies", "4", "--epochs", "2"]) == 0
    assert capsys.readouterr().out.startswith("wrote needle@")
    model = from_bytes(out.read_bytes())
    assert isinstance(model, EventModel) and model.classes == list(needle.CLASSES)
    assert model.info["trained_on"] == 16 and model.info["augmented"] == 64 and len(model.info["recordings"]) == 2
    slips = sim.session(7906, "slip", 6).save(tmp_path / "s.tactile.npz")
    assert tactile_cli(["train", "slip", str(tmp_path / "slip.npz"), str(slips), "--epochs", "1"]) == 0
    assert isinstance(from_bytes((tmp_path / "slip.npz").read_bytes()), SlipModel)
    capsys.readouterr()
    assert tactile_cli(["train", "clamp", str(tmp_path / "c.npz"), str(slips)]) == 1     # slip tests have no outcomes
    assert "no annotated trials" in capsys.readouterr().err
    assert not (tmp_path / "c.npz").exists()


def test_slip_tests_from_recordings() -> None:
    recording = sim.session(7907, "slip", 6)
    signals, onsets = slip.tests_from([recording])
    assert len(signals) == 6 and all(s.shape == (12_000,) for s in signals)
    assert [o is None for o in onsets] == [False, True] * 3
    slips = [s for s in recording.segments if s.label == "slip"]
    operating = [s for s in recording.segments if s.label == "operating"]
    assert [o for o in onsets if o is not None] == pytest.approx(
        [s.start - op.start for s, op in zip(slips, operating[::2])])


def test_tracekb_tactile_command(tmp_path: Path) -> None:
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"nope")
    done = subprocess.run([str(TRACEKB), "tactile", "inspect", str(bad)], capture_output=True, text=True, timeout=60)
    assert done.returncode == 1 and done.stderr.count("\n") == 1 and "not a tactile recording" in done.stderr
    good = sim.session(7903, "clamp", 2).save(tmp_path / "good.tactile.npz")
    done = subprocess.run([str(TRACEKB), "tactile", "inspect", str(good)], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and "sensors     tactipatch-sim-0" in done.stdout
