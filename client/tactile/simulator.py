"""A seeded physical simulator of the Tactipatch signals, following D4.2 section 4.

No real recordings ship with the project; tests and benchmarks run on this simulator, and
**figures measured on it are not figures on real sensors**. Every function takes a
`numpy.random.Generator` (or a seed) and a `Setup`, so a dataset is reproducible from its seed,
and two setups stand for two mechanical systems (the report's Panda gripper and the TraceBot
finger, section 4.6) for the transfer test.

Piezoelectric signal (LSB, 10 kHz), the sum of:

- **sensor noise**: white Gaussian, sigma `noise_lsb` (the report measured ~2.5 LSB);
- **force-controller spikes**: single-sample spikes of ~10 LSB at `spike_rate_hz` (Poisson);
- **motor vibration**: a fundamental `motor_hz` (+-10 % per trial) with two harmonics;
- **tube movement**: band-limited low-frequency wobble (2-20 Hz) from the tubing dragging on
  the hand, a few to `tube_lsb` LSB;
- **impacts**: accidental knocks: a unipolar pulse then a ringing of the structure at
  400-900 Hz, decaying in < 1 ms;
- the **task event**, per task:
  - clamp click (4.4): two damped modes, the main one at `click_hz` with a per-trial frequency
    spread of `click_spread` (relative s.d.; "varies a little bit in frequency according to
    tests"), decay `click_decay_ms`, random polarity (the report's "disparity in the
    representation of maximum values"); a failed closure has no click but may have a tooth
    skipping over the latch (a short 1.0-1.6 kHz burst) and the slow squeeze of the jaws;
  - needle insertion (4.5): the septum's resistance as a slow force ramp (the piezo sees its
    derivative), then the puncture, a sharp force drop; failures: `border` (the needle hits the
    bottle's border and is crushed: a very high spike), `miss` (no significant disturbance),
    `cap` (the needle presses the rubber cap without penetrating: ramp up, hold, release, no drop);
  - slip (4.7): from the onset, the stick-slip release burst, then a texture of micro-impulses
    ringing at 1-4 kHz at a rate that grows with the sliding speed; the tests without slip are
    `still` (steady pressure), `vibration` (an external 50-600 Hz shaker) and `motion` (robot
    moving: motor lines, tubes, knocks), like the report's Carousel database.

Modelling choices that make the tasks learnable, as the report's set-up did: in a successful
clamp closure knocks stay below the click (the verification period is short and the robot
isolated: "no need to include highly unlikely events"); needle trials see only small knocks.

Piezoresistive frames (8x8 per phalanx, 100 Hz) and finger joint positions come from
`grasp_scene` (section 4.3): an object held between the fingers, the fingers closed on each
other, or nothing touched.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .grasp import GRASP_STATES, Gripper
from .recording import FRAMES_RATE_HZ, PIEZO_RATE_HZ, Recording, Segment

FS = PIEZO_RATE_HZ
NEEDLE_OUTCOMES = ("success", "border", "miss", "cap")


@dataclass(frozen=True)
class Setup:
    """The mechanical and electrical properties of one robot + sensor system."""

    name: str = "panda"
    gain: float = 1.0              # coupling of events into the sensor
    noise_lsb: float = 2.5
    spike_lsb: float = 10.0
    spike_rate_hz: float = 4.0
    motor_hz: float = 120.0
    motor_lsb: float = 3.0
    tube_lsb: float = 15.0
    impact_rate_hz: float = 0.8
    click_hz: float = 2800.0
    click_spread: float = 0.10
    click_decay_ms: float = 1.2


PANDA = Setup()
"""The report's training setup: one sensor on the Panda's gripper."""

FINGER = Setup(name="finger", gain=0.5, noise_lsb=3.0, motor_hz=90.0, motor_lsb=4.0, tube_lsb=10.0,
               impact_rate_hz=1.5, click_hz=2100.0, click_spread=0.15, click_decay_ms=2.0)
"""A different system: another coating (lower, slower-decaying click) and arm (section 4.6)."""


def _rng(seed: int | np.random.Generator) -> np.random.Generator:
    return seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)


def _ringing(n: int, hz: float, decay_s: float, attack_s: float = 1e-4, phase: float = 0.0) -> np.ndarray:
    t = np.arange(n) / FS
    return (1 - np.exp(-t / attack_s)) * np.exp(-t / decay_s) * np.sin(2 * np.pi * hz * t + phase)


def _add(signal: np.ndarray, at: int, event: np.ndarray) -> None:
    end = min(signal.shape[0], at + event.shape[0])
    if at < end:
        signal[at:end] += event[: end - at]


def background(rng: np.random.Generator, n: int, setup: Setup, *, impacts: bool = True,
               impact_max_lsb: float = 120.0, tube: bool = True) -> np.ndarray:
    """Noise, force-controller spikes, motor vibration, tube movement and (optionally) impacts."""
    t = np.arange(n) / FS
    x = rng.normal(0.0, setup.noise_lsb, n)
    spikes = rng.poisson(setup.spike_rate_hz * n / FS)
    where = rng.integers(0, n, spikes)
    x[where] += rng.choice([-1.0, 1.0], spikes) * setup.spike_lsb * rng.uniform(0.7, 1.3, spikes)
    f = setup.motor_hz * rng.uniform(0.9, 1.1)
    amp = setup.motor_lsb * rng.uniform(0.3, 1.5)
    for k, share in ((1, 1.0), (2, 0.5), (3, 0.25)):
        x += amp * share * np.sin(2 * np.pi * k * f * t + rng.uniform(0, 2 * np.pi))
    if tube:
        wobble = np.zeros(n)
        for _ in range(3):
            wobble += np.sin(2 * np.pi * rng.uniform(2.0, 20.0) * t + rng.uniform(0, 2 * np.pi))
        x += setup.tube_lsb * rng.uniform(0.0, 1.0) * wobble / 3 * np.clip(
            np.sin(np.pi * (t - rng.uniform(0, t[-1] + 1e-9)) / max(t[-1], 1e-3)) ** 2, 0, 1)
    if impacts:
        for _ in range(rng.poisson(setup.impact_rate_hz * n / FS)):
            _add(x, int(rng.integers(0, n)), impact(rng, setup, rng.uniform(15.0, impact_max_lsb)))
    return x


def impact(rng: np.random.Generator, setup: Setup, amplitude: float) -> np.ndarray:
    """An accidental knock: a unipolar pulse and a short structural ringing at 400-900 Hz."""
    n = 80
    t = np.arange(n) / FS
    pulse = np.where(t < 5e-4, np.sin(np.pi * t / 5e-4), 0.0)
    ring = _ringing(n, rng.uniform(400.0, 900.0), rng.uniform(4e-4, 9e-4))
    return rng.choice([-1.0, 1.0]) * amplitude * setup.gain * (0.6 * pulse + ring)


def click(rng: np.random.Generator, setup: Setup, amplitude: float) -> np.ndarray:
    """The clamp's click: two damped modes with a per-trial frequency spread, random polarity."""
    n = 200
    f = setup.click_hz * (1 + setup.click_spread * float(np.clip(rng.normal(), -2.5, 2.5)))
    decay = setup.click_decay_ms * 1e-3 * rng.uniform(0.8, 1.25)
    sig = _ringing(n, f, decay) + 0.35 * _ringing(n, f * rng.uniform(1.5, 1.7), decay * 0.6, phase=rng.uniform(0, 6.3))
    return rng.choice([-1.0, 1.0]) * amplitude * setup.gain * sig / np.abs(sig).max()


def clamp_trial(seed: int | np.random.Generator, success: bool, setup: Setup = PANDA,
                duration_s: float = 0.5) -> np.ndarray:
    """One clamp closure's piezoelectric signal (LSB), with or without the click."""
    rng = _rng(seed)
    n = int(duration_s * FS)
    at = int(rng.uniform(0.25, 0.75) * n)
    amplitude = rng.uniform(50.0, 200.0)
    # Knocks stay below the click when there is one: the verification period is short and the
    # robot isolated (4.4), so a knock louder than the click is one of the "highly unlikely events".
    x = background(rng, n, setup, impact_max_lsb=0.6 * amplitude if success else 150.0)
    squeeze = np.exp(-0.5 * ((np.arange(n) - at) / (0.03 * FS)) ** 2)
    x += rng.uniform(5.0, 25.0) * setup.gain * np.gradient(squeeze) * 0.03 * FS
    if success:
        _add(x, at, click(rng, setup, amplitude))
    elif rng.random() < 0.5:   # a latch tooth skipping: short, lower, weaker than a click
        f = rng.uniform(1000.0, 1600.0)
        burst = _ringing(120, f, rng.uniform(2e-4, 4e-4)) * rng.choice([-1.0, 1.0])
        _add(x, at, rng.uniform(15.0, 60.0) * setup.gain * burst / np.abs(burst).max())
    return x.astype(np.float32)


def knocked_click(seed: int | np.random.Generator, setup: Setup = PANDA, ratio: tuple[float, float] = (1.5, 3.0),
                  duration_s: float = 0.5) -> np.ndarray:
    """A stress case outside `clamp_trial`'s trials: a successful closure whose click (50-200 LSB)
    is at least 300 samples away from a knock `ratio` times louder."""
    rng = _rng(seed)
    n = int(duration_s * FS)
    x = background(rng, n, setup, impacts=False)
    amplitude = rng.uniform(50.0, 200.0)
    at = int(rng.uniform(0.3, 0.7) * n)
    _add(x, at, click(rng, setup, amplitude))
    knock = at
    while abs(knock - at) < 300:
        knock = int(rng.integers(0, n - 100))
    _add(x, knock, impact(rng, setup, amplitude * rng.uniform(*ratio)))
    return x.astype(np.float32)


def quiet_click(seed: int | np.random.Generator, amplitude: float, setup: Setup = PANDA,
                duration_s: float = 0.5) -> np.ndarray:
    """A stress case: a click of `amplitude` LSB in the middle of sensor noise alone."""
    rng = _rng(seed)
    n = int(duration_s * FS)
    x = rng.normal(0.0, setup.noise_lsb, n)
    _add(x, n // 2, click(rng, setup, amplitude))
    return x.astype(np.float32)


def needle_trial(seed: int | np.random.Generator, outcome: str, setup: Setup = PANDA,
                 duration_s: float = 2.0) -> np.ndarray:
    """One needle insertion's piezoelectric signal (LSB); `outcome` in `NEEDLE_OUTCOMES`."""
    if outcome not in NEEDLE_OUTCOMES:
        raise ValueError(f"needle outcome {outcome!r} is not one of {', '.join(NEEDLE_OUTCOMES)}")
    rng = _rng(seed)
    n = int(duration_s * FS)
    t = np.arange(n) / FS
    x = background(rng, n, setup, impact_max_lsb=20.0)
    g = setup.gain * rng.uniform(0.75, 1.3)
    t0 = rng.uniform(0.6, 1.2)                       # needle meets the septum / border
    if outcome == "miss":
        return x.astype(np.float32)
    if outcome == "border":
        _add(x, int(t0 * FS), g * rng.uniform(400.0, 900.0) * rng.choice([-1.0, 1.0]) * (
            _ringing(300, rng.uniform(1500.0, 3000.0), rng.uniform(3e-4, 8e-4)) + 0.5 * np.exp(-np.arange(300) / 40.0)))
        # the crushed needle then scrapes on the glass for a moment
        _add(x, int(t0 * FS) + 300, g * rng.uniform(5.0, 15.0) * rng.normal(0, 1, int(0.05 * FS)))
        return x.astype(np.float32)
    ramp = rng.uniform(0.12, 0.3)                    # seconds of pressing on the septum
    rise = g * rng.uniform(30.0, 60.0)               # piezo level while the force rises (dF/dt)
    pressing = (t >= t0) & (t < t0 + ramp)
    x += np.where(pressing, rise * np.sin(np.pi * np.clip((t - t0) / ramp, 0, 1)) ** 0.5, 0.0)
    if outcome == "success":
        at = int((t0 + ramp) * FS)
        drop = g * rng.uniform(120.0, 260.0)         # the puncture: force collapses in ~3 ms
        _add(x, at, -drop * np.exp(-np.arange(400) / 30.0) * (1 - np.exp(-np.arange(400) / 4.0)))
        _add(x, at, g * 30.0 * _ringing(300, rng.uniform(900.0, 1800.0), 8e-4))
        slide = int(rng.uniform(0.1, 0.25) * FS)     # friction while sliding through
        _add(x, at + 400, g * rng.uniform(2.0, 6.0) * (1 + rng.normal(0, 1, slide)))
    else:  # cap: press, hold, then the controller backs off: the force falls smoothly
        hold = rng.uniform(0.05, 0.2)
        back = rng.uniform(0.12, 0.3)
        t1 = t0 + ramp + hold
        releasing = (t >= t1) & (t < t1 + back)
        x -= np.where(releasing, rise * rng.uniform(0.7, 1.1) * np.sin(np.pi * np.clip((t - t1) / back, 0, 1)) ** 0.5, 0.0)
    return x.astype(np.float32)


@dataclass(frozen=True)
class SlipTrial:
    """A slip-database test: the signal, its onset (s) or None, and what was done."""

    piezo: np.ndarray
    onset: float | None
    kind: str


SLIP_KINDS = ("still", "vibration", "motion", "slip")
_SLIP_ORDER = ("slip", "still", "slip", "vibration", "slip", "motion")


def slip_trial(seed: int | np.random.Generator, kind: str, setup: Setup = PANDA,
               duration_s: float = 1.2) -> SlipTrial:
    """One Carousel-like test (4.7): `still`, `vibration`, `motion` (no slip) or `slip`."""
    if kind not in SLIP_KINDS:
        raise ValueError(f"slip trial kind {kind!r} is not one of {', '.join(SLIP_KINDS)}")
    rng = _rng(seed)
    n = int(duration_s * FS)
    t = np.arange(n) / FS
    if kind == "still":
        x = background(rng, n, replace(setup, motor_lsb=0.3), impacts=False, tube=False)
    elif kind == "vibration":
        x = background(rng, n, setup, impacts=False, tube=False)
        f = rng.uniform(50.0, 600.0)
        x += rng.uniform(5.0, 30.0) * np.sin(2 * np.pi * f * t) * (0.6 + 0.4 * np.sin(2 * np.pi * rng.uniform(0.5, 3) * t))
    elif kind == "motion":
        x = background(rng, n, replace(setup, impact_rate_hz=1.5), impact_max_lsb=60.0)
    else:
        x = background(rng, n, setup, impacts=False)
    if kind != "slip":
        return SlipTrial(x.astype(np.float32), None, kind)
    onset = rng.uniform(0.3, 0.8) * duration_s
    at = int(onset * FS)
    speed = rng.uniform(0.2, 1.0)                   # of the Carousel's range
    _add(x, at, setup.gain * rng.uniform(20.0, 50.0) * rng.choice([-1.0, 1.0])
         * _ringing(100, rng.uniform(1500.0, 3500.0), 5e-4))
    rate = 800.0 + 2500.0 * speed                   # micro-slips per second
    count = rng.poisson(rate * (n - at) / FS)
    where = rng.integers(at, n, count)
    heights = setup.gain * rng.uniform(4.0, 10.0, count) * (0.5 + speed) * rng.choice([-1.0, 1.0], count)
    bank = rng.integers(0, 8, count)                # each micro-slip rings at one of 8 frequencies
    for k, hz in enumerate(np.linspace(1000.0, 4000.0, 8) * rng.uniform(0.95, 1.05)):
        train = np.zeros(n)
        np.add.at(train, where[bank == k], heights[bank == k])
        x += np.convolve(train, _ringing(60, hz, 5e-4))[:n]
    return SlipTrial(x.astype(np.float32), float(onset), kind)


# ---- grasp presence (4.3): piezoresistive frames and finger kinematics ---------------------



def _closing_angle(gripper: Gripper, gap_mm: float) -> float:
    """Proximal angle that puts the (kept parallel) distal faces at +-gap_mm/2 from the centre."""
    reach = gripper.base_mm - gripper.thickness_mm / 2 - gap_mm / 2
    return float(np.arcsin(np.clip(reach / gripper.proximal_mm, -1.0, 1.0)))


def _encoders(rng: np.random.Generator, q1: float, q2: float) -> np.ndarray:
    return (np.array([q1, q2, q1, q2]) + rng.normal(0.0, 0.003, 4)).astype(np.float32)


def grasp_scene(seed: int | np.random.Generator, state: str, gripper: Gripper = Gripper(),
                noise: float = 3.0) -> tuple[np.ndarray, np.ndarray]:
    """One frame per patch (4, 8, 8) and the joints (4,) = (l_q1, l_q2, r_q1, r_q2) for `state`.

    `held`: a cylinder (radius 4-20 mm) or a box held between the distal phalanges;
    `fingers_touching`: the fingers closed on nothing, their distal faces (or only their tips,
    when the distal joints bend further) pressed on each other; `no_contact`: open or closing
    fingers touching nothing. Values are pressure-like units, noise of s.d. `noise` and tare.
    """
    if state not in GRASP_STATES:
        raise ValueError(f"grasp state {state!r} is not one of {', '.join(GRASP_STATES)}")
    rng = _rng(seed)
    frames = np.abs(rng.normal(0.0, noise, (4, 8, 8))) + rng.uniform(0.0, 5.0, (4, 1, 1))
    rows = (np.arange(8) + 0.5) / 8 * gripper.distal_mm
    cols = (np.arange(8) - 3.5) * gripper.pitch_mm
    if state == "no_contact":
        q1 = _closing_angle(gripper, rng.uniform(15.0, 50.0))
        q2 = -q1 + rng.uniform(-0.1, 0.1)
        return frames.astype(np.float32), _encoders(rng, q1, q2)
    if state == "held":
        radius = rng.uniform(4.0, 20.0)
        q1 = _closing_angle(gripper, 2 * radius)
        q2 = -q1
        center = rng.uniform(0.3, 0.8) * gripper.distal_mm
        length = rng.uniform(6.0, 20.0)                 # of the object along y
        width = rng.uniform(1.5, 6.0) if rng.random() < 0.6 else rng.uniform(6.0, 15.0)  # cylinder or box face
        force = rng.uniform(60.0, 200.0)
        profile = force * np.exp(-0.5 * ((rows - center) / width) ** 2)[:, None] * (np.abs(cols) <= length / 2)[None, :]
        for patch in (1, 3):
            frames[patch] += profile * rng.uniform(0.8, 1.2)
        return frames.astype(np.float32), _encoders(rng, q1, q2)
    # fingers touching: faces meet at x = 0; bending the distal joints further leaves only the tips
    tips_only = rng.random() < 0.5
    bend = rng.uniform(0.05, 0.15) if tips_only else 0.0
    # the proximal angle at which the distal faces (or their tips) meet at x = 0
    reach = gripper.base_mm - gripper.distal_mm * np.sin(bend) - gripper.thickness_mm / 2 * np.cos(bend)
    q1 = float(np.arcsin(reach / gripper.proximal_mm))
    q2 = -q1 + bend
    force = rng.uniform(60.0, 200.0)
    along = np.exp(-((gripper.distal_mm - rows) / 4.0)) if tips_only else np.ones(8)
    profile = force * along[:, None] * np.ones(8)[None, :]
    for patch in (1, 3):
        frames[patch] += profile * rng.uniform(0.9, 1.1)
    return frames.astype(np.float32), _encoders(rng, q1, q2)


# ---- whole annotated sessions, as the Tactipatch software records them ----------------------

SESSION_TASKS = ("clamp", "needle", "slip")


def session(seed: int, task: str, trials: int, setup: Setup = PANDA, sensor_id: str = "tactipatch-sim-0",
            gap_s: float = 0.3) -> Recording:
    """An annotated recording of `trials` clamp closures, needle insertions or slip tests.

    Each trial is `free` (gap) then `operating` (the trial's signal); clamp and needle trials
    are followed by `success` or `failure` (for needles, `note` is the failure mode), as the
    Tactipatch UI annotates them, with outcomes in turn; slip tests (`slip_dataset`'s kinds in
    turn) carry a `slip` segment from the onset to the end of the test when they slip.
    """
    if task not in SESSION_TASKS:
        raise ValueError(f"session task {task!r} is not one of {', '.join(SESSION_TASKS)}")
    rng = _rng(seed)
    parts: list[np.ndarray] = []
    segments: list[Segment] = []
    clock = 0.0
    for i in range(trials):
        gap = background(rng, int(gap_s * FS), setup, impacts=False)
        parts.append(gap)
        segments.append(Segment("free", clock, clock + gap_s))
        clock += gap_s
        outcome: Segment | None = None
        if task == "clamp":
            ok = i % 2 == 0
            signal = clamp_trial(rng, ok, setup)
        elif task == "needle":
            mode = NEEDLE_OUTCOMES[i % len(NEEDLE_OUTCOMES)]
            signal = needle_trial(rng, mode, setup)
        else:
            test = slip_trial(rng, _SLIP_ORDER[i % len(_SLIP_ORDER)], setup)
            signal = test.piezo
        length = signal.shape[0] / FS
        if task == "clamp":
            outcome = Segment("success" if ok else "failure", clock + length, clock + length)
        elif task == "needle":
            outcome = Segment("success" if mode == "success" else "failure", clock + length, clock + length,
                              "" if mode == "success" else mode)
        elif test.onset is not None:
            outcome = Segment("slip", clock + test.onset, clock + length)
        parts.append(signal)
        segments.append(Segment("operating", clock, clock + length))
        if outcome is not None:
            segments.append(outcome)
        clock += length
    piezo = np.concatenate(parts).astype(np.float32)
    m = int(piezo.shape[0] / FS * FRAMES_RATE_HZ)
    frames = np.abs(rng.normal(0.0, 2.0, (1, m, 8, 8))).astype(np.float32)
    return Recording(piezo[None], frames, [sensor_id], segments=segments,
                     info={"simulated": True, "setup": setup.name, "seed": seed, "task": task})


# ---- datasets for training and benchmarks -----------------------------------------------------

def clamp_dataset(seed: int, count: int, setup: Setup = PANDA) -> tuple[list[np.ndarray], np.ndarray]:
    """`count` clamp closures, half successes (label 0 = success, 1 = failure), from `seed`."""
    rng = np.random.default_rng(seed)
    labels = np.arange(count) % 2
    return [clamp_trial(rng, label == 0, setup) for label in labels], labels


def needle_dataset(seed: int, count: int, setup: Setup = PANDA) -> tuple[list[np.ndarray], np.ndarray]:
    """`count` needle insertions cycling through `NEEDLE_OUTCOMES` (labels index it), from `seed`."""
    rng = np.random.default_rng(seed)
    labels = np.arange(count) % len(NEEDLE_OUTCOMES)
    return [needle_trial(rng, NEEDLE_OUTCOMES[label], setup) for label in labels], labels


def slip_dataset(seed: int, count: int, setup: Setup = PANDA) -> list[SlipTrial]:
    """`count` slip tests: half `slip`, the rest still, vibration and motion in turn, from `seed`."""
    rng = np.random.default_rng(seed)
    return [slip_trial(rng, _SLIP_ORDER[i % len(_SLIP_ORDER)], setup) for i in range(count)]
