"""Silhouette, edge and depth agreement between the model rendered at the estimated pose and
the observation (D4.2 §5.1, figs. 5.1 and 5.3).

- **IoU** of the rendered and the observed mask (when a mask was observed), at least `iou_min`;
- **chamfer distance** (pixels) between the rendered contour and the observed edges, at most
  `chamfer_tol_px`: the mean of both directed distances when the edges are the object's own,
  else the mean distance from the rendered contour to the nearest observed edge;
- **depth agreement** (when depth was observed): of the pixels of the rendered silhouette with
  a reading, the fraction within `depth_inlier_m` of the rendered depth (10 mm, the outlier
  threshold of D4.2 Table 5.1) is at least `depth_inlier_min`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.spatial import cKDTree

from .edges import contour
from .observation import Observation
from .render import Box, Rendering, render_visible
from .scene import Placed
from .verdict import Verdict, json_evidence, mask_evidence, threshold_score, tolerance_score

CHECK = "vision.silhouette"
VERSION = "1"


def iou(a: np.ndarray, b: np.ndarray) -> float:
    """Intersection over union of two boolean masks (0 when both are empty)."""
    union = np.count_nonzero(a | b)
    return float(np.count_nonzero(a & b) / union) if union else 0.0


def chamfer(a: np.ndarray, tree_b: cKDTree) -> float:
    """Mean distance from the points `a` (N, 2) to their nearest point in `tree_b`."""
    return float(tree_b.query(a, k=1)[0].mean())


def _union(a: Box | None, b: Box | None) -> Box | None:
    if a is None or b is None:
        return a or b
    return min(a[0], b[0]), min(a[1], b[1]), max(a[2], b[2]), max(a[3], b[3])


def _grow(box: Box, by: int, shape: tuple[int, int]) -> Box:
    return max(box[0] - by, 0), max(box[1] - by, 0), min(box[2] + by, shape[1]), min(box[3] + by, shape[0])


def check_silhouette(target: Placed, observation: Observation, *, iou_min: float = 0.85,
                     chamfer_tol_px: float = 2.0, depth_inlier_m: float = 0.01,
                     depth_inlier_min: float = 0.8, occluders: Sequence[Placed] = (),
                     rendering: Rendering | None = None) -> Verdict:
    """The silhouette verdict of `target`'s pose against `observation` (module docstring).

    `occluders` are known objects (the tray's collar, a neighbour) that hide part of the
    target: the rendered silhouette loses what they cover, as the observed one does.
    `rendering` reuses a rendering of exactly this target, occluders and camera."""
    r = rendering if rendering is not None else render_visible(target, observation.camera, occluders)
    metrics: dict[str, float | int | bool | str] = {"rendered_pixels": int(np.count_nonzero(r.mask))}
    scores: dict[str, float] = {}
    arrays: dict[str, np.ndarray] = {"rendered_mask": r.mask}
    if r.box is None:  # nothing of the model in view: nothing agrees
        scores["visible"] = 0.0
    else:
        box = _grow(_union(r.box, observation.mask_box), 1, observation.camera.shape)
        x0, y0, x1, y1 = box
        rendered = r.mask[y0:y1, x0:x1]
        points = np.argwhere(contour(rendered))[:, ::-1].astype(float) + (x0, y0)
        to_observed = chamfer(points, observation.edge_tree)
        if observation.object_edges:
            distance = 0.5 * (to_observed + chamfer(observation.edge_points, cKDTree(points)))
        else:
            distance = to_observed
        metrics["chamfer_px"] = distance
        scores["chamfer"] = tolerance_score(distance, chamfer_tol_px)
        if observation.mask is not None:
            overlap = iou(rendered, observation.mask[y0:y1, x0:x1])
            metrics["iou"] = overlap
            scores["iou"] = threshold_score(overlap, iou_min)
        if observation.depth is not None:
            observed = observation.depth[y0:y1, x0:x1]
            has = rendered & np.isfinite(observed) & (observed > 0)
            error = np.abs(observed[has] - r.depth[y0:y1, x0:x1][has])
            fraction = float(np.mean(error <= depth_inlier_m)) if error.size else 0.0
            metrics["depth_inlier_fraction"] = fraction
            if fraction:
                metrics["depth_mean_inlier_error_m"] = float(error[error <= depth_inlier_m].mean())
            scores["depth"] = threshold_score(fraction, depth_inlier_min)
    if observation.mask is not None:
        arrays["observed_mask"] = observation.mask
    else:
        arrays["observed_edges"] = observation.edges
    metrics.update({f"{k}_score": v for k, v in scores.items()})
    metrics.update(iou_min=iou_min, chamfer_tol_px=chamfer_tol_px)
    score = min(scores.values())
    evidence = (mask_evidence("masks", arrays),
                json_evidence("pose", {"model": target.model.version, "pose": target.pose,
                                       "camera": {"K": observation.camera.matrix, "pose": observation.camera.pose,
                                                  "size": [observation.camera.width, observation.camera.height]}}))
    return Verdict(CHECK, VERSION, bool(score >= 0.5), score, metrics, evidence)
