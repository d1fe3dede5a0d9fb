"""Which unsupervised segmentation should give the default labels?

Run with ``python build.py bench segmentation``.  Scores each method on synthetic scenes
whose true regions are known (shaded, noisy shapes on a textured background): for every
true region, the IoU of the single segment that covers it best, averaged ("covering"),
and the fraction of segments smaller than 0.5% of the image (clutter).  Also times each
method on a 2048 x 2048 photograph.  Writes ``bench/results/segmentation.json``.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.machine import write_results  # noqa: E402
from core.analysis import graph_segmentation  # noqa: E402


def scene(seed: int, size: int = 384):
    """Shapes with shading and noise; returns (rgb float, list of true masks)."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[:size, :size] / size
    img = np.empty((size, size, 3))
    img[:] = rng.uniform(0.5, 0.9, 3)
    img *= (0.85 + 0.15 * xx)[:, :, None]                      # soft light gradient
    masks = []
    for _ in range(4):
        cx, cy, r = rng.uniform(0.2, 0.8), rng.uniform(0.2, 0.8), rng.uniform(0.08, 0.18)
        m = (xx - cx) ** 2 + ((yy - cy) * rng.uniform(0.7, 1.4)) ** 2 < r ** 2
        for prev in masks:
            prev &= ~m
        colour = rng.uniform(0.05, 0.95, 3)
        shade = 1.0 - 0.35 * np.clip(((xx - cx) + (yy - cy)) / r, -1, 1)   # round shading
        img[m] = (colour[None, :] * shade[m][:, None])
        masks.append(m)
    masks = [m for m in masks if m.sum() > 0.01 * size * size]
    background = ~np.any(masks, axis=0)
    masks.append(background)
    img += rng.normal(0, 0.03, img.shape)                      # sensor noise
    return np.clip(img, 0, 1).astype(np.float32), masks


def mean_shift(rgb: np.ndarray, max_side: int = 384) -> np.ndarray:
    h, w = rgb.shape[:2]
    scale = min(1.0, max_side / max(h, w))
    img = (rgb[:, :, ::-1] * 255).astype(np.uint8)
    if scale < 1:
        img = cv2.resize(img, (round(w * scale), round(h * scale)), interpolation=cv2.INTER_AREA)
    filtered = cv2.pyrMeanShiftFiltering(img, 8, 24)
    quant = (filtered // 24).astype(np.int32)
    key = (quant[..., 0] * 64 + quant[..., 1]) * 64 + quant[..., 2]
    labels = np.zeros(key.shape, np.int32)
    nxt = 0
    for value in np.unique(key):
        n, comp = cv2.connectedComponents((key == value).astype(np.uint8))
        labels[comp > 0] = comp[comp > 0] + nxt - 1
        nxt += n - 1
    if scale < 1:
        labels = cv2.resize(labels, (w, h), interpolation=cv2.INTER_NEAREST)
    return labels


def slic(rgb: np.ndarray, max_side: int = 384) -> np.ndarray:
    h, w = rgb.shape[:2]
    scale = min(1.0, max_side / max(h, w))
    img = (rgb[:, :, ::-1] * 255).astype(np.uint8)
    if scale < 1:
        img = cv2.resize(img, (round(w * scale), round(h * scale)), interpolation=cv2.INTER_AREA)
    sp = cv2.ximgproc.createSuperpixelSLIC(cv2.cvtColor(img, cv2.COLOR_BGR2Lab),
                                           cv2.ximgproc.SLICO, 32)
    sp.iterate(5)
    labels = sp.getLabels().astype(np.int32)
    if scale < 1:
        labels = cv2.resize(labels, (w, h), interpolation=cv2.INTER_NEAREST)
    return labels


METHODS = {
    "graph (k=400, default)": lambda rgb: graph_segmentation(rgb),
    "graph (k=1200)": lambda rgb: graph_segmentation(rgb, k=1200),
    "mean-shift + components": mean_shift,
    "SLIC superpixels": slic,
}


def covering(labels: np.ndarray, masks) -> float:
    scores = []
    for m in masks:
        ids, counts = np.unique(labels[m], return_counts=True)
        best = 0.0
        for i, c in zip(ids, counts):
            seg = labels == i
            best = max(best, c / (seg | m).sum())
        scores.append(best)
    return float(np.mean(scores))


def main() -> None:
    import argparse

    argparse.ArgumentParser(description=(__doc__ or "").strip().splitlines()[0]).parse_args()
    photo = cv2.imread(str(ROOT / "tests" / "data" / "chelsea.png"))[:, :, ::-1]
    big = cv2.resize(photo, (2048, 2048), interpolation=cv2.INTER_CUBIC).astype(np.float32) / 255
    results = {"methods": {}}
    for name, fn in METHODS.items():
        cov, clutter = [], []
        for seed in range(6):
            rgb, masks = scene(seed)
            labels = fn(rgb)
            cov.append(covering(labels, masks))
            _, counts = np.unique(labels, return_counts=True)
            clutter.append(float(np.mean(counts < 0.005 * labels.size)))
        fn(big)
        t0 = time.perf_counter()
        fn(big)
        seconds = time.perf_counter() - t0
        results["methods"][name] = {"covering_iou": float(np.mean(cov)),
                                    "small_segment_fraction": float(np.mean(clutter)),
                                    "seconds_2048": seconds}
        print(f"{name:26s} covering IoU {np.mean(cov):.3f}  small segments "
              f"{np.mean(clutter):.2f}  2048x2048 {seconds * 1e3:.0f} ms")
    write_results("segmentation", results)


if __name__ == "__main__":
    main()
