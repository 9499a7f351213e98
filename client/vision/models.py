"""Object models: a triangle mesh for rendering and a signed distance field for physics.

Build them from primitive shapes (`box`, `cylinder`, `sphere`), from a mesh file or
`trimesh.Trimesh` (`from_mesh`, `load`), or as a rigid union of other models (`compound`),
e.g. a drain tray made of a plate and the collars that seat the canisters.

Conventions: metres; the object frame is the primitive's centre (trimesh's convention);
`sdf(points)` takes points in the object frame and is negative inside, zero on the surface,
positive outside. Primitives have exact analytic fields; a mesh's field is sampled once on a
voxel grid with trimesh (which needs a watertight mesh) and interpolated trilinearly, so its
accuracy is a fraction of the grid step inside the grid (the mesh's bounds plus 10 %). A compound's field is the minimum of its parts'
(exact outside, a bound inside).
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh
from scipy import ndimage

from .poses import Pose, inverse, transform

SDF = Callable[[np.ndarray], np.ndarray]
SURFACE_SAMPLES = 1500


@dataclass(frozen=True, eq=False)
class ObjectModel:
    """A rigid object: `mesh` and `sdf` in its own frame, `surface` sample points of it
    (vertices plus a seeded uniform sample) with their outward `normals`, an optional `symmetry_axis` (rotations about it
    are invisible, e.g. a cylinder's z) and named `frames` (e.g. the tray's seat poses)."""

    name: str
    mesh: trimesh.Trimesh
    sdf: SDF
    symmetry_axis: tuple[float, float, float] | None = None
    frames: dict[str, Pose] = field(default_factory=dict)
    surface: np.ndarray = field(init=False)
    normals: np.ndarray = field(init=False)
    center_of_mass: np.ndarray = field(init=False)
    digest: str = field(init=False)

    def __post_init__(self) -> None:
        sample, faces = trimesh.sample.sample_surface(self.mesh, SURFACE_SAMPLES, seed=0)
        object.__setattr__(self, "surface", np.vstack([self.mesh.vertices, sample]).astype(float))
        object.__setattr__(self, "normals", np.vstack([self.mesh.vertex_normals, self.mesh.face_normals[faces]]))
        com = self.mesh.center_mass if self.mesh.is_watertight else self.mesh.centroid
        object.__setattr__(self, "center_of_mass", np.asarray(com, dtype=float))
        h = hashlib.sha256(np.ascontiguousarray(self.mesh.vertices, dtype="<f8").tobytes())
        h.update(np.ascontiguousarray(self.mesh.faces, dtype="<i8").tobytes())
        object.__setattr__(self, "digest", h.hexdigest()[:16])

    @property
    def version(self) -> str:
        """`name@digest`: which geometry a verdict was computed with."""
        return f"{self.name}@{self.digest}"

    def frame(self, name: str) -> Pose:
        try:
            return self.frames[name]
        except KeyError:
            raise KeyError(f"model {self.name!r} has no frame {name!r} (it has {sorted(self.frames)})") from None


def _positive(name: str, **values: float) -> None:
    for key, value in values.items():
        if not (np.isfinite(value) and value > 0):
            raise ValueError(f"{name}: {key} must be a positive length in metres, not {value!r}")


def box(name: str, extents: Sequence[float], frames: dict[str, Pose] | None = None) -> ObjectModel:
    """A box with side lengths `extents` (x, y, z), centred on its frame."""
    ext = np.asarray(extents, dtype=float)
    _positive(name, x=ext[0], y=ext[1], z=ext[2])
    half = ext / 2

    def sdf(p: np.ndarray) -> np.ndarray:
        q = np.abs(p) - half
        out = np.maximum(q, 0.0)
        return np.sqrt(np.einsum("ij,ij->i", out, out)) + np.minimum(q.max(axis=1), 0.0)

    return ObjectModel(name, trimesh.creation.box(extents=ext), sdf, frames=dict(frames or {}))


def cylinder(name: str, radius: float, height: float, sections: int = 48,
             frames: dict[str, Pose] | None = None) -> ObjectModel:
    """A cylinder of `radius` and `height` along its z axis, centred on its frame."""
    _positive(name, radius=radius, height=height)

    def sdf(p: np.ndarray) -> np.ndarray:
        d = np.stack([np.hypot(p[:, 0], p[:, 1]) - radius, np.abs(p[:, 2]) - height / 2], axis=1)
        return np.minimum(d.max(axis=1), 0.0) + np.linalg.norm(np.maximum(d, 0.0), axis=1)

    mesh = trimesh.creation.cylinder(radius=radius, height=height, sections=sections)
    return ObjectModel(name, mesh, sdf, symmetry_axis=(0.0, 0.0, 1.0), frames=dict(frames or {}))


def sphere(name: str, radius: float) -> ObjectModel:
    """A sphere of `radius` centred on its frame."""
    _positive(name, radius=radius)
    return ObjectModel(name, trimesh.creation.icosphere(subdivisions=3, radius=radius),
                       lambda p: np.linalg.norm(p, axis=1) - radius)


def _grid_sdf(mesh: trimesh.Trimesh, resolution: int) -> SDF:
    lo, hi = mesh.bounds
    pad = 0.1 * float(np.max(hi - lo))
    lo, hi = lo - pad, hi + pad
    step = float(np.max(hi - lo)) / (resolution - 1)
    shape = np.ceil((hi - lo) / step).astype(int) + 1
    axes = [lo[i] + step * np.arange(shape[i]) for i in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    values = -trimesh.proximity.signed_distance(mesh, grid).reshape(shape)  # trimesh: positive inside
    top = lo + step * (shape - 1)

    def sdf(p: np.ndarray) -> np.ndarray:
        clamped = np.clip(p, lo, top)
        inside = ndimage.map_coordinates(values, ((clamped - lo) / step).T, order=1, mode="nearest")
        return inside + np.linalg.norm(p - clamped, axis=1)  # beyond the grid: an upper bound

    return sdf


def from_mesh(name: str, mesh: trimesh.Trimesh, *, sdf_resolution: int = 32,
              symmetry_axis: tuple[float, float, float] | None = None,
              frames: dict[str, Pose] | None = None) -> ObjectModel:
    """A model of a watertight triangle mesh (metres, in the object frame)."""
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ValueError(f"{name}: a model needs a triangle mesh with faces")
    if not mesh.is_watertight:
        raise ValueError(f"{name}: the mesh is not watertight, so it has no inside; repair it first "
                         "(e.g. trimesh.repair.fill_holes)")
    return ObjectModel(name, mesh, _grid_sdf(mesh, sdf_resolution), symmetry_axis, dict(frames or {}))


def load(name: str, path: str | Path, *, scale: float = 1.0, sdf_resolution: int = 32,
         symmetry_axis: tuple[float, float, float] | None = None,
         frames: dict[str, Pose] | None = None) -> ObjectModel:
    """A model from a mesh file trimesh reads (STL, OBJ, PLY, GLB, ...); `scale` to metres
    (0.001 for a CAD file in millimetres)."""
    try:
        mesh = trimesh.load(Path(path), force="mesh")
    except (OSError, ValueError) as exc:
        raise ValueError(f"{name}: cannot read a mesh from {path}: {exc}") from exc
    if scale != 1.0:
        mesh.apply_scale(scale)
    return from_mesh(name, mesh, sdf_resolution=sdf_resolution, symmetry_axis=symmetry_axis, frames=frames)


def compound(name: str, parts: Sequence[tuple[ObjectModel, Pose]],
             frames: dict[str, Pose] | None = None) -> ObjectModel:
    """The rigid union of `parts`, each (model, its pose in the compound's frame)."""
    if not parts:
        raise ValueError(f"{name}: a compound needs at least one part")
    placed = [(model, inverse(pose)) for model, pose in parts]

    def sdf(p: np.ndarray) -> np.ndarray:
        return np.min([model.sdf(transform(inv, p)) for model, inv in placed], axis=0)

    mesh = trimesh.util.concatenate([model.mesh.copy().apply_transform(pose) for model, pose in parts])
    return ObjectModel(name, mesh, sdf, frames=dict(frames or {}))
