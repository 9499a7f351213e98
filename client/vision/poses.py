"""Rigid poses as 4×4 homogeneous matrices (metres), and the distance between two of them.

A pose `T` maps points of a child frame to its parent: `p_parent = T @ [p_child, 1]`.
`T_world_obj` is an object's pose in the world; cameras use the OpenCV convention
(x right, y down, z forward).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.spatial.transform import Rotation

Pose = np.ndarray  # (4, 4) float


def make_pose(translation: Sequence[float] = (0.0, 0.0, 0.0), rotation: Rotation | None = None) -> Pose:
    """The pose with `translation` (metres) and `rotation` (identity by default)."""
    pose = np.eye(4)
    if rotation is not None:
        pose[:3, :3] = rotation.as_matrix()
    pose[:3, 3] = np.asarray(translation, dtype=float)
    return pose


def as_pose(value: Sequence[Sequence[float]] | np.ndarray) -> Pose:
    """`value` checked to be a rigid 4×4 pose (orthonormal rotation, last row 0 0 0 1)."""
    pose = np.asarray(value, dtype=float)
    if pose.shape != (4, 4):
        raise ValueError(f"a pose is a 4x4 matrix, not shape {pose.shape}")
    if not np.all(np.isfinite(pose)):
        raise ValueError("a pose must be finite")
    if not np.allclose(pose[3], (0, 0, 0, 1)):
        raise ValueError("the last row of a pose must be 0 0 0 1")
    r = pose[:3, :3]
    if not np.allclose(r @ r.T, np.eye(3), atol=1e-6) or np.linalg.det(r) < 0:
        raise ValueError("the rotation part of a pose must be orthonormal and right-handed")
    return pose


def inverse(pose: Pose) -> Pose:
    """`pose⁻¹` (exact for rigid poses)."""
    inv = np.eye(4)
    r = pose[:3, :3]
    inv[:3, :3] = r.T
    inv[:3, 3] = -r.T @ pose[:3, 3]
    return inv


def transform(pose: Pose, points: np.ndarray) -> np.ndarray:
    """`points` (N, 3) mapped by `pose`."""
    return points @ pose[:3, :3].T + pose[:3, 3]


def perturb(pose: Pose, translation: Sequence[float] = (0.0, 0.0, 0.0),
            rotvec: Sequence[float] = (0.0, 0.0, 0.0)) -> Pose:
    """`pose` moved by `translation` (world axes) and rotated by `rotvec` (radians, world
    axes) about its own origin."""
    out = pose.copy()
    out[:3, :3] = Rotation.from_rotvec(rotvec).as_matrix() @ pose[:3, :3]
    out[:3, 3] = pose[:3, 3] + np.asarray(translation, dtype=float)
    return out


def pose_error(a: Pose, b: Pose, symmetry_axis: Sequence[float] | None = None) -> tuple[float, float]:
    """(translation distance in metres, rotation angle in degrees) between `a` and `b`.

    With `symmetry_axis` (in the object frame, e.g. a cylinder's axis) rotations about that
    axis do not count: the angle is the one between the axis directions of `a` and `b`.
    """
    distance = float(np.linalg.norm(a[:3, 3] - b[:3, 3]))
    if symmetry_axis is not None:
        axis = np.asarray(symmetry_axis, dtype=float)
        axis = axis / np.linalg.norm(axis)
        cos = float(np.clip((a[:3, :3] @ axis) @ (b[:3, :3] @ axis), -1.0, 1.0))
        return distance, float(np.degrees(np.arccos(cos)))
    relative = a[:3, :3].T @ b[:3, :3]
    return distance, float(np.degrees(Rotation.from_matrix(relative).magnitude()))
