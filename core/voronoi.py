"""Density-weighted centroidal Voronoi step (the correction term), on a coarse raster."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .spatial import mask_box

__all__ = ["Tessellation", "VoronoiRaster"]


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

    Notes
    -----
    Working on a grid coarser than the image keeps one correction step near a millisecond for
    thousands of strokes; the centroid error this adds is a fraction of ``step``, far below
    the spacing.  Sites that fall in the same grid pixel share it: one of them gets the cell,
    the cell and move alike.
    """

    def __init__(self, region: np.ndarray, density, step: float):
        region = np.asarray(region, bool)
        if not region.any():
            raise ValueError("The region is empty; there is nothing to tessellate.")
        if not step > 0:
            raise ValueError(f"The Voronoi grid step must be positive, got {step}.")
        rows, cols = mask_box(region)
        self.step = float(step)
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

    def grid_index(self, points: np.ndarray) -> np.ndarray:
        """Flat grid index of the grid pixel under each point, clamped to the grid."""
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
        out[has_cell, 0] += cx[has_cell] / mass[has_cell] - snapped_x[has_cell]
        out[has_cell, 1] += cy[has_cell] / mass[has_cell] - snapped_y[has_cell]
        return out, has_cell


@dataclass(frozen=True)
class Tessellation:
    """Grid labels of one set of sites, from :meth:`VoronoiRaster.tessellate`."""

    sites: np.ndarray
    seed_index: np.ndarray
    src: np.ndarray
    labels: np.ndarray
