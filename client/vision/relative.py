"""Relative-pose checks of D4.2 Table 3.1: is an object where it should be relative to another?

Step 3.1 (Fit Canister To Drain, "check relative pose"): the canister seated in a seat of the
drain tray; step 11 (Finish, "in storage location"): an item in its storage place. Both are
`check_relative_pose(obj, reference, expected)`: the pose of `obj` in `reference`'s frame is
compared with `expected` (e.g. the tray model's `seat_1` frame); for a symmetric object
(`symmetry_axis`) only the tilt of its axis counts, not the spin about it.
"""

from __future__ import annotations

from .poses import Pose, inverse, pose_error
from .scene import Placed
from .verdict import Verdict, json_evidence, tolerance_score

CHECK = "vision.relative_pose"
VERSION = "1"


def check_relative_pose(obj: Placed, reference: Placed, expected: Pose | str, *,
                        translation_tol: float = 0.003, rotation_tol_deg: float = 3.0) -> Verdict:
    """`obj` at `expected` (a pose in `reference`'s frame, or the name of a frame of
    `reference`'s model) within `translation_tol` metres and `rotation_tol_deg` degrees."""
    frame = reference.model.frame(expected) if isinstance(expected, str) else expected
    relative = inverse(reference.pose) @ obj.pose
    distance, angle = pose_error(relative, frame, obj.model.symmetry_axis)
    scores = {"translation": tolerance_score(distance, translation_tol),
              "rotation": tolerance_score(angle, rotation_tol_deg)}
    metrics = {"translation_error_m": distance, "rotation_error_deg": angle,
               "translation_tol_m": translation_tol, "rotation_tol_deg": rotation_tol_deg,
               "reference": reference.model.version, "expected": expected if isinstance(expected, str) else "pose",
               **{f"{k}_score": v for k, v in scores.items()}}
    evidence = json_evidence("relative_pose", {"object": {"model": obj.model.version, "pose": obj.pose},
                                               "reference": {"model": reference.model.version, "pose": reference.pose},
                                               "expected": frame, "relative": relative})
    ok = distance <= translation_tol and angle <= rotation_tol_deg
    return Verdict(CHECK, VERSION, bool(ok), min(scores.values()), metrics, (evidence,))
