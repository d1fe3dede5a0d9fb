"""Density-weighted centroidal Voronoi step (the correction term), on a coarse raster."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .spatial import mask_box

__all__ = ["Tessellation", "VoronoiRaster", "metric_bounds"]


def metric_bounds(region: np.ndarray, metric: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Corners (low, high), each (2,), of the box holding ``region``'s pixels mapped by
    ``metric`` (2, 2).

    The ends of each row's run of region pixels decide it (a linear map's extremes over a
    row's pixels are at its ends): the mapped corners of the region's bounding box would
    overstate it by up to twice for a disk at 45 degrees, and coarsen the grid for nothing.
    """
    rows, cols = mask_box(region)
    box = region[rows, cols]
    used = box.any(axis=1)
    first = np.argmax(box, axis=1)[used]
    last = box.shape[1] - 1 - np.argmax(box[:, ::-1], axis=1)[used]
    y = (np.flatnonzero(used) + rows.start).astype(np.float64)
    ends = np.concatenate([np.column_stack([first + cols.start, y]),
                           np.column_stack([first + cols.start, y + 1]),
                           np.column_stack([last + cols.start + 1, y]),
                           np.column_stack([last + cols.start + 1, y + 1])])
    mapped = ends @ np.asarray(metric, np.float64).T
    return mapped.min(axis=0), mapped.max(axis=0)


class VoronoiRaster:
    """Voronoi cells of point sites over a region, and their density-weighted centroids.

    The region is resampled on a grid of step ``step`` pixels covering its bounding box; each
    grid pixel belongs to the nearest site (OpenCV's labelled Euclidean distance transform,
    one label per seed pixel), and a cell's centroid is the mean of its grid pixels weighted
    by ``density``.  Grid pixels outside the region count for no cell, so centroids stay in
    the region's part of each cell.

    Parameters
    ----------
    region : (H, W) bool array
    density : float or (H, W) float array
        Weight of each pixel in the centroid; the synthesis uses 1 / R.
    step : float, pixels
        Grid step; the synthesis uses a sixth of the spacing
        (``core.synthesis.VORONOI_STEPS_PER_SPACING`` says why).
    metric : (2, 2) float array, optional
        Linear map from image offsets to the offsets the cells are measured in
        (:class:`core.anisotropy.Stretch`): the grid is laid out in the metric, each grid
        pixel reads the region and the density at its centre mapped back to the image, and
        the centroids are mapped back too.  None lays the grid in image pixels.
    bounds : (low, high) of (2,) float arrays, optional
        :func:`metric_bounds` of the region in ``metric``, when the caller has it.
    Notes
    -----
    Working on a grid coarser than the image keeps one correction step near a millisecond for
    thousands of strokes; the centroid error this adds is a fraction of ``step``, far below
    the spacing.  Sites that fall in the same grid pixel share it: one of them gets the cell,
    the cell and move alike.
    """

    def __init__(self, region: np.ndarray, density, step: float,
                 metric: np.ndarray | None = None,
                 bounds: tuple[np.ndarray, np.ndarray] | None = None):
        region = np.asarray(region, bool)
        if not region.any():
            raise ValueError("The region is empty; there is nothing to tessellate.")
        if not step > 0:
            raise ValueError(f"The Voronoi grid step must be positive, got {step}.")
        self.metric = None if metric is None else \
            np.asarray(metric, dtype=np.float64).reshape(2, 2)
        self.step = float(step)
        if self.metric is not None:
            self._lay_out_in_metric(region, density, bounds)
            return
        rows, cols = mask_box(region)
        self.x0, self.y0 = float(cols.start), float(rows.start)
        width = int(np.ceil((cols.stop - self.x0) / step))
        height = int(np.ceil((rows.stop - self.y0) / step))
        self.shape = (height, width)
        # grid pixel centres in image pixels
        gx = self.x0 + (np.arange(width) + 0.5) * step
        gy = self.y0 + (np.arange(height) + 0.5) * step
        ic = np.clip(np.floor(gx).astype(np.int64), 0, region.shape[1] - 1)
        ir = np.clip(np.floor(gy).astype(np.int64), 0, region.shape[0] - 1)
        inside = region[np.ix_(ir, ic)]
        # one density everywhere needs no per-pixel gather of it
        dens = float(density) if np.ndim(density) == 0 else \
            np.broadcast_to(np.asarray(density, dtype=np.float64), region.shape)[np.ix_(ir, ic)]
        # the weighted grid pixels: those inside the region with a positive density; the
        # sums per cell run over these alone
        weight = np.where(inside, dens, 0.0).ravel()
        self._pixels = np.flatnonzero(weight > 0)
        self._weight = weight[self._pixels]
        # each weighted pixel's centre from its row and column (no full-grid mesh)
        rows, cols = np.divmod(self._pixels, width)
        self._wx = self._weight * gx[cols]
        self._wy = self._weight * gy[rows]

    def _lay_out_in_metric(self, region: np.ndarray, density, bounds) -> None:
        """The grid over the region's box as the metric maps it, read back in the image."""
        if not abs(float(np.linalg.det(self.metric))) > 0:
            raise ValueError("The Voronoi metric must be invertible.")
        self._inverse = np.linalg.inv(self.metric)
        lo, hi = metric_bounds(region, self.metric) if bounds is None else bounds
        step = self.step
        self.x0, self.y0 = float(lo[0]), float(lo[1])
        width = max(int(np.ceil((hi[0] - lo[0]) / step)), 1)
        height = max(int(np.ceil((hi[1] - lo[1]) / step)), 1)
        self.shape = (height, width)
        gx = self.x0 + (np.arange(width) + 0.5) * step
        gy = self.y0 + (np.arange(height) + 0.5) * step
        weights, pixels = [], []
        # a band of grid rows at a time: the image position of every grid pixel at once
        # would be four float arrays of the grid's size
        band = max(1, 262_144 // width)
        dens_map = None if np.ndim(density) == 0 else \
            np.broadcast_to(np.asarray(density, dtype=np.float64), region.shape)
        h_img, w_img = region.shape
        inv = self._inverse
        for top in range(0, height, band):
            ys = gy[top:top + band]
            ix = inv[0, 0] * gx[None, :] + inv[0, 1] * ys[:, None]
            iy = inv[1, 0] * gx[None, :] + inv[1, 1] * ys[:, None]
            c = np.floor(ix).astype(np.int64)
            r = np.floor(iy).astype(np.int64)
            on = (c >= 0) & (c < w_img) & (r >= 0) & (r < h_img)
            c, r = np.clip(c, 0, w_img - 1), np.clip(r, 0, h_img - 1)
            inside = on & region[r, c]
            dens = float(density) if dens_map is None else dens_map[r, c]
            weight = np.where(inside, dens, 0.0).ravel()
            hit = np.flatnonzero(weight > 0)
            pixels.append(hit + top * width)
            weights.append(weight[hit])
        self._pixels = np.concatenate(pixels)
        self._weight = np.concatenate(weights)
        rows_g, cols_g = np.divmod(self._pixels, width)
        self._wx = self._weight * gx[cols_g]
        self._wy = self._weight * gy[rows_g]

    def _measured(self, points: np.ndarray) -> np.ndarray:
        return points if self.metric is None else points @ self.metric.T

    def grid_index(self, points: np.ndarray) -> np.ndarray:
        """Flat grid index of the grid pixel under each point (image pixels), clamped to
        the grid."""
        points = self._measured(np.asarray(points, dtype=np.float64).reshape(-1, 2))
        h, w = self.shape
        c = np.clip(np.floor((points[:, 0] - self.x0) / self.step).astype(np.int64), 0, w - 1)
        r = np.clip(np.floor((points[:, 1] - self.y0) / self.step).astype(np.int64), 0, h - 1)
        return r * w + c

    def tessellate(self, sites: np.ndarray) -> "Tessellation":
        """Label every grid pixel with its nearest site (the expensive, GIL-free part).

        Parameters
        ----------
        sites : (S, 2) float array, pixels
        """
        sites = np.asarray(sites, dtype=np.float64).reshape(-1, 2)
        h, w = self.shape
        seed_index = self.grid_index(sites)
        src = np.ones(h * w, np.uint8)
        src[seed_index] = 0
        _, labels = cv2.distanceTransformWithLabels(src.reshape(h, w), cv2.DIST_L2, 5,
                                                    labelType=cv2.DIST_LABEL_PIXEL)
        return Tessellation(sites, seed_index, src, labels)

    def centroids(self, sites: np.ndarray,
                  tessellation: "Tessellation | None" = None) -> tuple[np.ndarray, np.ndarray]:
        """Density-weighted centroid of each site's Voronoi cell inside the region.

        Parameters
        ----------
        sites : (S, 2) float array, pixels
        tessellation : Tessellation, optional
            :meth:`tessellate` of the same sites, if already computed (for example on
            another thread while this one did other work).

        Returns
        -------
        centroids : (S, 2) float array, pixels
            The site moved by its cell centroid's offset; the site itself where it has no
            cell in the region.
        has_cell : (S,) bool array
        """
        t = tessellation if tessellation is not None else self.tessellate(sites)
        sites = t.sites
        w = self.shape[1]
        seed_index = t.seed_index
        # DIST_LABEL_PIXEL gives every seed (zero) pixel a label of its own, 1 up to the
        # number of seed pixels, and a seed pixel is its own nearest: sum per label, then
        # give each site its seed pixel's sums (sites sharing a pixel share its cell).
        # Reading a site's label at its pixel costs a twentieth of searching for the pixel
        # among the sorted seed pixels.
        flat_labels = t.labels.ravel()
        # bincount would cast the int32 labels three times
        label = np.take(flat_labels, self._pixels).astype(np.intp)
        size = len(sites) + 1                       # at least the labels' count + 1
        site_label = np.take(flat_labels, seed_index)
        mass = np.bincount(label, self._weight, minlength=size)[site_label]
        cx = np.bincount(label, self._wx, minlength=size)[site_label]
        cy = np.bincount(label, self._wy, minlength=size)[site_label]
        has_cell = mass > 0
        # The cells are those of the seeds snapped to grid pixel centres.  Moving each true
        # site by its cell's offset from the snapped seed (rather than onto the centroid)
        # keeps sub-pixel motion alive; otherwise Lloyd iterations freeze once every
        # centroid falls in its own seed's grid pixel.
        r, c = np.divmod(seed_index, w)
        snapped_x = self.x0 + (c + 0.5) * self.step
        snapped_y = self.y0 + (r + 0.5) * self.step
        out = sites.copy()
        if self.metric is None:
            out[has_cell, 0] += cx[has_cell] / mass[has_cell] - snapped_x[has_cell]
            out[has_cell, 1] += cy[has_cell] / mass[has_cell] - snapped_y[has_cell]
            return out, has_cell
        # the offset is measured in the metric: back to image pixels
        move = np.column_stack([cx[has_cell] / mass[has_cell] - snapped_x[has_cell],
                                cy[has_cell] / mass[has_cell] - snapped_y[has_cell]])
        out[has_cell] += move @ self._inverse.T
        return out, has_cell


@dataclass(frozen=True)
class Tessellation:
    """Grid labels of one set of sites, from :meth:`VoronoiRaster.tessellate`."""

    sites: np.ndarray
    seed_index: np.ndarray
    src: np.ndarray
    labels: np.ndarray
