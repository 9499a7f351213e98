"""Issue 19: the simulator's harder conditions, the no-learning baselines, the held-out family,
and the shipped clamp detector measured on it.

Everything runs on simulated data, on seeds (7xxx) no shipped model was trained on (they were
trained on 1xx-3xx, see bench/tactile.py); nothing here trains a model bigger than a few
windows.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from tracekb.client.tactile import baselines, clamp, simulator as sim, slip, train
from tracekb.client.tactile.model import load_default
from tracekb.client.tactile.preprocessing import Preprocessing
from tracekb.client.tactile.recording import RecordingError

HARD = sim.family("train") + sim.family(sim.HELD_OUT) + sim.family("transfer")
CLICK_BAND = (1800.0, 4500.0)


def _band_share(x: np.ndarray, band: tuple[float, float]) -> float:
    return baselines.feature("band_share", x, band)


# ---- the simulator's difficulties ------------------------------------------------------------

@pytest.mark.parametrize("condition", HARD, ids=lambda c: c.name)
def test_knocks_in_every_trial(condition: sim.Condition) -> None:
    """The report had accidental impacts 'in all of our experiments': every trial of a hard
    condition gets at least one, successes too, at up to 1.5x or more the trial's event."""
    assert condition.knocks_min >= 1 and condition.knock_rel[1] >= 1.5
    quiet = replace(condition, drift_lsb=0.0, chatter_lsb=0.0)
    rng = np.random.default_rng(7010)
    floor = condition.knock_rel[0] * 100.0 * condition.setup.gain * 0.3
    for _ in range(40):
        knocks = sim.disturbances(rng, 5000, quiet, 100.0, keep_clear=(2000, 2060))
        assert np.abs(knocks).max() >= floor                      # never a trial without one
        assert not knocks[2000:2060].any()                        # and none on top of the event


def test_noise_shares_the_click_band() -> None:
    """Chatter and metal-on-metal knocks put their energy where the click's is."""
    rng = np.random.default_rng(7011)
    lab = sim.family("train")[0]
    chatter = sim.disturbances(rng, 5000, replace(lab, knocks_min=0, setup=replace(lab.setup, impact_rate_hz=0.0),
                                                  drift_lsb=0.0), 100.0)
    assert _band_share(chatter, (1500.0, 4500.0)) > 0.95
    knocks = [sim.metallic_impact(rng, sim.PANDA, 100.0) for _ in range(50)]
    dominant = [baselines.feature("dominant_hz", np.pad(k, (0, 920))) for k in knocks]
    assert np.mean([CLICK_BAND[0] - 300 <= f <= CLICK_BAND[1] for f in dominant]) >= 0.9
    clicks = [sim.click(rng, sim.PANDA, 100.0) for _ in range(50)]
    assert np.mean([_band_share(c, CLICK_BAND) for c in clicks]) > 0.8


def test_lookalike_failures_ring_at_the_click_frequency() -> None:
    rng = np.random.default_rng(7012)
    tick = np.pad(sim.latch_tick(rng, sim.PANDA, 100.0), (0, 904))
    click = np.pad(sim.click(rng, sim.PANDA, 100.0), (0, 824))
    assert abs(baselines.feature("dominant_hz", tick) - baselines.feature("dominant_hz", click)) < 800
    # ... but it dies faster: the energy after 1 ms is a small share of the click's
    assert (tick[10:40] ** 2).sum() / (tick[:40] ** 2).sum() < 0.5 * (click[10:40] ** 2).sum() / (click[:40] ** 2).sum()


def test_drift_saturation_and_weak_events() -> None:
    pump = next(c for c in sim.family("train") if c.setup.saturation_lsb)
    signals, _ = sim.clamp_dataset(7013, 60, conditions=(pump,))
    peaks = np.array([np.abs(s).max() for s in signals])
    assert peaks.max() <= pump.setup.saturation_lsb and (peaks == pump.setup.saturation_lsb).any()
    lab = sim.family("train")[0]
    assert lab.event_lsb[0] <= 6 * lab.setup.noise_lsb          # clicks a few times the noise
    slow = sim.disturbances(np.random.default_rng(7014), 100_000, replace(
        lab, chatter_lsb=0.0, knocks_min=0, setup=replace(lab.setup, impact_rate_hz=0.0)), 100.0)
    assert np.ptp(slow) > 5.0 and _band_share(slow, (0.0, 1.0)) > 0.95    # slower than any event


def test_the_amplitude_no_longer_decides() -> None:
    """On the first simulator an amplitude threshold got most trials right; on the hard
    conditions no single feature does (fitted on one split, scored on another)."""
    xs, ys = sim.clamp_dataset(7020, 160, conditions=sim.family("train"))
    tx, ty = sim.clamp_dataset(7021, 160, conditions=sim.family("train"))
    for name, fitted in baselines.fit_all(xs, ys, CLICK_BAND).items():
        assert fitted.accuracy(tx, ty) < 0.75, name
    legacy_x, legacy_y = sim.clamp_dataset(7022, 160)
    assert baselines.Baseline.fit("band_peak", legacy_x, legacy_y, CLICK_BAND).accuracy(
        *sim.clamp_dataset(7023, 160)) > 0.9


def test_slip_tips_change_the_spectra_and_onsets_are_annotated_with_jitter() -> None:
    lab = sim.family("train")[0]
    centroid = {}
    for tip in ("steel-sphere", "silicone-soft"):
        c = replace(lab, tips=(tip,), chatter_lsb=0.0, knocks_min=0, drift_lsb=0.0,
                    setup=replace(lab.setup, impact_rate_hz=0.0, motor_lsb=0.0, tube_lsb=0.0, noise_lsb=0.01,
                                  spike_rate_hz=0.0))
        values = []
        for seed in range(7030, 7036):
            test = sim.slip_trial(seed, "slip", condition=c)
            after = test.piezo[int(test.true_onset * sim.FS) + 200:]
            f = np.fft.rfftfreq(len(after), 1 / sim.FS)
            power = np.abs(np.fft.rfft(after - after.mean())) ** 2
            values.append((f * power).sum() / power.sum())
        centroid[tip] = np.mean(values)
        assert {sim.slip_trial(s, "slip", condition=c).tip for s in range(3)} == {tip}
    assert centroid["silicone-soft"] < 0.6 * centroid["steel-sphere"]
    offsets = [t.onset - t.true_onset for t in sim.slip_dataset(7037, 120, conditions=(lab,)) if t.onset is not None]
    assert 0.5 * lab.sync_s < np.std(offsets) < 2 * lab.sync_s


def test_the_finger_differs_in_more_than_gain() -> None:
    """The transfer setup has another coating (a low-pass), click, structure and amplifier."""
    rng = np.random.default_rng(7040)
    same = [sim.click(rng, replace(sim.PANDA, click_spread=0.0), 100.0) for _ in range(20)]
    other = [sim.click(rng, replace(sim.FINGER, click_spread=0.0), 100.0 / sim.FINGER.gain) for _ in range(20)]
    f_same = np.median([baselines.feature("dominant_hz", np.pad(c, (0, 824))) for c in same])
    f_other = np.median([baselines.feature("dominant_hz", np.pad(c, (0, 824))) for c in other])
    assert f_same - f_other > 400
    assert np.median([np.abs(c).max() for c in other]) < 95          # the coating takes some of it
    assert sim.FINGER.saturation_lsb and sim.FINGER.impact_hz != sim.PANDA.impact_hz


# ---- families: the held-out one is never trained on ---------------------------------------------

def test_families_are_disjoint_and_the_held_out_one_has_its_own_system() -> None:
    names = {f: {c.name for c in sim.family(f)} for f in sim.FAMILIES}
    assert all(a == b or not (names[a] & names[b]) for a in names for b in names)
    assert all(c.family == f for f in sim.FAMILIES for c in sim.family(f))
    held_setups = {c.setup.name for c in sim.family(sim.HELD_OUT)}
    assert not held_setups & {c.setup.name for c in sim.family("train")}
    held_tips = {t for c in sim.family(sim.HELD_OUT) for t in c.tips}
    assert held_tips - {t for c in sim.family("train") for t in c.tips}      # unseen materials
    with pytest.raises(ValueError, match="not one of"):
        sim.family("everything")
    # a condition of one's own takes its fields; only the first simulator's draws as it did
    own = sim.Condition("mine", knocks_min=3, chatter_lsb=4.0)
    assert not own.legacy and sim.ISOLATED.legacy
    assert not np.array_equal(sim.clamp_trial(7015, True, condition=own), sim.clamp_trial(7015, True))


def test_the_shipped_models_were_trained_on_the_train_family_only() -> None:
    import bench.tactile as bench

    assert {c.family for c in bench.TRAIN} == {"train"} and {c.family for c in bench.HELD} == {sim.HELD_OUT}
    held = {c.name for c in sim.family(sim.HELD_OUT)}
    model = load_default("clamp")
    assert model.info["family"] == "train" and set(model.info["conditions"]) == {c.name for c in bench.TRAIN}
    assert not set(model.info["conditions"]) & held


# ---- the baselines -----------------------------------------------------------------------------

def test_a_baseline_learns_its_thresholds_from_the_training_split_only() -> None:
    rng = np.random.default_rng(7050)
    values = rng.uniform(0, 10, 400)
    labels = (values > 6.5).astype(int)
    fitted = baselines.Baseline.fit_values("amplitude", values, labels)
    assert fitted.thresholds and abs(fitted.thresholds[0] - 6.5) < 0.7
    test = rng.uniform(0, 10, 400)
    assert (fitted.predict_values(test) == (test > 6.5)).mean() > 0.95
    # data whose rule is the opposite score badly: nothing of them went into the fit
    assert (fitted.predict_values(test) == (test <= 6.5)).mean() < 0.05
    four = baselines.Baseline.fit_values("amplitude", values, np.digitize(values, [2.5, 5.0, 7.5]))
    assert (four.predict_values(test) == np.digitize(test, [2.5, 5.0, 7.5])).mean() > 0.9
    with pytest.raises(ValueError, match="as many labels"):
        baselines.Baseline.fit_values("amplitude", values, labels[:-1])
    with pytest.raises(ValueError, match="not one of"):
        baselines.feature("loudness", values)


def test_wilson_interval() -> None:
    low, high = baselines.wilson(95, 100)
    assert abs(low - 0.8882) < 1e-3 and abs(high - 0.9785) < 1e-3
    assert baselines.wilson(0, 0) == (0.0, 1.0) and baselines.wilson(50, 50)[1] == 1.0


# ---- the clamp detector on the held-out family ---------------------------------------------------

def test_candidate_windows_keep_the_click_beside_a_louder_knock_in_its_band() -> None:
    rng = np.random.default_rng(7060)
    x = rng.normal(0.0, 2.5, 5000)
    x[1000:1200] += sim.click(rng, sim.PANDA, 60.0)
    x[3000:3080] += sim.metallic_impact(rng, sim.PANDA, 150.0)
    one = replace(clamp.PREPROCESSING, candidates=1)
    assert abs(int(one.peaks(x[None])[0]) - 3000) < 40                      # one window: the knock's
    peaks = clamp.PREPROCESSING.peaks(x[None])[0]
    assert abs(int(peaks[0]) - 3000) < 40 and any(abs(int(p) - 1000) < 40 for p in peaks[1:])
    assert np.all(np.abs(np.diff(np.sort(peaks))) >= clamp.PREPROCESSING.window)
    windows = clamp.PREPROCESSING(x)
    assert windows.shape == (1, clamp.PREPROCESSING.candidates, 40) and np.abs(windows).max() <= 1.0 + 1e-6
    assert clamp.ClampDetector().detect_signal(x).result                     # the click is there
    with pytest.raises(Exception, match="candidates"):
        Preprocessing(candidates=0)


def test_bag_inference_matches_torch() -> None:
    pytest.importorskip("torch")
    xs, ys = sim.clamp_dataset(7061, 8, conditions=sim.family("train"))
    model = clamp.train(xs, ys, kernels=2, kernel_size=5, hidden=4, epochs=1, copies=2)
    bags = clamp.PREPROCESSING(np.asarray(xs))
    logits = train.torch_logits(model, bags.reshape(-1, bags.shape[-1])).reshape(len(xs), bags.shape[1], 2)
    margin = (logits[..., 0] - logits[..., 1]).max(axis=1)
    assert np.allclose(model.probabilities(np.asarray(xs))[:, 0], 1 / (1 + np.exp(-margin)), atol=1e-6)


def test_shipped_clamp_detector_on_the_held_out_family() -> None:
    """The goal of issue 19 on a small sample: >= 0.95 where the best no-learning baseline,
    fitted on training-family trials, stays far below (the bench measures it on 1,200 trials)."""
    model = load_default("clamp")
    tx, ty = sim.clamp_dataset(7062, 240, conditions=sim.family(sim.HELD_OUT))
    xs, ys = sim.clamp_dataset(7063, 240, conditions=sim.family("train"))
    ours = train.accuracy(model, tx, ty)
    best = max(b.accuracy(tx, ty) for b in baselines.fit_all(xs, ys, CLICK_BAND).values())
    assert ours >= 0.9 and ours - best >= 0.2, (ours, best)


def test_slip_monitor_refuses_another_rate() -> None:
    with pytest.raises(RecordingError, match="10000 Hz"):
        slip.SlipMonitor(rate_hz=5000.0)
    assert slip.SlipMonitor(rate_hz=10_000.0).rate_hz == 10_000.0


# ---- the sealed family: one look, with the shipped models -----------------------------------------

def test_the_sealed_family_is_disjoint_from_training_and_the_held_out_family() -> None:
    """Issue 19 item 5: the sealed family shares no condition and no system with `train` or
    `heldout`, its seeds are used by no other part of the bench, and no shipped model names it."""
    import bench.tactile as bench

    sealed = sim.family(sim.SEALED)
    assert sealed and {c.family for c in sealed} == {sim.SEALED}
    others = sim.family("train") + sim.family(sim.HELD_OUT)
    assert not {c.name for c in sealed} & {c.name for c in others}
    assert not {c.setup for c in sealed} & {c.setup for c in others}
    assert not {c.setup.name for c in sealed} & {c.setup.name for c in others}
    assert {c.tips for c in sealed}.isdisjoint({c.tips for c in others})          # another mix of tips
    seeds = set(bench.SEALED_CLAMP + bench.SEALED_NEEDLE + bench.SEALED_SLIP)
    assert len(seeds) == len(bench.SEALED_CLAMP) + len(bench.SEALED_NEEDLE) + len(bench.SEALED_SLIP)
    used = {bench.CLAMP_TRAIN, bench.CLAMP_VAL, *bench.CLAMP_TESTS, bench.CLAMP_FINGER, bench.CLAMP_STRESS,
            bench.NEEDLE_TRAIN, bench.NEEDLE_VAL, *bench.NEEDLE_TESTS, bench.NEEDLE_FINGER,
            bench.SLIP_TRAIN, bench.SLIP_TEST, bench.GRASP_TEST}
    assert not seeds & used
    # the trials differ from the held-out family's on the same seed: another system draws them
    assert not np.array_equal(sim.clamp_dataset(7070, 4, conditions=sealed)[0][0],
                              sim.clamp_dataset(7070, 4, conditions=sim.family(sim.HELD_OUT))[0][0])
    names = {c.name for c in sealed} | {c.setup.name for c in sealed} | {sim.SEALED}
    for task in ("clamp", "needle", "slip"):
        info = load_default(task).info
        assert info["family"] == "train" and set(info["conditions"]) == {c.name for c in sim.family("train")}
        assert not names & {str(v) for v in info.values()} and not names & set(info["conditions"]), task
