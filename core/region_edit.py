"""The artist's region edits: a new region, or one added or cut, along an intelligent-
scissors loop; a region grown by a width; masks checked.

The live wire (:class:`LiveWire`) is the one the add-on's scissors tool shows under the
mouse, so the loop drawn is the region made.

References
----------
The paper, "User Interface" > "Interactive Editing" (propagation region editing), with
E. N. Mortensen and W. A. Barrett, "Intelligent Scissors for Image Composition",
SIGGRAPH 1995 (OpenCV's ``IntelligentScissorsMB``).
"""

from __future__ import annotations

import cv2
import numpy as np

from .reference import Reference

__all__ = ["LiveWire", "check_mask", "combine_regions", "expand_region", "live_wire",
           "scissors_path", "scissors_region"]

CANNY_THRESHOLDS = (32, 100)
"""Canny thresholds of the live wire's edge feature (OpenCV's example values)."""
GRADIENT_LIMIT = 200
"""Gradient magnitude at which the live wire's cost stops falling (OpenCV's example)."""


def live_wire(rgb: np.ndarray):
    """An ``IntelligentScissorsMB`` with the live-wire settings, applied to ``rgb``.

    Parameters
    ----------
    rgb : (H, W, 3) array
        Float in [0, 1] or uint8, RGB.

    Returns
    -------
    cv2.segmentation.IntelligentScissorsMB
        Ready for ``buildMap(source)`` and ``getContour(target)`` (pixel (x, y) points).
    """
    rgb = np.asarray(rgb)
    if rgb.dtype != np.uint8:
        rgb = (np.clip(rgb, 0, 1) * 255).astype(np.uint8)
    tool = cv2.segmentation.IntelligentScissorsMB()
    tool.setEdgeFeatureCannyParameters(*CANNY_THRESHOLDS)
    tool.setGradientMagnitudeMaxLimit(GRADIENT_LIMIT)
    tool.applyImage(np.ascontiguousarray(rgb[:, :, ::-1]))
    return tool


EDGE_REACH = 6
"""An anchor lies on an edge when a Canny edge pixel (:data:`CANNY_THRESHOLDS`) is within
this many pixels of it, or :data:`EDGE_REACH_SHARE` of the picture's longer side if more
(anchors clicked a few pixels off a boundary are meant on it)."""
EDGE_REACH_SHARE = 0.01


class LiveWire:
    """The scissors' path from anchor to anchor: along image edges, but straight between
    two anchors that both lie off any edge.

    Between anchors clicked in a flat area (round a patch of sky, the corners of a
    background) the cheapest edge path is the way round the nearest edges, however far:
    a rectangle of four such anchors came back as a loop round the shapes inside it.
    An artist clicking off every edge means the straight line there.

    Parameters
    ----------
    rgb : (H, W, 3) array, float in [0, 1] or uint8, RGB
    """

    def __init__(self, rgb: np.ndarray):
        rgb = np.asarray(rgb)
        if rgb.dtype != np.uint8:
            rgb = (np.clip(rgb, 0, 1) * 255).astype(np.uint8)
        self.tool = live_wire(rgb)
        self.gray = cv2.cvtColor(np.ascontiguousarray(rgb[:, :, :3]), cv2.COLOR_RGB2GRAY)
        self.source: tuple[int, int] | None = None
        self._source_on_edge = False

    def on_edge(self, point) -> bool:
        """Whether pixel ``point`` (x, y) lies within reach of an edge (:data:`EDGE_REACH`)."""
        h, w = self.gray.shape
        reach = max(EDGE_REACH, int(round(EDGE_REACH_SHARE * max(h, w))))
        x, y = int(point[0]), int(point[1])
        pad = reach + 4                         # Canny's own window, beyond the reach
        x0, y0 = max(x - pad, 0), max(y - pad, 0)
        window = self.gray[y0:min(y + pad + 1, h), x0:min(x + pad + 1, w)]
        edges = cv2.Canny(np.ascontiguousarray(window), *CANNY_THRESHOLDS)
        cx, cy = x - x0, y - y0
        near = edges[max(cy - reach, 0):cy + reach + 1, max(cx - reach, 0):cx + reach + 1]
        return bool(near.any())

    def start_at(self, point) -> None:
        """Make ``point`` (x, y, pixels) the anchor the next paths run from."""
        self.source = (int(point[0]), int(point[1]))
        self._source_on_edge = self.on_edge(self.source)
        self.tool.buildMap(self.source)

    def path_to(self, point) -> np.ndarray:
        """(M, 2) int: the path from the current anchor to ``point`` (x, y), both ends
        included."""
        if self.source is None:
            raise ValueError("Start the live wire at an anchor first (start_at).")
        target = (int(point[0]), int(point[1]))
        if not self._source_on_edge and not self.on_edge(target):
            steps = max(abs(target[0] - self.source[0]), abs(target[1] - self.source[1]), 1)
            t = np.linspace(0.0, 1.0, steps + 1)[:, None]
            line = np.rint(np.asarray(self.source) * (1 - t) + np.asarray(target) * t)
            return line.astype(np.int64)
        return self.tool.getContour(target).reshape(-1, 2).astype(np.int64)


def check_mask(mask, shape) -> np.ndarray:
    """A boolean (H, W) mask of the given shape, or a ValueError that says what is wrong."""
    arr = np.asarray(mask)
    if arr.shape != tuple(shape):
        raise ValueError(f"The region mask must have the reference's shape {tuple(shape)}, "
                         f"got {arr.shape}.")
    if arr.dtype != bool:
        if not np.issubdtype(arr.dtype, np.number):
            raise ValueError(f"The region mask must be boolean, got {arr.dtype}.")
        arr = arr != 0
    return arr


def combine_regions(current: np.ndarray | None, new: np.ndarray, mode: str) -> np.ndarray:
    """``new`` replaces (``"new"``), is added to (``"add"``) or cut from (``"subtract"``)
    the current region."""
    if mode == "new" or current is None:
        if mode == "subtract":
            raise ValueError("There is no region to subtract from; make a new region first.")
        return new.copy()
    if current.shape != new.shape:
        raise ValueError(f"Region shapes differ: {current.shape} and {new.shape}.")
    if mode == "add":
        return current | new
    if mode == "subtract":
        return current & ~new
    raise ValueError(f"Region mode must be 'new', 'add' or 'subtract', got {mode!r}.")


def expand_region(mask: np.ndarray, width: float) -> np.ndarray:
    """``mask`` grown by ``width`` pixels in every direction (a disk dilation).

    Raises ValueError for a negative width (use subtract to shrink a region).
    """
    mask = check_mask(mask, np.shape(mask))
    width = float(width)
    if not np.isfinite(width) or width < 0:
        raise ValueError(f"The expansion width must be zero or more pixels, got {width}.")
    if width == 0 or not mask.any():
        return mask.copy()
    # distance to the region, exact Euclidean, so the growth is round
    dist = cv2.distanceTransform((~mask).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    return dist <= width


MIN_LOOP_AREA = 4.0
"""Least area, in square pixels, a scissors loop's anchors (clamped into the picture) must
enclose."""


def scissors_path(reference: Reference, anchors) -> np.ndarray:
    """The closed live-wire path through ``anchors`` (OpenCV's IntelligentScissorsMB).

    Between consecutive anchors (and from the last back to the first) the path follows
    the cheapest route along image edges.

    Parameters
    ----------
    reference : Reference
    anchors : (P, 2) float array, pixels (x, y); P >= 3; clamped into the image.

    Returns
    -------
    (M, 2) int array, pixels (x, y), the closed polygon.
    """
    anchors = np.asarray(anchors, dtype=np.float64)
    if anchors.ndim != 2 or anchors.shape[1] != 2:
        raise ValueError(f"Scissors points must have shape (P, 2), got {anchors.shape}.")
    if len(anchors) < 3:
        raise ValueError(f"A scissors region needs at least three points to close a loop; "
                         f"got {len(anchors)}.")
    if not np.all(np.isfinite(anchors)):
        raise ValueError("Scissors points contain NaN or infinite coordinates.")
    h, w = reference.shape
    pts = np.column_stack([np.clip(np.round(anchors[:, 0] - 0.5), 0, w - 1),
                           np.clip(np.round(anchors[:, 1] - 0.5), 0, h - 1)]).astype(int)
    # anchors in a line, on one spot, or all off one side of the picture (clamped onto its
    # edge) enclose nothing: the filled outline alone would replace the region
    # (counted as the pixels inside the anchors' outline, not on it: a loop crossing
    # itself encloses its two lobes, though their signed areas cancel)
    low = pts.min(axis=0)
    local = (pts - low).astype(np.int32).reshape(-1, 1, 2)
    inside = np.zeros(tuple(pts.max(axis=0)[::-1] - low[::-1] + 1), np.uint8)
    cv2.fillPoly(inside, [local], 1)
    cv2.polylines(inside, [local], True, 0, 1)
    if np.count_nonzero(inside) < MIN_LOOP_AREA:
        raise ValueError("The scissors loop encloses no area on the reference (its points "
                         "lie in a line, on one spot or off the picture); click around the "
                         "part you mean.")
    # work on the anchors' bounding box plus a margin: the cost map is built per anchor
    margin = max(8, int(0.05 * max(h, w)))
    x0, y0 = max(pts[:, 0].min() - margin, 0), max(pts[:, 1].min() - margin, 0)
    x1, y1 = min(pts[:, 0].max() + margin + 1, w), min(pts[:, 1].max() + margin + 1, h)
    wire = LiveWire(reference.rgb_crop(slice(y0, y1), slice(x0, x1)))
    local = pts - [x0, y0]
    path = []
    for a, b in zip(local, np.roll(local, -1, axis=0)):
        wire.start_at(a)
        # from the source (a) to the target (b), in drawing order
        path.append(wire.path_to(b))
    poly = np.concatenate(path) + [x0, y0]
    return poly.astype(np.int64)


def scissors_region(reference: Reference, anchors) -> np.ndarray:
    """(H, W) bool: the inside of the closed :func:`scissors_path` through ``anchors``."""
    poly = scissors_path(reference, anchors)
    mask = np.zeros(reference.shape, np.uint8)
    cv2.fillPoly(mask, [poly.astype(np.int32).reshape(-1, 1, 2)], 1)
    return mask.astype(bool)
