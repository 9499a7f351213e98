"""Pose refinement from the estimate (D4.2 §5.1): optimise the pose so that the model explains
the observed mask and the physics, then judge the estimate by where the optimum lies.

A derivative-free optimiser (scipy's Powell) minimises, in a few hundred evaluations:

- **image**, with an observed mask (smooth in the pose, no rasterising): dense model samples
  are projected; those not hidden by known occluders must fall inside the mask (mean distance
  outside it, from a distance transform, bilinear), and every observed contour pixel must have
  a projected sample near it (KD-tree);
- **image**, with edges only (an RGB or depth image, e.g. of a transparent object; fig. 5.3):
  the mean distance from the contour of the model rendered at the pose (visible part) to the
  nearest observed edge, from a distance transform computed once;
- **physics** (when a `Scene` is given, in a second run from the image's optimum): the deepest
  interpenetration with the supports and neighbours (the repulsion of fig. 5.2) and a light
  pull along gravity, so that a pose the image leaves ambiguous along the viewing ray settles
  onto its support.

Verdict: the optimum is *converged* when the model rendered there passes the silhouette check
(and the plausibility check, with a scene). The estimate is confirmed when the optimum
converged within `max_translation` and `max_rotation_deg` of it. No converged optimum near the
estimate is itself evidence against it; a converged optimum far from it refutes it and offers
the refined pose instead.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import trimesh
from scipy import ndimage, optimize
from scipy.spatial import cKDTree

from .edges import contour
from .observation import Observation
from .plausibility import check_plausibility
from .poses import Pose, perturb, pose_error, transform
from .render import render
from .scene import Placed, Scene
from .silhouette import check_silhouette
from .verdict import Verdict, combine, json_evidence, tolerance_score

CHECK = "vision.refinement"
VERSION = "1"
STEP_T, STEP_R = 0.005, 0.05  # optimiser units: 5 mm and 0.05 rad
SAMPLES = 4000
PENETRATION_WEIGHT = 2.0      # loss per mm of interpenetration (the image terms are in pixels)
GRAVITY_WEIGHT = 0.05         # loss per mm of height along -gravity


@dataclass(frozen=True)
class Refinement:
    """The `verdict` on the estimate, the refined `pose`, and whether the optimum `converged`."""

    verdict: Verdict
    pose: Pose
    converged: bool


def _rotation_axes(target: Placed) -> np.ndarray:
    """World axes the optimiser rotates about: three, or the two perpendicular to a symmetry axis."""
    if target.model.symmetry_axis is None:
        return np.eye(3)
    axis = target.pose[:3, :3] @ np.asarray(target.model.symmetry_axis, dtype=float)
    axis /= np.linalg.norm(axis)
    a = np.cross(axis, [1.0, 0.0, 0.0] if abs(axis[0]) < 0.9 else [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    return np.stack([a, np.cross(axis, a)])


class _Loss:
    def __init__(self, target: Placed, observation: Observation, scene: Scene | None,
                 occluders: Sequence[Placed]) -> None:
        self.target, self.scene, self.camera = target, scene, observation.camera
        self.masked = observation.mask is not None
        h, w = self.camera.shape
        around = observation.mask_box if self.masked else render(target.model, target.pose, self.camera).box
        if around is None:
            raise ValueError("pose refinement needs the target in view: an observed mask, or the estimate in the image")
        x0, y0, x1, y1 = around
        gx, gy = (x1 - x0) // 2 + 8, (y1 - y0) // 2 + 8
        self.box = (max(x0 - gx, 0), max(y0 - gy, 0), min(x1 + gx, w), min(y1 + gy, h))
        bx0, by0, bx1, by1 = self.box
        self.crop = self.camera.crop(bx0, by0, bx1 - bx0, by1 - by0)
        if self.masked:
            mask = observation.mask[by0:by1, bx0:bx1]
            self.outside = ndimage.distance_transform_edt(~mask)
            self.contour = np.argwhere(contour(mask))[:, ::-1].astype(float) + (bx0, by0)
        else:  # distance to the nearest observed edge
            self.outside = ndimage.distance_transform_edt(~observation.edges[by0:by1, bx0:bx1])
        self.occluder_depth = np.full(self.outside.shape, np.inf)
        for other in occluders:
            np.minimum(self.occluder_depth, render(other.model, other.pose, self.crop).depth, out=self.occluder_depth)
        samples, _ = trimesh.sample.sample_surface(target.model.mesh, SAMPLES, seed=1)
        self.samples = np.vstack([target.model.mesh.vertices, samples])
        self.physics_points = target.model.surface[::3]
        others = (*scene.supports, *scene.neighbours) if scene else ()
        self.others = [(o, o.surface()[::3] if isinstance(o, Placed) else None) for o in others]
        self.axes = _rotation_axes(target)
        self.up = -scene.gravity if scene else None

    def pose(self, x: np.ndarray) -> Pose:
        return perturb(self.target.pose, x[:3] * STEP_T, (x[3:] * STEP_R) @ self.axes)

    def _mask_term(self, pose: Pose) -> float:
        uv, z = self.camera.project(transform(pose, self.samples))
        bx0, by0, _, _ = self.box
        col, row = uv[:, 0] - bx0, uv[:, 1] - by0
        h, w = self.outside.shape
        inside = (z > 0) & (col >= 0) & (col <= w - 1) & (row >= 0) & (row <= h - 1)
        hidden = np.zeros(len(z), dtype=bool)
        ri, ci = np.round(row[inside]).astype(int), np.round(col[inside]).astype(int)
        hidden[np.flatnonzero(inside)] = self.occluder_depth[ri, ci] < z[inside] - 1e-3
        seen = inside & ~hidden
        if np.count_nonzero(seen) < 10:
            return 1e3
        outside = ndimage.map_coordinates(self.outside, [row[seen], col[seen]], order=1).mean()
        # samples off the crop are outside the mask by at least the crop margin
        off = np.count_nonzero(~inside & (z > 0)) / max(len(z), 1) * 50.0
        cover = cKDTree(uv[seen]).query(self.contour, k=1)[0].mean()
        return float(0.5 * (outside + cover) + off)

    def _edge_term(self, pose: Pose) -> float:
        depth = render(self.target.model, pose, self.crop).depth
        rim = contour(depth < self.occluder_depth)
        if np.count_nonzero(rim) < 10:
            return 1e3
        return float(self.outside[rim].mean())

    def __call__(self, x: np.ndarray, physics: bool = True) -> float:
        pose = self.pose(x)
        loss = self._mask_term(pose) if self.masked else self._edge_term(pose)
        if physics and self.scene is not None:
            placed = self.target.moved(pose)
            points = transform(pose, self.physics_points)
            depth = 0.0
            for other, their_points in self.others:
                depth = max(depth, -float(other.sdf(points).min()))
                if their_points is not None:
                    depth = max(depth, -float(placed.sdf(their_points).min()))
            height = float(placed.center_of_mass() @ self.up)
            loss += PENETRATION_WEIGHT * 1e3 * depth + GRAVITY_WEIGHT * 1e3 * height
        return float(loss)


def refine_pose(target: Placed, observation: Observation, scene: Scene | None = None, *,
                occluders: Sequence[Placed] = (), max_translation: float = 0.003,
                max_rotation_deg: float = 3.0, max_evaluations: int = 600, iou_min: float = 0.85,
                chamfer_tol_px: float = 2.0) -> Refinement:
    """Refine `target.pose` against `observation` (and `scene`'s physics, when given); see the
    module docstring. `scene.target` is ignored: `target` is the estimate."""
    loss = _Loss(target, observation, scene, occluders)
    x0 = np.zeros(3 + len(loss.axes))
    start = loss(x0)
    options = {"xtol": 1e-2, "ftol": 1e-3, "maxfev": max_evaluations // 2}
    # The image alone first: starting inside a neighbour, the repulsion would push the pose over
    # it (onto the collar) rather than back to where the image says it is.
    first = optimize.minimize(lambda x: loss(x, physics=False), x0, method="Powell", options=options)
    result = optimize.minimize(loss, first.x, method="Powell", options=options) if scene is not None else first
    refined = loss.pose(result.x)
    placed = target.moved(refined)
    checks = [check_silhouette(placed, observation, iou_min=iou_min, chamfer_tol_px=chamfer_tol_px,
                               occluders=occluders)]
    if scene is not None:
        checks.append(check_plausibility(Scene(placed, scene.supports, scene.neighbours, scene.gravity)))
    at_optimum = combine("vision.refined", VERSION, checks)
    converged = bool(at_optimum.result)
    moved, turned = pose_error(target.pose, refined, target.model.symmetry_axis)
    scores = {"converged": at_optimum.score,
              "translation": tolerance_score(moved, max_translation),
              "rotation": tolerance_score(turned, max_rotation_deg)}
    ok = converged and moved <= max_translation and turned <= max_rotation_deg
    metrics = {
        "converged": converged, "correction_m": moved, "correction_deg": turned,
        "loss_initial": start, "loss_final": float(result.fun), "evaluations": int(first.nfev + (result.nfev if result is not first else 0)),
        "max_translation_m": max_translation, "max_rotation_deg": max_rotation_deg,
        **{f"{k}_score": v for k, v in scores.items()},
        **{f"optimum.{k}": v for k, v in at_optimum.metrics.items() if not k.endswith(".version")},
    }
    evidence = (json_evidence("refinement", {"model": target.model.version, "estimate": target.pose,
                                              "refined": refined}), *at_optimum.evidence[:1])
    score = min(scores.values())
    return Refinement(Verdict(CHECK, VERSION, bool(ok), score, metrics, evidence), refined, converged)
