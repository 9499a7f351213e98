"""What the camera saw: a detection mask and/or edges (from an RGB or depth image), and depth."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from .camera import Camera
from .edges import contour, depth_edges, image_edges
from .render import Box, bounding_box


@dataclass(frozen=True, eq=False)
class Observation:
    """One view of the target: `mask` (H, W) bool of its detection, `edges` (H, W) bool,
    `depth` (H, W) metres (0 or NaN: no reading), all optional but `edges`, and matching
    `camera.shape`. `object_edges` says the edges are the target's alone (a mask's contour),
    so the chamfer distance can be symmetric; image edges include the background, so only
    the rendered-to-observed direction is measured. Build with `from_mask`, `from_image` or
    `from_depth`."""

    camera: Camera
    edges: np.ndarray
    object_edges: bool
    mask: np.ndarray | None = None
    depth: np.ndarray | None = None
    edge_points: np.ndarray = field(init=False)
    edge_tree: cKDTree = field(init=False)
    mask_box: Box | None = field(init=False)

    def __post_init__(self) -> None:
        for name in ("edges", "mask", "depth"):
            value = getattr(self, name)
            if value is None:
                continue
            array = np.asarray(value, dtype=float if name == "depth" else bool)
            if array.shape != self.camera.shape:
                raise ValueError(f"the {name} has shape {array.shape}, the camera's images {self.camera.shape}")
            object.__setattr__(self, name, array)
        points = np.argwhere(self.edges)[:, ::-1].astype(float)  # (u, v)
        if len(points) == 0:
            raise ValueError("the observation has no edge pixels (an empty mask or a blank image?)")
        object.__setattr__(self, "edge_points", points)
        object.__setattr__(self, "edge_tree", cKDTree(points))
        object.__setattr__(self, "mask_box", None if self.mask is None else bounding_box(self.mask))

    @classmethod
    def from_mask(cls, camera: Camera, mask: np.ndarray, depth: np.ndarray | None = None) -> Observation:
        """A detection mask (its contour gives the edges), optionally with a depth image."""
        m = np.asarray(mask, dtype=bool)
        return cls(camera, contour(m), True, m, depth)

    @classmethod
    def from_image(cls, camera: Camera, image: np.ndarray, mask: np.ndarray | None = None,
                   threshold: float = 0.2, sigma: float = 1.0, depth: np.ndarray | None = None) -> Observation:
        """An RGB or grey image (edges by `edges.image_edges`), optionally with a mask and depth."""
        return cls(camera, image_edges(image, threshold, sigma), False, mask, depth)

    @classmethod
    def from_depth(cls, camera: Camera, depth: np.ndarray, mask: np.ndarray | None = None,
                   jump: float = 0.01) -> Observation:
        """A depth image (edges at depth jumps, which include the background's), optionally with a mask."""
        return cls(camera, depth_edges(depth, jump), False, mask, depth)
