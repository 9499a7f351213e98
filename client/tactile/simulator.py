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

The trial functions' default condition, `ISOLATED` (family `legacy`), is the first simulator's
and draws exactly what it drew: in a successful clamp closure knocks stay below the click,
needle trials see only small knocks, slips and vibrations keep apart, one steel tip. That made
one threshold on one number score 85-100 %. The other `Condition`s (`FAMILIES`: `train` for
training and model selection, `heldout` for the final figures, `sealed` for one look only,
`transfer` for another system) add every difficulty of section 4 and of real piezo channels;
see `Condition`.

The `sealed` family (`SEALED`) was fixed, and committed, before any model or baseline was ever
run on it; the `heldout` family had been looked at four times while training changed, so it
took part in model selection. `sealed` draws from the same difficulty ranges as the other
families (section 4's impacts in every trial, motors, tubes, in-band noise, weak events,
lookalike failures, annotation jitter, drift, saturation), on another system instance (`CELL`)
than training (`PANDA` varied, glove, pump) and `heldout` (`LINE`), with another mix of knocks
and slip tips; the bench evaluates the shipped models on it once, on seeds (5xx) no other part
of the project uses. It must not be changed after that look.

Piezoresistive frames (8x8 per phalanx, 100 Hz) and finger joint positions come from
`grasp_scene` (section 4.3): an object held between the fingers, the fingers closed on each
other, or nothing touched.
"""

from __future__ import annotations

from collections.abc import Sequence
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
    click_ratio: tuple[float, float] = (1.5, 1.7)      # the second mode's frequency over the first's
    impact_hz: tuple[float, float] = (400.0, 900.0)    # the structure's ringing after a knock
    coating_hz: float = 0.0        # the coating's mechanical low-pass on every event (0: none)
    saturation_lsb: float = 0.0    # the amplifier's clipping level (0: none)


PANDA = Setup()
"""The report's training setup: one sensor on the Panda's gripper."""

FINGER = Setup(name="finger", gain=0.5, noise_lsb=3.0, motor_hz=90.0, motor_lsb=4.0, tube_lsb=10.0,
               impact_rate_hz=1.5, click_hz=2100.0, click_spread=0.15, click_decay_ms=2.0,
               click_ratio=(1.3, 1.45), impact_hz=(600.0, 1400.0), coating_hz=3000.0, saturation_lsb=160.0)
"""A different system (section 4.6): another coating, softer, that low-passes every event at
3 kHz and halves the coupling; a lower, slower-decaying click with its second mode closer to
the first; a stiffer arm ringing higher after a knock; slower motors; an amplifier clipping at
160 LSB."""

LINE = Setup(name="panda-line", gain=0.9, noise_lsb=2.8, motor_hz=150.0, motor_lsb=4.0, tube_lsb=20.0,
             impact_rate_hz=2.0, click_hz=2650.0, click_spread=0.12, click_decay_ms=1.4, click_ratio=(1.45, 1.65),
             impact_hz=(500.0, 1100.0), saturation_lsb=220.0)
"""The held-out family's system: a Panda re-mounted on the line (another batch of clamps, a
slightly lower click, faster motors, more tubing, amplifier clipping at 220 LSB). No training
or model selection ever sees it."""


CELL = Setup(name="panda-cell", gain=1.1, noise_lsb=2.4, motor_hz=105.0, motor_lsb=3.5, tube_lsb=12.0,
             impact_rate_hz=1.2, click_hz=2950.0, click_decay_ms=1.05, click_ratio=(1.55, 1.75),
             impact_hz=(450.0, 1000.0), saturation_lsb=250.0)
"""The sealed family's system: a third Panda, in another cell (another clamp batch: a slightly
higher, faster-decaying click; slower motors, a stiffer coupling, amplifier clipping at 250 LSB).
Each property `varied_setup` varies lies inside the range the training family's systems
(`systems=1`) span around `PANDA`; the clipping level is between training's (none, 200 LSB). No
training, model selection or earlier figure used this system."""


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
    ring = _ringing(n, rng.uniform(*setup.impact_hz), rng.uniform(4e-4, 9e-4))
    return _coated(setup, rng.choice([-1.0, 1.0]) * amplitude * setup.gain * (0.6 * pulse + ring))


def metallic_impact(rng: np.random.Generator, setup: Setup, amplitude: float) -> np.ndarray:
    """A knock of metal on metal (the gripper on the clamp's frame, a tool on the rack): a short
    pulse and a ringing at 1.8-4.2 kHz, inside the click's band, decaying in 0.2-0.6 ms."""
    n = 80
    t = np.arange(n) / FS
    pulse = np.where(t < 2e-4, np.sin(np.pi * t / 2e-4), 0.0)
    ring = _ringing(n, rng.uniform(1800.0, 4200.0), rng.uniform(2e-4, 6e-4))
    return _coated(setup, rng.choice([-1.0, 1.0]) * amplitude * setup.gain * (0.5 * pulse + ring))


def _coated(setup: Setup, event: np.ndarray) -> np.ndarray:
    """The event as the sensor sees it through the coating (a one-pole low-pass at `coating_hz`)."""
    if not setup.coating_hz:
        return event
    a = 1.0 - np.exp(-2 * np.pi * setup.coating_hz / FS)
    kernel = a * (1 - a) ** np.arange(int(5 / a) + 1)
    return np.convolve(event, kernel)[: event.shape[0]]


def click(rng: np.random.Generator, setup: Setup, amplitude: float) -> np.ndarray:
    """The clamp's click: two damped modes with a per-trial frequency spread, random polarity."""
    n = 200
    f = setup.click_hz * (1 + setup.click_spread * float(np.clip(rng.normal(), -2.5, 2.5)))
    decay = setup.click_decay_ms * 1e-3 * rng.uniform(0.8, 1.25)
    sig = _ringing(n, f, decay) + 0.35 * _ringing(n, f * rng.uniform(*setup.click_ratio), decay * 0.6,
                                                  phase=rng.uniform(0, 6.3))
    return _coated(setup, rng.choice([-1.0, 1.0]) * amplitude * setup.gain * sig / np.abs(sig).max())


# ---- conditions: every difficulty the report names, by family ---------------------------------

@dataclass(frozen=True)
class Condition:
    """The circumstances of a batch of trials: the system (`setup`) and what disturbs it.

    `ISOLATED` (family `legacy`) is the first simulator's set-up, drawn as it was, whatever its
    other fields say; any other condition, the harder ones of `FAMILIES` and your own, adds what
    the report (4.4-4.7) and real piezo channels have, as its fields say:

    - `knocks_min`: accidental impacts in *every* trial ("in all of our experiments"), at least
      this many, at `knock_rel` times the trial's event level (a click, a puncture), in
      successes and failures alike, so a knock may be louder than the click;
    - `metallic`: the share of knocks ringing inside the click's band (`metallic_impact`);
    - `chatter_lsb`: a continuous band-limited noise at 1.5-4.5 kHz (a pump, gear chatter),
      the click's and the slips' band, amplitude-modulated;
    - `event_lsb`: the range of the event's level (clicks as weak as a few times the noise);
    - `lookalike`: the share of failures that almost sound like success (a latch tick at the
      click's frequency; a needle pressing on the rim before it crushes; a cap that tears
      slowly; a 50-200 ms burst of noise in the slips' band);
    - `jitter_s`: the annotation's timing error (a person presses "free" late or early): events
      may sit near a segment's edge; `sync_s`: the slip onsets' (the Carousel syncs within
      10 ms): they are annotated off by this s.d.;
    - `drift_lsb`: the slow baseline drift of a piezo channel (temperature, charge leakage), a
      0.05-0.5 Hz wave, slower than any event;
    - `tips`: the slip database's contact tips (`TIPS`: shape, softness, size, material);
    - `systems`: how far each trial's system strays from `setup` (`varied_setup`): the report
      trained on a glove and on the robot so as not to fit one machine; a training condition
      with `systems` = 1 stands for many arms, motors and clamps.

    `family` says where a condition may be used: `train` for training and model selection,
    `heldout` for the final figures (looked at while training changed), `sealed` for one look
    at the shipped models only, `transfer` for another system, `legacy` the first simulator's,
    `custom` (the default) a condition of your own.
    """

    name: str = "custom"
    family: str = "custom"
    setup: Setup = PANDA
    knocks_min: int = 0
    knock_rel: tuple[float, float] = (0.2, 1.5)
    metallic: float = 0.0
    chatter_lsb: float = 0.0
    event_lsb: tuple[float, float] = (50.0, 200.0)
    lookalike: float = 0.0
    jitter_s: float = 0.0
    drift_lsb: float = 0.0
    tips: tuple[str, ...] = ("steel-sphere",)
    systems: float = 0.0
    sync_s: float = 0.01

    @property
    def legacy(self) -> bool:
        """Whether this is the first simulator's isolated set-up (whose draws stay as they were)."""
        return self.family == "legacy"


@dataclass(frozen=True)
class Tip:
    """A Carousel contact tip: where its micro-slips ring, how fast they die, how strong and dense."""

    name: str
    ring_hz: tuple[float, float]
    decay_s: float
    height: float        # relative micro-impulse height
    rate: float          # relative micro-slip rate
    release: float       # relative stick-slip release amplitude


TIPS = {t.name: t for t in (
    Tip("steel-sphere", (1000.0, 4000.0), 5e-4, 1.0, 1.0, 1.0),       # the first simulator's tip
    Tip("abs-flat", (900.0, 3200.0), 6e-4, 0.8, 0.8, 0.9),
    Tip("silicone-soft", (300.0, 1400.0), 1.2e-3, 0.45, 0.5, 0.5),     # soft: low, damped, sparse
    Tip("foam-large", (250.0, 1100.0), 1.5e-3, 0.35, 0.4, 0.4),
    Tip("rubber-dome", (400.0, 2000.0), 9e-4, 0.55, 0.6, 0.6),        # the held-out family's tips
    Tip("glass-vial", (1200.0, 4500.0), 4e-4, 0.7, 0.9, 0.8),
)}

ISOLATED = Condition("isolated", "legacy")
"""The first simulator: knocks kept below the click, needle knocks capped at 20 LSB, a steel tip."""

FAMILIES: dict[str, tuple[Condition, ...]] = {
    "legacy": (ISOLATED,),
    "train": (
        Condition("lab", "train", PANDA, knocks_min=1, knock_rel=(0.2, 1.8), metallic=0.35, chatter_lsb=1.5,
                  event_lsb=(15.0, 200.0), lookalike=0.35, jitter_s=0.02, drift_lsb=20.0,
                  tips=("steel-sphere", "abs-flat", "silicone-soft"), systems=1.0),
        Condition("glove", "train", replace(PANDA, name="glove", gain=0.8, motor_lsb=0.5, tube_lsb=5.0),
                  knocks_min=1, knock_rel=(0.3, 2.0), metallic=0.4, chatter_lsb=0.5, event_lsb=(12.0, 150.0),
                  lookalike=0.4, jitter_s=0.05, drift_lsb=40.0, tips=("abs-flat", "foam-large", "steel-sphere"),
                  systems=1.0),
        Condition("pump", "train", replace(PANDA, name="panda-pump", saturation_lsb=200.0), knocks_min=2,
                  knock_rel=(0.2, 1.5), metallic=0.5, chatter_lsb=4.0, event_lsb=(20.0, 250.0), lookalike=0.3,
                  jitter_s=0.02, drift_lsb=30.0, tips=("silicone-soft", "steel-sphere", "foam-large"), systems=1.0),
    ),
    "heldout": (
        Condition("line", "heldout", LINE, knocks_min=2, knock_rel=(0.2, 2.0), metallic=0.45, chatter_lsb=2.5,
                  event_lsb=(15.0, 200.0), lookalike=0.4, jitter_s=0.03, drift_lsb=50.0,
                  tips=("rubber-dome", "glass-vial")),
        Condition("line-busy", "heldout", replace(LINE, name="panda-line-busy", impact_rate_hz=4.0), knocks_min=3,
                  knock_rel=(0.3, 2.0), metallic=0.55, chatter_lsb=3.5, event_lsb=(12.0, 180.0), lookalike=0.4,
                  jitter_s=0.04, drift_lsb=35.0, tips=("rubber-dome", "glass-vial", "abs-flat")),
    ),
    # Fixed before any figure on it (issue 19 item 5); the ranges are the other families': knocks
    # in every trial up to ~2x the event, metal knocks 45-55 %, chatter 2-3 LSB, events down to
    # 12-14 LSB, lookalikes 35-40 %, jitter 25-35 ms, drift 25-45 LSB; tips in a mix no other
    # family has (a hard sphere, a rubber dome and a large foam; glass, soft silicone and flat ABS).
    "sealed": (
        Condition("cell", "sealed", CELL, knocks_min=1, knock_rel=(0.25, 1.9), metallic=0.45, chatter_lsb=2.0,
                  event_lsb=(14.0, 220.0), lookalike=0.35, jitter_s=0.035, drift_lsb=25.0,
                  tips=("steel-sphere", "rubber-dome", "foam-large")),
        Condition("cell-busy", "sealed", replace(CELL, name="panda-cell-busy", impact_rate_hz=3.0, saturation_lsb=200.0),
                  knocks_min=2, knock_rel=(0.2, 2.0), metallic=0.55, chatter_lsb=3.0, event_lsb=(12.0, 200.0),
                  lookalike=0.4, jitter_s=0.025, drift_lsb=45.0, tips=("glass-vial", "silicone-soft", "abs-flat")),
    ),
    "transfer": (
        Condition("finger", "transfer", FINGER, knocks_min=1, knock_rel=(0.2, 1.8), metallic=0.35,
                  chatter_lsb=1.5, event_lsb=(30.0, 300.0), lookalike=0.35, jitter_s=0.02, drift_lsb=20.0,
                  tips=("rubber-dome", "abs-flat")),
    ),
}
HELD_OUT = "heldout"
"""The family no training may see: the bench's final figures are on it (it was looked at four
times while the training changed, so it took part in model selection)."""
SEALED = "sealed"
"""The family looked at once, with the shipped models (`python -m bench.tactile --family sealed`)."""


def family(name: str) -> tuple[Condition, ...]:
    """The conditions of a family (`legacy`, `train`, `heldout`, `sealed`, `transfer`)."""
    if name not in FAMILIES:
        raise ValueError(f"condition family {name!r} is not one of {', '.join(FAMILIES)}")
    return FAMILIES[name]


def _log_uniform(rng: np.random.Generator, low: float, high: float) -> float:
    return float(np.exp(rng.uniform(np.log(low), np.log(high))))


def _band_noise(rng: np.random.Generator, n: int, low_hz: float, high_hz: float) -> np.ndarray:
    """Unit-s.d. Gaussian noise limited to [low_hz, high_hz]."""
    spectrum = np.fft.rfft(rng.normal(0.0, 1.0, n))
    f = np.fft.rfftfreq(n, 1 / FS)
    spectrum[(f < low_hz) | (f > high_hz)] = 0.0
    x = np.fft.irfft(spectrum, n)
    return x / (x.std() + 1e-12)


def disturbances(rng: np.random.Generator, n: int, condition: Condition, level: float,
                 keep_clear: tuple[int, int] | None = None) -> np.ndarray:
    """What a hard condition adds to a trial: drift, in-band chatter, and knocks in every trial at
    `knock_rel` x `level` (the trial's event level), none inside `keep_clear` (samples)."""
    t = np.arange(n) / FS
    setup = condition.setup
    x = np.zeros(n)
    if condition.drift_lsb:
        x += condition.drift_lsb * rng.uniform(0.3, 1.0) * np.sin(
            2 * np.pi * rng.uniform(0.05, 0.5) * t + rng.uniform(0, 2 * np.pi))
    if condition.chatter_lsb:
        envelope = 0.5 + 0.5 * np.sin(2 * np.pi * rng.uniform(1.0, 8.0) * t + rng.uniform(0, 2 * np.pi))
        x += condition.chatter_lsb * rng.uniform(0.3, 1.0) * envelope * _band_noise(rng, n, 1500.0, 4500.0)
    count = max(condition.knocks_min, int(rng.poisson(setup.impact_rate_hz * n / FS)))
    last = max(n - 80, 1)
    lo, hi = (0, 0) if keep_clear is None else (max(keep_clear[0] - 80, 0), min(keep_clear[1], last))
    gap = max(hi - lo, 0)
    for _ in range(count):
        at = int(rng.integers(0, max(last - gap, 1)))
        at += gap if at >= lo else 0
        amplitude = level * rng.uniform(*condition.knock_rel)
        knock = metallic_impact if rng.random() < condition.metallic else impact
        _add(x, at, knock(rng, setup, amplitude))
    return x


def varied_setup(rng: np.random.Generator, setup: Setup, amount: float) -> Setup:
    """`setup` with its mechanical and electrical properties each scaled by a random factor (up
    to e^(+-r * amount), r per property: the click's frequency +-10 %, its decay +-25 %, the
    motors' frequency +-50 % and level +-70 %, ...)."""
    def scaled(value: float, spread: float) -> float:
        return value * float(np.exp(rng.uniform(-spread, spread) * amount))

    ratio, impact = scaled(1.0, 0.05), scaled(1.0, 0.3)
    return replace(setup, gain=scaled(setup.gain, 0.3), noise_lsb=scaled(setup.noise_lsb, 0.2),
                   motor_hz=scaled(setup.motor_hz, 0.5), motor_lsb=scaled(setup.motor_lsb, 0.7),
                   tube_lsb=scaled(setup.tube_lsb, 0.5), impact_rate_hz=scaled(setup.impact_rate_hz, 0.7),
                   click_hz=scaled(setup.click_hz, 0.1), click_decay_ms=scaled(setup.click_decay_ms, 0.25),
                   click_ratio=(setup.click_ratio[0] * ratio, setup.click_ratio[1] * ratio),
                   impact_hz=(setup.impact_hz[0] * impact, setup.impact_hz[1] * impact))


def _system(rng: np.random.Generator, c: Condition) -> Condition:
    """The condition with this trial's system (drawn only when the condition varies it)."""
    return replace(c, setup=varied_setup(rng, c.setup, c.systems)) if c.systems else c


def _saturate(x: np.ndarray, setup: Setup) -> np.ndarray:
    return np.clip(x, -setup.saturation_lsb, setup.saturation_lsb) if setup.saturation_lsb else x


def latch_tick(rng: np.random.Generator, setup: Setup, amplitude: float) -> np.ndarray:
    """A failed closure that almost sounds like success: the latch ticks at the click's frequency
    but does not lock; one mode, dying 2-4x faster than a click, no second mode."""
    f = setup.click_hz * (1 + setup.click_spread * float(np.clip(rng.normal(), -2.5, 2.5)))
    sig = _ringing(120, f, setup.click_decay_ms * 1e-3 * rng.uniform(0.2, 0.4))
    return _coated(setup, rng.choice([-1.0, 1.0]) * amplitude * setup.gain * sig / np.abs(sig).max())


def _clamp_hard(rng: np.random.Generator, success: bool, c: Condition, n: int) -> np.ndarray:
    c = _system(rng, c)
    setup = c.setup
    edge = 0.25 - min(c.jitter_s * 4, 0.2)              # a late or early annotation: near the edges
    at = int(rng.uniform(edge, 1 - edge) * n)
    amplitude = _log_uniform(rng, *c.event_lsb)
    x = background(rng, n, setup, impacts=False) + disturbances(rng, n, c, amplitude, (at, at + 60))
    squeeze = np.exp(-0.5 * ((np.arange(n) - at) / (0.03 * FS)) ** 2)
    x += rng.uniform(5.0, 25.0) * setup.gain * np.gradient(squeeze) * 0.03 * FS
    if success:
        _add(x, at, click(rng, setup, amplitude))
    elif rng.random() < c.lookalike:
        _add(x, at, latch_tick(rng, setup, amplitude * rng.uniform(0.5, 1.2)))
    elif rng.random() < 0.5:
        f = rng.uniform(1000.0, 1600.0)
        burst = _ringing(120, f, rng.uniform(2e-4, 4e-4)) * rng.choice([-1.0, 1.0])
        _add(x, at, amplitude * rng.uniform(0.2, 0.6) * setup.gain * burst / np.abs(burst).max())
    return _saturate(x, setup).astype(np.float32)


def clamp_trial(seed: int | np.random.Generator, success: bool, setup: Setup = PANDA,
                duration_s: float = 0.5, condition: Condition = ISOLATED) -> np.ndarray:
    """One clamp closure's piezoelectric signal (LSB), with or without the click; a `condition`
    other than `ISOLATED` brings its own setup (`setup` is then ignored) and difficulties."""
    rng = _rng(seed)
    n = int(duration_s * FS)
    if not condition.legacy:
        return _clamp_hard(rng, success, condition, n)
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


def _needle_hard(rng: np.random.Generator, outcome: str, c: Condition, n: int) -> np.ndarray:
    c = _system(rng, c)
    setup = c.setup
    t = np.arange(n) / FS
    g = setup.gain * rng.uniform(0.75, 1.3)
    level = g * _log_uniform(rng, 60.0, 300.0)       # the puncture's force drop, drawn for every outcome
    t0 = rng.uniform(max(0.6 - 4 * c.jitter_s, 0.25), min(1.2 + 4 * c.jitter_s, 1.45))
    start = int(t0 * FS)
    x = background(rng, n, setup, impacts=False) + disturbances(rng, n, c, level, (start, start + int(0.6 * FS)))
    if outcome == "border":
        if rng.random() < c.lookalike:                   # pressing on the rim before slipping off it
            press = rng.uniform(0.05, 0.15)
            rising = (t >= t0 - press) & (t < t0)
            x += np.where(rising, g * rng.uniform(20.0, 50.0) * np.sin(np.pi * np.clip((t - t0 + press) / press, 0, 1)
                                                                         ) ** 0.5, 0.0)
        _add(x, start, level * rng.uniform(1.0, 4.0) * rng.choice([-1.0, 1.0]) * (
            _ringing(300, rng.uniform(1500.0, 3000.0), rng.uniform(3e-4, 8e-4)) + 0.5 * np.exp(-np.arange(300) / 40.0)))
        _add(x, start + 300, g * rng.uniform(5.0, 15.0) * rng.normal(0, 1, int(0.05 * FS)))
    elif outcome != "miss":
        ramp = rng.uniform(0.12, 0.3)
        rise = g * rng.uniform(30.0, 60.0)
        pressing = (t >= t0) & (t < t0 + ramp)
        x += np.where(pressing, rise * np.sin(np.pi * np.clip((t - t0) / ramp, 0, 1)) ** 0.5, 0.0)
        at = int((t0 + ramp) * FS)
        if outcome == "success":
            _add(x, at, -level * np.exp(-np.arange(400) / 30.0) * (1 - np.exp(-np.arange(400) / 4.0)))
            _add(x, at, g * 30.0 * _ringing(300, rng.uniform(900.0, 1800.0), 8e-4))
            slide = int(rng.uniform(0.1, 0.25) * FS)
            _add(x, at + 400, g * rng.uniform(2.0, 6.0) * (1 + rng.normal(0, 1, slide)))
        else:
            hold = rng.uniform(0.05, 0.2)
            t1 = t0 + ramp + hold
            if rng.random() < c.lookalike:               # the cap tears slowly, without letting the needle in
                tear = int(rng.uniform(0.015, 0.04) * FS)
                depth = level * rng.uniform(0.3, 0.6)
                _add(x, int(t1 * FS), -depth * np.sin(np.pi * np.arange(2 * tear) / (2 * tear)))
            back = rng.uniform(0.12, 0.3)
            releasing = (t >= t1) & (t < t1 + back)
            x -= np.where(releasing, rise * rng.uniform(0.7, 1.1) * np.sin(np.pi * np.clip((t - t1) / back, 0, 1)
                                                                          ) ** 0.5, 0.0)
    return _saturate(x, setup).astype(np.float32)


def needle_trial(seed: int | np.random.Generator, outcome: str, setup: Setup = PANDA,
                 duration_s: float = 2.0, condition: Condition = ISOLATED) -> np.ndarray:
    """One needle insertion's piezoelectric signal (LSB); `outcome` in `NEEDLE_OUTCOMES`; a
    `condition` other than `ISOLATED` brings its setup and difficulties (amplitudes of all modes
    overlapping, knocks in every trial, drift, lookalike failures)."""
    if outcome not in NEEDLE_OUTCOMES:
        raise ValueError(f"needle outcome {outcome!r} is not one of {', '.join(NEEDLE_OUTCOMES)}")
    rng = _rng(seed)
    n = int(duration_s * FS)
    if not condition.legacy:
        return _needle_hard(rng, outcome, condition, n)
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
    """A slip-database test: the signal, its annotated onset (s) or None, what was done, the
    contact tip, and the true onset (the annotated one is off by the condition's `jitter_s`)."""

    piezo: np.ndarray
    onset: float | None
    kind: str
    tip: str = "steel-sphere"
    true_onset: float | None = None


SLIP_KINDS = ("still", "vibration", "motion", "slip")
_SLIP_ORDER = ("slip", "still", "slip", "vibration", "slip", "motion")


def slip_trial(seed: int | np.random.Generator, kind: str, setup: Setup = PANDA,
               duration_s: float = 1.2, condition: Condition = ISOLATED) -> SlipTrial:
    """One Carousel-like test (4.7): `still`, `vibration`, `motion` (no slip) or `slip`; a
    `condition` other than `ISOLATED` brings its setup, tips and difficulties."""
    if kind not in SLIP_KINDS:
        raise ValueError(f"slip trial kind {kind!r} is not one of {', '.join(SLIP_KINDS)}")
    rng = _rng(seed)
    n = int(duration_s * FS)
    if not condition.legacy:
        return _slip_hard(rng, kind, condition, n)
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
    return SlipTrial(x.astype(np.float32), float(onset), kind, true_onset=float(onset))


def _slip_hard(rng: np.random.Generator, kind: str, c: Condition, n: int) -> SlipTrial:
    c = _system(rng, c)
    setup = c.setup
    t = np.arange(n) / FS
    tip = TIPS[str(rng.choice(c.tips))]
    level = _log_uniform(rng, 4.0, 12.0) * tip.height * setup.gain     # a micro-slip's height
    x = background(rng, n, replace(setup, motor_lsb=0.3) if kind == "still" else setup, impacts=False,
                   tube=kind == "motion") + disturbances(rng, n, c, 10.0 * level)
    if kind == "vibration":            # a shaker anywhere from 50 Hz to 3 kHz, the slips' band included
        f = _log_uniform(rng, 50.0, 3000.0)
        wobble = 0.6 + 0.4 * np.sin(2 * np.pi * rng.uniform(0.5, 3) * t)
        x += rng.uniform(5.0, 30.0) * wobble * (np.sin(2 * np.pi * f * t) + 0.3 * np.sin(4 * np.pi * f * t))
        if rng.random() < c.lookalike:  # a burst of band noise: a valve's rattle, a fan's bearing
            start = int(rng.uniform(0.2, 0.7) * n)
            burst = np.zeros(n)
            burst[start:start + int(rng.uniform(0.05, 0.2) * FS)] = 1.0
            x += level * rng.uniform(1.0, 2.5) * burst * _band_noise(rng, n, *tip.ring_hz)
    elif kind == "motion":
        f = setup.motor_hz * rng.uniform(3.0, 12.0)                   # the gearbox whine, up to ~1.5 kHz
        x += rng.uniform(2.0, 10.0) * np.sin(2 * np.pi * f * t)
    if kind != "slip":
        return SlipTrial(_saturate(x, setup).astype(np.float32), None, kind, tip.name)
    onset = rng.uniform(0.3, 0.8) * n / FS
    at = int(onset * FS)
    speed = rng.uniform(0.1, 1.0)
    _add(x, at, setup.gain * tip.release * rng.uniform(10.0, 50.0) * rng.choice([-1.0, 1.0])
         * _ringing(100, rng.uniform(*tip.ring_hz), tip.decay_s))
    count = rng.poisson(tip.rate * (800.0 + 2500.0 * speed) * (n - at) / FS)
    where = rng.integers(at, n, count)
    heights = level * rng.uniform(0.4, 1.0, count) * (0.5 + speed) * rng.choice([-1.0, 1.0], count)
    bank = rng.integers(0, 8, count)
    for k, hz in enumerate(np.geomspace(*tip.ring_hz, 8) * rng.uniform(0.95, 1.05)):
        train = np.zeros(n)
        np.add.at(train, where[bank == k], heights[bank == k])
        x += np.convolve(train, _ringing(int(5 * tip.decay_s * FS), hz, tip.decay_s))[:n]
    # the Carousel's synchronisation (4.7: within 10 ms) sets the onset, not a person's button
    annotated = float(np.clip(onset + rng.normal(0.0, c.sync_s) if c.sync_s else onset, 0.05, n / FS - 0.05))
    return SlipTrial(_saturate(x, setup).astype(np.float32), annotated, kind, tip.name, float(onset))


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
            gap_s: float = 0.3, condition: Condition = ISOLATED) -> Recording:
    """An annotated recording of `trials` clamp closures, needle insertions or slip tests.

    Each trial is `free` (gap) then `operating` (the trial's signal); clamp and needle trials
    are followed by `success` or `failure` (for needles, `note` is the failure mode), as the
    Tactipatch UI annotates them, with outcomes in turn; slip tests (`slip_dataset`'s kinds in
    turn) carry a `slip` segment from the onset to the end of the test when they slip. A
    `condition` other than `ISOLATED` brings its setup and difficulties to every trial.
    """
    if task not in SESSION_TASKS:
        raise ValueError(f"session task {task!r} is not one of {', '.join(SESSION_TASKS)}")
    rng = _rng(seed)
    setup = setup if condition.legacy else condition.setup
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
            signal = clamp_trial(rng, ok, setup, condition=condition)
        elif task == "needle":
            mode = NEEDLE_OUTCOMES[i % len(NEEDLE_OUTCOMES)]
            signal = needle_trial(rng, mode, setup, condition=condition)
        else:
            test = slip_trial(rng, _SLIP_ORDER[i % len(_SLIP_ORDER)], setup, condition=condition)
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
                     info={"simulated": True, "setup": setup.name, "seed": seed, "task": task,
                           **({} if condition.legacy else {"condition": condition.name})})


# ---- datasets for training and benchmarks -----------------------------------------------------

def _conditions(setup: Setup, conditions: Sequence[Condition]) -> tuple[Condition, ...]:
    return tuple(conditions) if conditions else (ISOLATED if setup == PANDA else replace(ISOLATED, setup=setup),)


def clamp_dataset(seed: int, count: int, setup: Setup = PANDA,
                  conditions: Sequence[Condition] = ()) -> tuple[list[np.ndarray], np.ndarray]:
    """`count` clamp closures, half successes (label 0 = success, 1 = failure), from `seed`;
    with `conditions`, each success/failure pair in the next condition in turn."""
    rng = np.random.default_rng(seed)
    labels = np.arange(count) % 2
    chosen = _conditions(setup, conditions)
    return [clamp_trial(rng, label == 0, setup, condition=chosen[(i // 2) % len(chosen)])
            for i, label in enumerate(labels)], labels


def needle_dataset(seed: int, count: int, setup: Setup = PANDA,
                   conditions: Sequence[Condition] = ()) -> tuple[list[np.ndarray], np.ndarray]:
    """`count` needle insertions cycling through `NEEDLE_OUTCOMES` (labels index it), from `seed`;
    with `conditions`, each cycle of the four outcomes in the next condition in turn."""
    rng = np.random.default_rng(seed)
    labels = np.arange(count) % len(NEEDLE_OUTCOMES)
    chosen = _conditions(setup, conditions)
    return [needle_trial(rng, NEEDLE_OUTCOMES[label], setup, condition=chosen[(i // 4) % len(chosen)])
            for i, label in enumerate(labels)], labels


def slip_dataset(seed: int, count: int, setup: Setup = PANDA, conditions: Sequence[Condition] = ()) -> list[SlipTrial]:
    """`count` slip tests: half `slip`, the rest still, vibration and motion in turn, from `seed`;
    with `conditions`, each cycle of six tests in the next condition in turn."""
    rng = np.random.default_rng(seed)
    chosen = _conditions(setup, conditions)
    return [slip_trial(rng, _SLIP_ORDER[i % len(_SLIP_ORDER)], setup, condition=chosen[(i // 6) % len(chosen)])
            for i in range(count)]
