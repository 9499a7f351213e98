"""Seeded synthetic scenes for tests and the bench: canisters seated in a drain tray on a table.

Not real data: the observations are renderings of the true poses with a wobbly mask boundary
(±1–2 px) and Gaussian depth noise, and the estimates are the true poses with controlled
errors. Figures on these scenes show that the checks discriminate, not how a given
perception module behaves on real images.

`Kind` of estimate error: `correct` (≤ 1 mm, ≤ 1°: within every tolerance), `translation`
(8–20 mm sideways), `rotation` (8–25° tilt), `floating` (6–20 mm up), `sunk` (4–10 mm into
the tray: interpenetration with the support), `neighbour` (pushed 6-12 mm into the second
canister's place), `along_ray` (15–30 mm along the viewing ray: the silhouette hardly changes,
physics does).

Three ways the scenes come nearer real data (issue 19):

- **near the tolerance**: `magnitude=` sets a `translation`, `rotation`, `floating` or `sunk`
  error exactly (metres or degrees) instead of drawing it from the kind's range, so errors
  from a quarter of the 3 mm / 3° tolerance to three times it are sampled
  (`bench/vision.py` reports accuracy against error size);
- **model mismatch**: `mismatch=Mismatch(...)` renders the observation from a *real part*
  that differs from the model the checks use (radius and height scaled, the top tapered, a
  rounded bottom edge), as a moulded canister differs from its CAD model;
- **transparent objects**: `transparent_image(...)` is what a camera sees of a clear
  canister: a textured background, refracted (shifted and magnified) inside the silhouette,
  a rim of weak contrast, no usable mask (D4.2 fig. 5.3).

Still synthetic: a figure on these scenes says how the checks behave under these departures,
not how they fare on camera images.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import trimesh
from scipy import ndimage
from scipy.spatial.transform import Rotation

from . import models
from .camera import Camera
from .edges import contour
from .observation import Observation
from .poses import Pose, make_pose, perturb
from .render import render, render_visible
from .scene import Placed, Plane, Scene

Kind = Literal["correct", "translation", "rotation", "floating", "sunk", "neighbour", "along_ray"]
KINDS: tuple[Kind, ...] = ("correct", "translation", "rotation", "floating", "sunk", "neighbour", "along_ray")

SIZED: tuple[Kind, ...] = ("translation", "rotation", "floating", "sunk")

CANISTER_RADIUS, CANISTER_HEIGHT = 0.025, 0.08
PLATE = (0.22, 0.11, 0.012)
COLLAR_INNER, COLLAR_WALL, COLLAR_HEIGHT, COLLAR_SEGMENTS = 0.0265, 0.004, 0.015, 12
SEAT_X = 0.05  # the two seats at x = ±SEAT_X in the tray frame


def canister() -> models.ObjectModel:
    return models.cylinder("canister", CANISTER_RADIUS, CANISTER_HEIGHT)


def drain_tray() -> models.ObjectModel:
    """A plate with two collars; frames `seat_1`, `seat_2`: a seated canister's pose in the tray."""
    top = PLATE[2] / 2
    plate = models.box("plate", PLATE)
    r = COLLAR_INNER + COLLAR_WALL / 2
    length = 2 * np.pi * r / COLLAR_SEGMENTS * 1.08
    wall = models.box("collar_wall", (COLLAR_WALL, length, COLLAR_HEIGHT))
    parts: list[tuple[models.ObjectModel, Pose]] = [(plate, np.eye(4))]
    frames = {}
    for i, sx in enumerate((-SEAT_X, SEAT_X), start=1):
        frames[f"seat_{i}"] = make_pose((sx, 0.0, top + CANISTER_HEIGHT / 2))
        for k in range(COLLAR_SEGMENTS):
            a = 2 * np.pi * k / COLLAR_SEGMENTS
            parts.append((wall, make_pose((sx + r * np.cos(a), r * np.sin(a), top + COLLAR_HEIGHT / 2),
                                          Rotation.from_rotvec([0, 0, a]))))
    return models.compound("drain_tray", parts, frames)


@dataclass(frozen=True)
class Mismatch:
    """How the real part differs from the model: `radius` and `height` scale factors, `taper`
    (the top's radius is `1 - taper` times the bottom's), `fillet` (m: the bottom edge rounded
    off over this height and depth)."""

    radius: float = 1.0
    height: float = 1.0
    taper: float = 0.0
    fillet: float = 0.0


def real_canister(mismatch: Mismatch, sections: int = 48) -> models.ObjectModel:
    """The canister as made: the model's cylinder reshaped by `mismatch` (same frame: centred)."""
    if not (mismatch.radius > 0 and mismatch.height > 0 and 0 <= mismatch.taper < 1 and mismatch.fillet >= 0):
        raise ValueError(f"not a possible part: {mismatch}")
    r, h = CANISTER_RADIUS * mismatch.radius, CANISTER_HEIGHT * mismatch.height
    # a lathe profile (radius, z) from the bottom centre to the top centre
    bottom = -h / 2
    f = min(mismatch.fillet, r / 2, h / 4)
    profile = [(0.0, bottom)]
    if f > 0:
        profile += [(r - f + f * np.sin(a), bottom + f - f * np.cos(a)) for a in np.linspace(0, np.pi / 2, 5)]
    else:
        profile.append((r, bottom))
    profile += [(r * (1 - mismatch.taper), h / 2), (0.0, h / 2)]
    mesh = trimesh.creation.revolve(np.array(profile), sections=sections)
    return models.ObjectModel("canister-as-made", mesh, lambda p: np.full(len(p), np.inf))


@dataclass(frozen=True)
class SyntheticScene:
    """`truth`: the scene with the true target pose; `estimate`: the pose under test (of `kind`);
    `observation`: the camera's view of the truth; `occluders`: what can hide the target."""

    truth: Scene
    estimate: Pose
    kind: Kind
    observation: Observation
    occluders: tuple[Placed, ...]
    tray: Placed

    def scene(self, pose: Pose | None = None) -> Scene:
        """The scene with the target at `pose` (the estimate by default)."""
        t = self.truth
        return Scene(t.target.moved(self.estimate if pose is None else pose), t.supports, t.neighbours, t.gravity)


def _random_axis(rng: np.random.Generator, horizontal: bool = False) -> np.ndarray:
    v = rng.normal(size=3)
    if horizontal:
        v[2] = 0.0
    return v / np.linalg.norm(v)


def estimate_of(true_pose: Pose, kind: Kind, rng: np.random.Generator, camera: Camera,
                neighbour: Pose | None = None, magnitude: float | None = None) -> Pose:
    """The true pose with an error of `kind` (module docstring); `magnitude` (metres, or degrees
    for `rotation`) fixes its size for `translation`, `rotation`, `floating` and `sunk`."""
    if magnitude is not None:
        if kind not in SIZED or not (np.isfinite(magnitude) and magnitude >= 0):
            raise ValueError(f"a magnitude is a size >= 0 of a {', '.join(SIZED)} error, not {magnitude!r} of {kind!r}")
        if kind == "translation":
            return perturb(true_pose, _random_axis(rng, True) * magnitude)
        if kind == "rotation":
            return perturb(true_pose, rotvec=_random_axis(rng, True) * np.radians(magnitude))
        return perturb(true_pose, (0.0, 0.0, magnitude if kind == "floating" else -magnitude))
    if kind == "correct":
        return perturb(true_pose, rng.normal(0.0, 0.0004, 3), _random_axis(rng, True) * np.radians(rng.uniform(0, 1))
                       + np.array([0, 0, rng.uniform(-np.pi, np.pi)]))
    if kind == "translation":
        return perturb(true_pose, _random_axis(rng, True) * rng.uniform(0.008, 0.020))
    if kind == "rotation":
        return perturb(true_pose, rotvec=_random_axis(rng, True) * np.radians(rng.uniform(8, 25)))
    if kind == "floating":
        return perturb(true_pose, (0.0, 0.0, rng.uniform(0.006, 0.020)))
    if kind == "sunk":
        return perturb(true_pose, (0.0, 0.0, -rng.uniform(0.004, 0.010)))
    if kind == "neighbour":
        if neighbour is None:
            raise ValueError("a 'neighbour' error needs the neighbour's pose")
        toward = neighbour[:3, 3] - true_pose[:3, 3]
        gap = np.linalg.norm(toward) - 2 * CANISTER_RADIUS
        return perturb(true_pose, toward / np.linalg.norm(toward) * (gap + rng.uniform(0.006, 0.012)))
    if kind == "along_ray":
        ray = true_pose[:3, 3] - camera.pose[:3, 3]
        return perturb(true_pose, ray / np.linalg.norm(ray) * rng.choice([-1, 1]) * rng.uniform(0.015, 0.030))
    raise ValueError(f"unknown kind of estimate error {kind!r}; one of {KINDS}")


def noisy_mask(mask: np.ndarray, rng: np.random.Generator, amplitude: float = 0.25) -> np.ndarray:
    """`mask` with a wobbly boundary (±1–2 px): in a band around the boundary, the smoothed
    mask plus low-frequency noise, thresholded; the rest unchanged."""
    blurred = ndimage.gaussian_filter(mask.astype(float), 1.5)
    band = (blurred > 0.02) & (blurred < 0.98)
    noise = ndimage.gaussian_filter(rng.normal(size=mask.shape), 3.0)
    noise *= amplitude / (noise.std() + 1e-12)
    out = mask.copy()
    out[band] = blurred[band] + noise[band] > 0.5
    return out


def make_scene(seed: int, kind: Kind = "correct", *, width: int = 640, height: int = 480,
               with_depth: bool = False, seated: bool = True, magnitude: float | None = None,
               mismatch: Mismatch | None = None) -> SyntheticScene:
    """A seeded scene: the tray on the table at a random place and yaw, the target canister in
    seat 1 (or, with `seated=False`, resting on the table beside the tray), a second canister in
    seat 2, a camera 0.4–0.55 m away looking down at 35–60°, and the estimate of `kind`
    (of exactly `magnitude`, when given). With `mismatch`, the observation is of the real part
    (`real_canister`), standing on the same ground, while the truth and the checks keep the model."""
    rng = np.random.default_rng(seed)
    tray_model, can = drain_tray(), canister()
    tray_pose = make_pose((rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05), PLATE[2] / 2),
                          Rotation.from_rotvec([0, 0, rng.uniform(-np.pi, np.pi)]))
    tray = Placed(tray_model, tray_pose)
    seat_1, seat_2 = tray_pose @ tray_model.frame("seat_1"), tray_pose @ tray_model.frame("seat_2")
    spin = Rotation.from_rotvec([0, 0, rng.uniform(-np.pi, np.pi)]).as_matrix()
    true_pose = seat_1.copy()
    if not seated:  # beside the tray, on the table
        true_pose = tray_pose @ make_pose((-SEAT_X, -(PLATE[1] / 2 + CANISTER_RADIUS + 0.01),
                                           CANISTER_HEIGHT / 2 - PLATE[2] / 2))
    true_pose[:3, :3] = true_pose[:3, :3] @ spin
    other = Placed(can, seat_2)
    distance, elevation, azimuth = rng.uniform(0.40, 0.55), np.radians(rng.uniform(35, 60)), rng.uniform(-np.pi, np.pi)
    centre = true_pose[:3, 3]
    eye = centre + distance * np.array([np.cos(elevation) * np.cos(azimuth), np.cos(elevation) * np.sin(azimuth),
                                        np.sin(elevation)])
    camera = Camera.look_at(eye, centre + rng.normal(0, 0.01, 3), fx=rng.uniform(560, 620),
                            width=width, height=height)
    target = Placed(can, true_pose)
    occluders = (tray, other)
    seen = target
    if mismatch is not None:  # the real part, its bottom where the model's is
        drop = (CANISTER_HEIGHT - CANISTER_HEIGHT * mismatch.height) / 2
        seen = Placed(real_canister(mismatch), perturb(true_pose, true_pose[:3, :3] @ (0.0, 0.0, -drop)))
    visible = render_visible(seen, camera, occluders)
    depth = None
    if with_depth:
        depth = np.where(visible.mask, visible.depth + rng.normal(0, 0.0015, visible.mask.shape), 0.0)
    observation = Observation.from_mask(camera, noisy_mask(visible.mask, rng), depth)
    truth = Scene(target, (Plane.horizontal(0.0), tray), (other,))
    estimate = estimate_of(true_pose, kind, rng, camera, neighbour=seat_2, magnitude=magnitude)
    return SyntheticScene(truth, estimate, kind, observation, occluders, tray)


def transparent_image(scene: SyntheticScene, seed: int = 0, *, refraction: float = 0.35, rim: float = 0.15,
                      texture: float = 0.5, noise: float = 0.02) -> np.ndarray:
    """A grey image (0..1) of the target as a clear object in front of a textured background
    (see the module docstring): inside the visible silhouette the background is seen through
    the object, magnified by `1 + refraction` about the silhouette's vertical axis; its outline
    is a dark rim of contrast `rim`; the texture's contrast is `texture`; Gaussian `noise`.
    The tray and the neighbour are opaque mid-grey, seen through the target where they are
    behind it. No mask: a detector finds none on a transparent object."""
    rng = np.random.default_rng(seed)
    camera = scene.observation.camera
    h, w = camera.shape
    background = ndimage.gaussian_filter(rng.normal(size=(h, w)), 4.0)
    background = 0.5 + texture * 0.5 * background / (np.abs(background).max() + 1e-12)
    for other in scene.occluders:  # the tray and the neighbour, behind or in front of the target
        background[render(other.model, other.pose, camera).mask] = 0.45
    visible = render_visible(scene.truth.target, camera, scene.occluders).mask
    image = background.copy()
    if visible.any():
        rows, cols = np.nonzero(visible)
        axis = cols.mean()
        src = np.clip(np.round(axis + (cols - axis) / (1.0 + refraction)).astype(int), 0, w - 1)
        image[rows, cols] = background[rows, src]  # the background seen through, magnified
        image[contour(visible) | contour(ndimage.binary_erosion(visible))] -= rim
    return np.clip(image + rng.normal(0.0, noise, image.shape), 0.0, 1.0)
