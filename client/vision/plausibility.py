"""Physical plausibility of an estimated pose from signed distance fields (D4.2 §5.1, fig. 5.2).

The target's surface samples are queried in the fields of its supports and neighbours, and
their samples in the target's field (a thin wall inside the target is deep in the target's
field, never deep in its own):

- **resting**: `support_gap_m`, how far the target would fall along gravity before touching a
  support (sphere tracing from its downward-facing samples), is at most `contact_tol`;
- **no interpenetration**: the deepest point of the target inside a support or a neighbour,
  or of theirs inside the target (`support_penetration_m`, `penetration_m`), is at most
  `penetration_tol`;
- **stable**: the centre of mass, projected along gravity, lies inside the convex hull of
  the contact points (`stability_margin_m` > 0); a canister balanced on its rim is not.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from .scene import Placed, Plane, Scene, Support
from .verdict import Verdict, json_evidence, tolerance_score

CHECK = "vision.plausibility"
VERSION = "1"
STABILITY_SCALE = 0.002  # m of margin for which the stability score moves from 0.5 to 0.73
MAX_FALL = 0.10          # m; a target higher than this above every support floats by "inf"
MARCH_STEPS = 64


def _support_sdf(supports: tuple[Support, ...], points: np.ndarray) -> np.ndarray:
    return np.min([s.sdf(points) for s in supports], axis=0)


def fall_distance(supports: tuple[Support, ...], points: np.ndarray, gravity: np.ndarray,
                  eps: float = 1e-4) -> float:
    """How far `points` (moved together along `gravity`) travel before one touches a support:
    sphere tracing, each ray stepping by the field's value, which never overshoots a surface.
    `inf` when none touches within `MAX_FALL`; after `MARCH_STEPS` steps without a touch, the
    distance travelled so far (a lower bound)."""
    t = np.zeros(len(points))
    active = np.ones(len(points), dtype=bool)
    for _ in range(MARCH_STEPS):
        d = _support_sdf(supports, points[active] + t[active, None] * gravity)
        hit = d < eps
        if hit.any():
            return float(t[active][hit].min())
        t[active] += d
        active &= t < MAX_FALL
        if not active.any():
            return float("inf")
    return float(t[active].min())


def _depth_inside(target: Placed, other: Support, field: np.ndarray) -> float:
    """How deep the target is in `other` (`field`: other's field at the target's samples), or
    `other` in the target."""
    depth = -float(field.min())
    if isinstance(other, Placed):
        depth = max(depth, -float(target.sdf(other.surface()).min()))
    return max(depth, 0.0)


def check_plausibility(scene: Scene, *, contact_tol: float = 0.003, penetration_tol: float = 0.002) -> Verdict:
    """The plausibility verdict of `scene.target`'s pose (see the module docstring)."""
    if not scene.supports:
        raise ValueError("plausibility needs at least one support (e.g. Plane.horizontal())")
    target = scene.target
    g = scene.gravity
    points = target.surface()
    fields = [s.sdf(points) for s in scene.supports]
    support = np.min(fields, axis=0)
    sinking = max(_depth_inside(target, s, f) for s, f in zip(scene.supports, fields))
    gap = 0.0
    if support.min() >= 1e-4:
        gap = fall_distance(scene.supports, points[target.normals() @ g > 0.05], g)
        if np.isfinite(gap):  # where it would touch, if it fell
            support = _support_sdf(scene.supports, points + gap * g)
    penetration = max((_depth_inside(target, n, n.sdf(points)) for n in scene.neighbours), default=0.0)
    contacts = points[support <= contact_tol]
    margin = stability_margin(target.center_of_mass(), contacts, g)
    scores = {
        "resting": tolerance_score(gap, contact_tol),
        "support_penetration": tolerance_score(sinking, penetration_tol),
        "penetration": tolerance_score(penetration, penetration_tol),
        "stability": float(1.0 / (1.0 + np.exp(-max(margin, -1.0) / STABILITY_SCALE))),
    }
    result = gap <= contact_tol and sinking <= penetration_tol and penetration <= penetration_tol and margin > 0
    metrics = {
        "support_gap_m": gap, "support_penetration_m": sinking, "penetration_m": penetration,
        "stability_margin_m": margin, "contact_tol_m": contact_tol, "penetration_tol_m": penetration_tol,
        **{f"{k}_score": v for k, v in scores.items()},
    }
    evidence = json_evidence("scene", {
        "target": {"model": target.model.version, "pose": target.pose},
        "neighbours": [{"model": n.model.version, "pose": n.pose} for n in scene.neighbours],
        "supports": [{"plane": s.name, "point": s.point, "normal": s.normal} if isinstance(s, Plane)
                     else {"model": s.model.version, "pose": s.pose} for s in scene.supports],
        "gravity": g,
    })
    return Verdict(CHECK, VERSION, bool(result), min(scores.values()), metrics, (evidence,))


def stability_margin(com: np.ndarray, contacts: np.ndarray, gravity: np.ndarray) -> float:
    """Signed distance (m) of the centre of mass, projected along unit `gravity`, to the
    boundary of the contact points' convex hull: positive inside, negative outside or when the
    contacts span no area (a line or a point of contact cannot hold an object up)."""
    a = np.cross(gravity, [1.0, 0.0, 0.0] if abs(gravity[0]) < 0.9 else [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    basis = np.stack([a, np.cross(gravity, a)], axis=1)
    if len(contacts) == 0:
        return -float("inf")
    c, flat = com @ basis, contacts @ basis
    try:
        hull = ConvexHull(flat)
    except (QhullError, ValueError):  # fewer than 3 points, or all on a line
        return -float(np.linalg.norm(flat - c, axis=1).min())
    return -float(np.max(hull.equations[:, :2] @ c + hull.equations[:, 2]))
