"""Things in the world the checks reason about: placed models and supporting planes."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from .models import ObjectModel
from .poses import Pose, as_pose, inverse, transform


@dataclass(frozen=True)
class Placed:
    """`model` at `pose` in the world (an estimate, or known equipment)."""

    model: ObjectModel
    pose: Pose

    def __post_init__(self) -> None:
        object.__setattr__(self, "pose", as_pose(self.pose))

    @property
    def name(self) -> str:
        return self.model.name

    def sdf(self, points: np.ndarray) -> np.ndarray:
        """Signed distance of world points to the placed model (negative inside)."""
        return self.model.sdf(transform(inverse(self.pose), points))

    def surface(self) -> np.ndarray:
        """The model's surface samples in the world."""
        return transform(self.pose, self.model.surface)

    def normals(self) -> np.ndarray:
        """The outward normals of `surface()`, in the world."""
        return self.model.normals @ self.pose[:3, :3].T

    def center_of_mass(self) -> np.ndarray:
        return transform(self.pose, self.model.center_of_mass[None])[0]

    def moved(self, pose: Pose) -> Placed:
        return Placed(self.model, pose)


@dataclass(frozen=True)
class Plane:
    """The half-space below `point` along `normal` (unit, pointing out of the support), e.g. the table."""

    point: np.ndarray
    normal: np.ndarray
    name: str = "plane"

    def __post_init__(self) -> None:
        n = np.asarray(self.normal, dtype=float)
        length = float(np.linalg.norm(n))
        if not np.isfinite(length) or length == 0:
            raise ValueError("a plane needs a non-zero normal")
        object.__setattr__(self, "normal", n / length)
        object.__setattr__(self, "point", np.asarray(self.point, dtype=float))

    @classmethod
    def horizontal(cls, height: float = 0.0, name: str = "table") -> Plane:
        return cls(np.array([0.0, 0.0, height]), np.array([0.0, 0.0, 1.0]), name)

    @classmethod
    def fit(cls, points: np.ndarray, up: Sequence[float] = (0.0, 0.0, 1.0), name: str = "plane") -> Plane:
        """The least-squares plane through `points` (N ≥ 3, e.g. table pixels of a depth image
        back-projected), its normal oriented towards `up`."""
        pts = np.asarray(points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 3:
            raise ValueError("fitting a plane needs at least 3 points of shape (N, 3)")
        centre = pts.mean(axis=0)
        normal = np.linalg.svd(pts - centre, full_matrices=False)[2][-1]
        return cls(centre, normal if normal @ np.asarray(up, float) >= 0 else -normal, name)

    def sdf(self, points: np.ndarray) -> np.ndarray:
        return (points - self.point) @ self.normal


Support = Plane | Placed


@dataclass(frozen=True)
class Scene:
    """A verification scene: the `target` whose pose is checked, what `supports` it, its
    `neighbours`, and the `gravity` direction in the world (made a unit vector)."""

    target: Placed
    supports: tuple[Support, ...]
    neighbours: tuple[Placed, ...] = ()
    gravity: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, -1.0]))

    def __post_init__(self) -> None:
        object.__setattr__(self, "supports", tuple(self.supports))
        object.__setattr__(self, "neighbours", tuple(self.neighbours))
        g = np.asarray(self.gravity, dtype=float)
        length = float(np.linalg.norm(g)) if g.shape == (3,) else 0.0
        if not np.isfinite(length) or length == 0:
            raise ValueError(f"gravity must be a non-zero 3-vector, not {self.gravity!r}")
        object.__setattr__(self, "gravity", g / length)
