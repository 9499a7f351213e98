"""The verification of a placement step: Table 3.1 step 3.1, the canister seated in the drain
tray (and any "object seated in / stored at" step): plausibility, silhouette and relative pose
at once."""

from __future__ import annotations

from collections.abc import Sequence

from .observation import Observation
from .plausibility import check_plausibility
from .poses import Pose
from .relative import check_relative_pose
from .scene import Placed, Scene
from .silhouette import check_silhouette
from .verdict import Verdict, combine

CHECK = "vision.placement"
VERSION = "1"


def check_placement(scene: Scene, reference: Placed, expected: Pose | str, observation: Observation, *,
                    occluders: Sequence[Placed] = (), translation_tol: float = 0.003,
                    rotation_tol_deg: float = 3.0, iou_min: float = 0.85, chamfer_tol_px: float = 2.0,
                    contact_tol: float = 0.003, penetration_tol: float = 0.002) -> Verdict:
    """Is `scene.target` at `expected` relative to `reference` (a frame name of its model, or
    a pose in its frame), physically plausible there, and what the camera sees? One verdict,
    true when all three checks are, scored by the weakest."""
    checks = [
        check_plausibility(scene, contact_tol=contact_tol, penetration_tol=penetration_tol),
        check_silhouette(scene.target, observation, iou_min=iou_min, chamfer_tol_px=chamfer_tol_px,
                         occluders=occluders),
        check_relative_pose(scene.target, reference, expected, translation_tol=translation_tol,
                            rotation_tol_deg=rotation_tol_deg),
    ]
    return combine(CHECK, VERSION, checks)
