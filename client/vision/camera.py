"""Pinhole cameras: intrinsics, the camera's pose in the world, projection, crops and scaling."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from .poses import Pose, as_pose, inverse, transform


@dataclass(frozen=True)
class Camera:
    """A pinhole camera without distortion (undistort images first).

    `fx, fy, cx, cy` in pixels, `width × height` the image size, `pose` the camera's pose in
    the world (`T_world_camera`, OpenCV axes: x right, y down, z forward). Pixel (u, v) is
    column u, row v; pixel centres are at integer coordinates.
    """

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int
    pose: Pose = field(default_factory=lambda: np.eye(4))

    def __post_init__(self) -> None:
        if not (self.fx > 0 and self.fy > 0):
            raise ValueError(f"focal lengths must be positive, not fx={self.fx}, fy={self.fy}")
        if not (int(self.width) > 0 and int(self.height) > 0):
            raise ValueError(f"image size must be positive, not {self.width}x{self.height}")
        object.__setattr__(self, "pose", as_pose(self.pose))

    @classmethod
    def from_matrix(cls, k: Sequence[Sequence[float]] | np.ndarray, width: int, height: int,
                    pose: Pose | None = None) -> Camera:
        """From the 3×3 intrinsic matrix `k` (as ROS `camera_info.K` or OpenCV give it)."""
        m = np.asarray(k, dtype=float).reshape(3, 3)
        return cls(m[0, 0], m[1, 1], m[0, 2], m[1, 2], width, height, np.eye(4) if pose is None else pose)

    @classmethod
    def look_at(cls, eye: Sequence[float], target: Sequence[float], *, fx: float, fy: float | None = None,
                width: int = 640, height: int = 480, up: Sequence[float] = (0.0, 0.0, 1.0)) -> Camera:
        """A camera at `eye` looking at `target`, image centre on the optical axis."""
        z = np.asarray(target, float) - np.asarray(eye, float)
        z /= np.linalg.norm(z)
        x = np.cross(z, np.asarray(up, float))
        x /= np.linalg.norm(x)
        y = np.cross(z, x)
        pose = np.eye(4)
        pose[:3, :3] = np.stack([x, y, z], axis=1)
        pose[:3, 3] = eye
        return cls(fx, fx if fy is None else fy, (width - 1) / 2, (height - 1) / 2, width, height, pose)

    @property
    def matrix(self) -> np.ndarray:
        """The 3×3 intrinsic matrix."""
        return np.array([[self.fx, 0, self.cx], [0, self.fy, self.cy], [0, 0, 1.0]])

    @property
    def shape(self) -> tuple[int, int]:
        """(height, width), the shape of its images."""
        return int(self.height), int(self.width)

    def to_camera(self, points: np.ndarray) -> np.ndarray:
        """World points (N, 3) in the camera frame."""
        return transform(inverse(self.pose), points)

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World points (N, 3) to pixel coordinates (N, 2) and depths z (N,) along the optical axis."""
        pc = self.to_camera(points)
        z = pc[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = np.stack([self.fx * pc[:, 0] / z + self.cx, self.fy * pc[:, 1] / z + self.cy], axis=1)
        return uv, z

    def crop(self, x0: int, y0: int, width: int, height: int) -> Camera:
        """The camera of the sub-image `[y0:y0+height, x0:x0+width]`."""
        return replace(self, cx=self.cx - x0, cy=self.cy - y0, width=width, height=height)

    def scaled(self, factor: float) -> Camera:
        """The camera of the image resized by `factor` (pixel centres stay consistent)."""
        return replace(self, fx=self.fx * factor, fy=self.fy * factor,
                       cx=(self.cx + 0.5) * factor - 0.5, cy=(self.cy + 0.5) * factor - 0.5,
                       width=max(1, round(self.width * factor)), height=max(1, round(self.height * factor)))
