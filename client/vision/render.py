"""Rendering a model at a pose: silhouette mask and depth map, by a NumPy z-buffer rasteriser.

No OpenGL: every pixel of a front-facing triangle's bounding box is tested with the
triangle's (affine) barycentric weights, all small triangles at once, large ones one by one, depth interpolated perspective-correctly (1/z is
linear in the image) and resolved with `numpy.minimum.at`. A pixel belongs to the silhouette
when its centre is inside (or on the edge of) a triangle. Triangles with a vertex closer than
`near` are dropped rather than clipped, which is harmless for objects entirely in front of
the camera, the case of verification. Cost grows with the pixels the triangles' bounding
boxes cover (a 48-section canister filling 70 × 120 px of a 640 × 480 image: a few ms).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .camera import Camera
from .models import ObjectModel
from .poses import Pose, transform
from .scene import Placed

Box = tuple[int, int, int, int]  # x0, y0, x1, y1 (exclusive)
SMALL_FACE = 1024  # pixels of bounding box up to which faces are rasterised in one batch


@dataclass(frozen=True)
class Rendering:
    """`mask` (H, W) bool, `depth` (H, W) metres along the optical axis (inf off the object),
    `box` the mask's bounding box (x0, y0, x1, y1 exclusive) or None when nothing is visible."""

    mask: np.ndarray
    depth: np.ndarray
    box: Box | None


def render(model: ObjectModel, pose: Pose, camera: Camera, near: float = 0.01) -> Rendering:
    """`model` at `pose` (world) seen by `camera`."""
    h, w = camera.shape
    depth = np.full((h, w), np.inf)
    tri = camera.to_camera(transform(pose, model.mesh.vertices))[model.mesh.faces]  # (F, 3, 3)
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    keep = (tri[:, :, 2].min(axis=1) > near) & (np.einsum("ij,ij->i", normal, tri[:, 0]) < 0)
    tri = tri[keep]
    z = tri[:, :, 2]
    u = camera.fx * tri[:, :, 0] / z + camera.cx
    v = camera.fy * tri[:, :, 1] / z + camera.cy
    x0 = np.clip(np.ceil(u.min(axis=1)), 0, w).astype(np.int64)
    x1 = np.clip(np.floor(u.max(axis=1)) + 1, 0, w).astype(np.int64)
    y0 = np.clip(np.ceil(v.min(axis=1)), 0, h).astype(np.int64)
    y1 = np.clip(np.floor(v.max(axis=1)) + 1, 0, h).astype(np.int64)
    (ua, ub, uc), (va, vb, vc) = u.T, v.T
    area = (ub - ua) * (vc - va) - (uc - ua) * (vb - va)
    faces = np.flatnonzero((x1 > x0) & (y1 > y0) & (np.abs(area) > 1e-12))
    # Barycentric weights are affine in the pixel: w = A x + B y + C, per face.
    inv = 1.0 / np.where(area == 0, 1.0, area)
    coef_a = np.stack([(vb - vc) * inv, (uc - ub) * inv, (ub * vc - uc * vb) * inv], axis=1)
    coef_b = np.stack([(vc - va) * inv, (ua - uc) * inv, (uc * va - ua * vc) * inv], axis=1)
    inv_z = 1.0 / z
    widths = x1 - x0
    sizes = widths * (y1 - y0)
    small = faces[sizes[faces] <= SMALL_FACE]
    flat = depth.ravel()
    for chunk in _chunks(small, sizes):  # the many small faces: all their pixels at once
        count = sizes[chunk]
        face = np.repeat(chunk, count)
        local = np.arange(int(count.sum())) - np.repeat(np.cumsum(count) - count, count)
        px = x0[face] + local % widths[face]
        py = y0[face] + local // widths[face]
        wa = coef_a[face, 0] * px + coef_a[face, 1] * py + coef_a[face, 2]
        wb = coef_b[face, 0] * px + coef_b[face, 1] * py + coef_b[face, 2]
        wc = 1.0 - wa - wb
        inside = (wa >= 0) & (wb >= 0) & (wc >= 0)
        face, wa, wb, wc = face[inside], wa[inside], wb[inside], wc[inside]
        d = 1.0 / (wa * inv_z[face, 0] + wb * inv_z[face, 1] + wc * inv_z[face, 2])
        np.minimum.at(flat, py[inside] * w + px[inside], d)
    for i in faces[sizes[faces] > SMALL_FACE]:  # the few large ones: one box each
        xs = np.arange(x0[i], x1[i], dtype=float)[None, :]
        ys = np.arange(y0[i], y1[i], dtype=float)[:, None]
        wa = coef_a[i, 0] * xs + coef_a[i, 1] * ys + coef_a[i, 2]
        wb = coef_b[i, 0] * xs + coef_b[i, 1] * ys + coef_b[i, 2]
        wc = 1.0 - wa - wb
        inside = (wa >= 0) & (wb >= 0) & (wc >= 0)
        d = 1.0 / (wa * inv_z[i, 0] + wb * inv_z[i, 1] + wc * inv_z[i, 2])
        region = depth[y0[i]:y1[i], x0[i]:x1[i]]
        np.minimum(region, np.where(inside, d, np.inf), out=region)
    mask = np.isfinite(depth)
    return Rendering(mask, depth, bounding_box(mask))


def _chunks(faces: np.ndarray, sizes: np.ndarray, limit: int = 1 << 21) -> list[np.ndarray]:
    """`faces` in runs whose bounding boxes hold at most about `limit` pixels (bounded memory)."""
    total = np.cumsum(sizes[faces])
    if total.size == 0:
        return []
    cuts = np.searchsorted(total, np.arange(limit, int(total[-1]), limit), side="right")
    return [c for c in np.split(faces, cuts) if c.size]


def bounding_box(mask: np.ndarray) -> Box | None:
    """The bounding box (x0, y0, x1, y1 exclusive) of a mask's true pixels, or None."""
    rows = np.flatnonzero(mask.any(axis=1))
    if rows.size == 0:
        return None
    cols = np.flatnonzero(mask.any(axis=0))
    return int(cols[0]), int(rows[0]), int(cols[-1]) + 1, int(rows[-1]) + 1



def render_visible(target: Placed, camera: Camera, occluders: Sequence[Placed] = ()) -> Rendering:
    """`target` as the camera sees it behind `occluders`: its pixels where it is the nearest."""
    r = render(target.model, target.pose, camera)
    if not occluders or r.box is None:
        return r
    depth = r.depth.copy()
    x0, y0, x1, y1 = r.box
    window = depth[y0:y1, x0:x1]  # only the target's pixels can be hidden
    crop = camera.crop(x0, y0, x1 - x0, y1 - y0)
    for other in occluders:
        window[render(other.model, other.pose, crop).depth < window] = np.inf
    mask = np.isfinite(depth)
    return Rendering(mask, depth, bounding_box(mask))
