"""Dense optical flow and what it moves: coordinate maps, masks and points.

The carry (:mod:`core.animation`) computes one DIS flow (OpenCV) from a frame back to an
anchor frame; the functions here turn that field into a coordinate map to the source
frame, carry points forward along it, extend a region's own motion out to its outline
and read the local rotation of the motion.  Fields are (H, W, 2) float32 arrays of
(x, y) pixel offsets; positions are pixel coordinates with pixel centres at +0.5.
"""

from __future__ import annotations

import cv2
import numpy as np

from .reference import Reference
from .spatial import mask_box

__all__ = ["FLOW_PRESET", "SMOOTH_STEP", "FLOW_MARGIN", "luma", "flow_near",
           "identity_coords", "sample_bilinear", "advect", "smooth", "region_flow",
           "local_rotation", "resample", "dilate", "erode"]

FLOW_PRESET = cv2.DISOPTICAL_FLOW_PRESET_MEDIUM
"""DIS preset: the accurate one, because a flow's error adds up along a shot's chain of
flows (docs/design.md has the presets' errors and times)."""

FLOW_MARGIN = 40
"""Pixels round the region's bounding box where the flow is computed: DIS finds
displacements of up to about 20 px, and the region's pixels keep as far again from the
crop's border, where the flow is least reliable."""

SMOOTH_STEP = 4
"""Grid step (pixels) of the smooth maps: the region's motion and the local rotation."""


def luma(ref: Reference) -> np.ndarray:
    """(H, W) uint8 luma of a reference, what the flow is computed on."""
    pixels = ref.pixels
    if pixels.dtype != np.uint8:
        pixels = cv2.convertScaleAbs(pixels, alpha=255.0)
    return cv2.cvtColor(pixels, cv2.COLOR_RGB2GRAY)


def flow_near(dis, grey: np.ndarray, other_grey: np.ndarray, mask: np.ndarray,
              margin: int = FLOW_MARGIN) -> np.ndarray:
    """Dense flow from ``grey`` to ``other_grey`` round ``mask``, zero elsewhere.

    Parameters
    ----------
    dis : cv2.DISOpticalFlow
    grey, other_grey : (H, W) uint8 arrays
        The frame the flow starts on and the one it points into.
    mask : (H, W) bool array
        Where the flow is needed (on either frame); the flow is computed on its bounding
        box grown by ``margin`` pixels, a third of a 512 px frame for a subject a
        half-frame across.
    margin : int, pixels

    Returns
    -------
    (H, W, 2) float32 array, pixels: ``grey``'s pixel x lies at x + flow(x) on
    ``other_grey``.
    """
    h, w = grey.shape
    out = np.zeros((h, w, 2), np.float32)
    if not mask.any():
        return out
    box = mask_box(mask, margin)
    out[box] = dis.calc(np.ascontiguousarray(grey[box]), np.ascontiguousarray(other_grey[box]),
                        None)
    return out


def identity_coords(shape) -> np.ndarray:
    """(H, W, 2) float32 pixel-centre positions (x, y)."""
    h, w = shape
    xs = np.arange(w, dtype=np.float32) + 0.5
    ys = np.arange(h, dtype=np.float32) + 0.5
    return np.dstack(np.meshgrid(xs, ys)).astype(np.float32)


def sample_bilinear(image: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Bilinear samples of an (H, W, C) float32 image at (N, 2) points (pixel coords,
    centres at +0.5), border replicated; returns (N, C) float64."""
    if len(points) == 0:
        return np.zeros((0, image.shape[2] if image.ndim == 3 else 1))
    mx = (points[:, 0] - 0.5).astype(np.float32).reshape(-1, 1)
    my = (points[:, 1] - 0.5).astype(np.float32).reshape(-1, 1)
    out = cv2.remap(image, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return out.reshape(len(points), -1).astype(np.float64)


def advect(points: np.ndarray, backward: np.ndarray, steps: int = 4) -> np.ndarray:
    """Where points of the previous frame are on this one.

    ``backward`` maps this frame to the previous (x -> x + B(x)); the new position q
    solves q + B(q) = p, found by fixed-point steps q = p - B(q) from q = p (one backward
    flow serves both the maps and the points, half the flow time of a second, forward,
    flow).  Four steps move a point less than 0.01 px more on smooth motion.
    """
    q = points.copy()
    for _ in range(steps):
        q = points - sample_bilinear(backward, q)
    return q


def smooth(image: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian blur with a sigma of many pixels, computed on a grid ``SMOOTH_STEP`` times
    coarser and brought back bilinearly: what is smoothed here is smooth anyway, so the
    full-resolution blur would only cost time."""
    h, w = image.shape[:2]
    step = SMOOTH_STEP if sigma >= 2 * SMOOTH_STEP else 1
    if step == 1:
        return cv2.GaussianBlur(image, (0, 0), sigma)
    small = cv2.resize(image, (max(1, -(-w // step)), max(1, -(-h // step))),
                       interpolation=cv2.INTER_AREA)
    small = cv2.GaussianBlur(small, (0, 0), sigma / step)
    return cv2.resize(small, (w, h), interpolation=cv2.INTER_LINEAR)


def region_flow(flow: np.ndarray, interior: np.ndarray, sigma: float) -> np.ndarray:
    """The flow with the region's own motion carried out to its outline and beyond.

    Inside ``interior`` (the region, some way in from its outline) the flow is kept.
    Outside it, the flow is an affine motion fitted to the interior's flow plus the
    interior's residual from that fit, spread by a Gaussian-weighted mean (normalised
    convolution), fading back to the raw flow far from the interior.  Near an outline,
    patch-based flow mixes the subject's motion with the background's, so a region moved
    by it would shed pixels at every step; the affine part carries a zoom or a turn out to
    the outline exactly, which a plain mean of the interior's flow would not.
    """
    rows, cols = np.nonzero(interior)
    if len(rows) < 3:
        return flow
    h, w = interior.shape
    every = max(1, len(rows) // 20000)              # the fit needs no more pixels
    design = np.column_stack([cols[::every] + 0.5, rows[::every] + 0.5,
                              np.ones(len(rows[::every]))])
    motion, *_ = np.linalg.lstsq(design, flow[rows[::every], cols[::every]].astype(
        np.float64), rcond=None)
    # beyond about four sigmas of the interior its weight is nil: work in that box only
    reach = int(np.ceil(4 * sigma))
    r0, r1 = max(rows.min() - reach, 0), min(rows.max() + reach + 1, h)
    c0, c1 = max(cols.min() - reach, 0), min(cols.max() + reach + 1, w)
    box = flow[r0:r1, c0:c1]
    xs = (np.arange(c0, c1, dtype=np.float32) + 0.5)[None, :, None]
    ys = (np.arange(r0, r1, dtype=np.float32) + 0.5)[:, None, None]
    fitted = xs * motion[0].astype(np.float32) + ys * motion[1].astype(np.float32) \
        + motion[2].astype(np.float32)
    weight = interior[r0:r1, c0:c1].astype(np.float32)
    den = smooth(weight, sigma)
    num = smooth((box - fitted) * weight[:, :, None], sigma)
    extended = fitted + num / np.maximum(den, 1e-6)[:, :, None]
    # the interior's motion near it, the raw flow where the interior has no say
    trust = np.clip(den / 0.05, 0.0, 1.0)[:, :, None]
    out = flow.copy()
    out[r0:r1, c0:c1] = np.where(weight[:, :, None] > 0, box, box + trust * (extended - box))
    return out


def local_rotation(coords: np.ndarray, sigma: float) -> np.ndarray:
    """(H, W) float32 rotation (radians) of the motion from the source frame to this
    frame: minus the rotation part of the coordinate map's Jacobian, smoothed.  It is
    computed on a coarser grid: only the ratio of the Jacobian's terms counts."""
    h, w = coords.shape[:2]
    step = SMOOTH_STEP
    small = cv2.resize(coords, (max(2, -(-w // step)), max(2, -(-h // step))),
                       interpolation=cv2.INTER_AREA)
    dxdx = np.gradient(small[:, :, 0], axis=1)
    dxdy = np.gradient(small[:, :, 0], axis=0)
    dydx = np.gradient(small[:, :, 1], axis=1)
    dydy = np.gradient(small[:, :, 1], axis=0)
    s = (dydx - dxdy).astype(np.float32)
    c = (dxdx + dydy).astype(np.float32)
    if sigma / step > 0.5:
        s = cv2.GaussianBlur(s, (0, 0), sigma / step)
        c = cv2.GaussianBlur(c, (0, 0), sigma / step)
    turn = (-np.arctan2(s, c)).astype(np.float32)
    return cv2.resize(turn, (w, h), interpolation=cv2.INTER_LINEAR)


def resample(mask_or_map: np.ndarray, coords: np.ndarray, nearest: bool = False,
              border: float = 0.0) -> np.ndarray:
    """A source-frame image read at the coordinate map (frame pixels -> source pixels)."""
    return cv2.remap(mask_or_map.astype(np.float32), coords[:, :, 0] - 0.5,
                     coords[:, :, 1] - 0.5,
                     cv2.INTER_NEAREST if nearest else cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_CONSTANT, borderValue=border)


def dilate(mask: np.ndarray, width: float) -> np.ndarray:
    if width <= 0:
        return mask.copy()
    dist = cv2.distanceTransform((~mask).astype(np.uint8), cv2.DIST_L2, 5)
    return dist <= width


def erode(mask: np.ndarray, width: float) -> np.ndarray:
    if width <= 0:
        return mask.copy()
    dist = cv2.distanceTransform(mask.astype(np.uint8), cv2.DIST_L2, 5)
    return dist > width
