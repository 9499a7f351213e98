"""Edge maps: of a mask (its contour), of a depth image (depth jumps) and of an RGB or grey
image (gradient magnitude with non-maximum suppression, a light Canny without hysteresis).

Edges are a better space than RGB to compare a rendering with a camera image (D4.2 §5.1):
less sensitive to illumination, and transparent objects still show them.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage


def contour(mask: np.ndarray) -> np.ndarray:
    """The boundary pixels of a mask: true pixels with a false 4-neighbour or on the image border."""
    mask = np.asarray(mask, dtype=bool)
    return mask & ~ndimage.binary_erosion(mask, border_value=0)


def depth_edges(depth: np.ndarray, jump: float = 0.01) -> np.ndarray:
    """Pixels where depth (metres; 0, NaN or inf = no reading) jumps by more than `jump` to a
    4-neighbour, or borders a pixel without reading."""
    d = np.asarray(depth, dtype=float)
    valid = np.isfinite(d) & (d > 0)
    filled = np.where(valid, d, np.inf)
    edges = np.zeros(d.shape, dtype=bool)
    for axis in (0, 1):
        a = np.moveaxis(filled, axis, 0)
        with np.errstate(invalid="ignore"):
            step = np.abs(a[1:] - a[:-1])
        jumps = ~(step <= jump)  # also true where one side has no reading
        e = np.moveaxis(edges, axis, 0)
        e[1:] |= jumps
        e[:-1] |= jumps
    return edges & valid


def image_edges(image: np.ndarray, threshold: float = 0.2, sigma: float = 1.0) -> np.ndarray:
    """Thin edges of an (H, W) grey or (H, W, 3) colour image: Gaussian smoothing by `sigma`,
    Sobel gradient, non-maximum suppression across the edge, magnitude at least `threshold`
    times the image's largest."""
    img = np.asarray(image, dtype=float)
    if img.ndim == 3:
        img = img.mean(axis=2)
    if img.ndim != 2:
        raise ValueError(f"an image is (H, W) or (H, W, 3), not shape {np.shape(image)}")
    smooth = ndimage.gaussian_filter(img, sigma)
    gx, gy = ndimage.sobel(smooth, axis=1), ndimage.sobel(smooth, axis=0)
    mag = np.hypot(gx, gy)
    if mag.max() == 0:
        return np.zeros(img.shape, dtype=bool)
    angle = (np.round(np.arctan2(gy, gx) / (np.pi / 4)) % 4).astype(int)  # 0: -, 1: \, 2: |, 3: /
    pad = np.pad(mag, 1)
    h, w = mag.shape
    keep = np.zeros(mag.shape, dtype=bool)
    for direction, (dy, dx) in enumerate([(0, 1), (1, 1), (1, 0), (1, -1)]):
        ahead = pad[1 + dy:1 + dy + h, 1 + dx:1 + dx + w]
        behind = pad[1 - dy:1 - dy + h, 1 - dx:1 - dx + w]
        keep |= (angle == direction) & (mag >= ahead) & (mag >= behind)
    return keep & (mag >= threshold * mag.max())
