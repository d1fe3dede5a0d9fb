"""Moving test sequences made from the shipped photographs, with exact per-frame masks.

Tests, benchmarks and render scripts import this module; nothing here is committed as
frames.  Every sequence is a deterministic function of its arguments: the same call gives
the same pixels.

The subject is an elliptical cut-out of the cat photograph (``chelsea.png``: tan fur, green
eyes) laid over the coffee photograph (``coffee.png``: wood, a red saucer, a white cup).
Its mask is the cut-out's own ellipse, moved by the same transform as its pixels, so the
masks are exact rather than segmented.  Four motions:

``"pan"``
    the camera slides across the composite (the whole picture moves, 1.5 px a frame);
``"zoom"``
    the camera zooms in on the cut-out, 1.0 to 1.3 times over the shot;
``"rotate"``
    the camera turns about the centre, half a degree a frame;
``"object"``
    the cut-out alone moves along an arc over a still background, turning a little.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

DATA = Path(__file__).resolve().parent / "data"
MOTIONS = ("pan", "zoom", "rotate", "object")


@dataclass
class MovingSequence:
    """A generated shot.

    Attributes
    ----------
    frames : list of (H, W, 3) uint8 arrays, RGB
    masks : list of (H, W) bool arrays, the subject's exact mask per frame
    transforms : (F, 2, 3) float array
        Per frame, the affine map from subject (cut-out) coordinates to frame pixels.
    motion : str
    first : int
        Frame number of ``frames[0]`` (Blender counts from 1).
    """

    frames: list
    masks: list
    transforms: np.ndarray
    motion: str
    first: int = 1

    @property
    def numbers(self) -> list[int]:
        return list(range(self.first, self.first + len(self.frames)))

    def frame(self, number: int) -> np.ndarray:
        """The RGB frame with Blender frame number ``number`` (a sequence reader)."""
        return self.frames[number - self.first]

    def mask(self, number: int) -> np.ndarray:
        return self.masks[number - self.first]

    def write_pngs(self, folder: Path, pattern: str = "frame_{:04d}.png") -> list[Path]:
        """Save the frames as numbered PNG files (what an image-sequence reference reads)."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        paths = []
        for n, rgb in zip(self.numbers, self.frames):
            path = folder / pattern.format(n)
            cv2.imwrite(str(path), rgb[:, :, ::-1])
            paths.append(path)
        return paths


def _photo(name: str) -> np.ndarray:
    bgr = cv2.imread(str(DATA / name), cv2.IMREAD_COLOR)
    if bgr is None:
        raise FileNotFoundError(DATA / name)
    return bgr[:, :, ::-1]


def _cutout(side: int) -> tuple[np.ndarray, np.ndarray]:
    """The cat's face as an ellipse: (side, side, 3) float RGB and its (side, side) alpha.

    The alpha is the ellipse drawn at 16x supersampling and averaged, so edges are soft like
    a photographed outline, and "inside" (alpha >= 0.5) is exact.
    """
    cat = _photo("chelsea.png")                         # 239 x 360
    crop = cat[10:230, 90:310]                           # the face, 220 x 220
    rgb = cv2.resize(crop, (side, side), interpolation=cv2.INTER_AREA).astype(np.float32)
    alpha = _ellipse_alpha(side, side, np.eye(2, 3) * 1.0)
    return rgb, alpha


def _ellipse_alpha(width: int, height: int, affine: np.ndarray, side: int | None = None
                   ) -> np.ndarray:
    """Coverage in [0, 1] of the cut-out's ellipse under ``affine`` on a width x height
    frame; the ellipse fills the cut-out square (centre (s/2, s/2), semi-axes 0.46 s and
    0.38 s, s = ``side`` or ``width``)."""
    s = float(side or width)
    inv = cv2.invertAffineTransform(affine)
    # pixel centres of a 4 x 4 grid inside each frame pixel
    sub = (np.arange(4) + 0.5) / 4.0
    yy, xx = np.mgrid[:height, :width].astype(np.float64)
    cover = np.zeros((height, width))
    for dy in sub:
        for dx in sub:
            x, y = xx + dx, yy + dy
            u = inv[0, 0] * x + inv[0, 1] * y + inv[0, 2]
            v = inv[1, 0] * x + inv[1, 1] * y + inv[1, 2]
            cover += (((u - s / 2) / (0.46 * s)) ** 2 + ((v - s / 2) / (0.38 * s)) ** 2) < 1
    return (cover / 16.0).astype(np.float32)


def _affine(scale: float, angle_deg: float, centre_from, centre_to) -> np.ndarray:
    """Scale and turn about ``centre_from`` (cut-out coords), landing at ``centre_to``."""
    a = np.radians(angle_deg)
    lin = scale * np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    t = np.asarray(centre_to, float) - lin @ np.asarray(centre_from, float)
    return np.hstack([lin, t[:, None]])


def moving_sequence(motion: str, n_frames: int = 48, size: int = 256,
                    first: int = 1) -> MovingSequence:
    """One of the four shots, ``n_frames`` frames of ``size`` x ``size`` pixels.

    The cut-out is about half the frame's side.  The background is the coffee photograph
    scaled to twice the frame's side (so a pan and a turn never show its edge); in
    ``"object"`` it stays still, otherwise it moves with the camera.
    """
    if motion not in MOTIONS:
        raise ValueError(f"motion must be one of {MOTIONS}, got {motion!r}")
    side = int(round(0.55 * size))
    fg, _ = _cutout(side)
    bg_side = 2 * size
    bg = cv2.resize(_photo("coffee.png"), (bg_side, int(round(bg_side * 240 / 360))),
                    interpolation=cv2.INTER_CUBIC).astype(np.float32)
    bg_centre = np.array([bg.shape[1] / 2, bg.shape[0] / 2])
    c = size / 2.0
    frames, masks, transforms = [], [], []
    for k in range(n_frames):
        t = k / max(n_frames - 1, 1)
        if motion == "pan":
            # camera moves right and a little down: content moves left and up
            shift = np.array([-1.5 * k + 0.75 * (n_frames - 1), -0.4 * k])
            cam = _affine(1.0, 0.0, (0, 0), shift)                 # background -> frame
            obj = _affine(1.0, 0.0, (side / 2, side / 2), np.array([c, c]) + shift)
        elif motion == "zoom":
            s = 1.0 + 0.3 * t
            cam = _affine(s, 0.0, (c, c), (c, c))
            obj = _affine(s, 0.0, (side / 2, side / 2), (c, c))
        elif motion == "rotate":
            ang = 0.5 * k
            cam = _affine(1.0, ang, (c, c), (c, c))
            obj = _affine(1.0, ang, (side / 2, side / 2), (c, c))
        else:                                                      # object
            cam = _affine(1.0, 0.0, (0, 0), (0, 0))
            theta = np.pi * (0.15 + 0.5 * t)
            centre = np.array([c, c]) + 0.18 * size * np.array([np.cos(theta) * 1.4,
                                                                 -np.sin(theta) + 0.5])
            obj = _affine(1.0, 12.0 * t - 6.0, (side / 2, side / 2), centre)
        # background: its centre sits at the frame centre before the camera transform
        bg_to_frame = cam @ np.vstack([_affine(1.0, 0.0, bg_centre, (c, c)), [0, 0, 1]])
        back = cv2.warpAffine(bg, bg_to_frame, (size, size), flags=cv2.INTER_LINEAR,
                              borderMode=cv2.BORDER_REFLECT)
        front = cv2.warpAffine(fg, obj, (size, size), flags=cv2.INTER_LINEAR,
                               borderMode=cv2.BORDER_REPLICATE)
        alpha = _ellipse_alpha(size, size, obj, side)
        rgb = front * alpha[:, :, None] + back * (1.0 - alpha[:, :, None])
        frames.append(np.clip(np.round(rgb), 0, 255).astype(np.uint8))
        masks.append(alpha >= 0.5)
        transforms.append(obj)
    return MovingSequence(frames, masks, np.array(transforms), motion, first)


def iou(a: np.ndarray, b: np.ndarray) -> float:
    """Intersection over union of two boolean masks (1.0 for two empty masks)."""
    union = np.logical_or(a, b).sum()
    return 1.0 if union == 0 else float(np.logical_and(a, b).sum() / union)


def largest_hole(centroids: np.ndarray, region: np.ndarray, spacing: float) -> float:
    """Radius of the largest empty disk in ``region``, in units of ``spacing``.

    The disk is centred on a region pixel at least half a spacing in from the outline
    (strokes sit about that far in), and empty means no stroke centroid inside.
    """
    marks = np.ones(region.shape, np.uint8)
    pts = np.floor(np.asarray(centroids)).astype(np.int64)
    on = (pts[:, 0] >= 0) & (pts[:, 0] < region.shape[1]) & (pts[:, 1] >= 0) \
        & (pts[:, 1] < region.shape[0])
    marks[pts[on, 1], pts[on, 0]] = 0
    dist = cv2.distanceTransform(marks, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    deep = cv2.distanceTransform(region.astype(np.uint8), cv2.DIST_L2, 5) > 0.5 * spacing
    return float(dist[deep].max() / spacing) if deep.any() else 0.0


def hatch_style(seq: MovingSequence, spacing: float = 7.0, seed: int = 0):
    """A 12-stroke hatch drawn on the cut-out in the shot's first frame, and its batch
    fill of the cut-out's exact mask: the :class:`core.animation.Style` to carry."""
    from core import FillParams
    from core.animation import Style
    from core.sequence import reference_from_pixels
    from tests.scenes import hatch_row

    size = seq.frames[0].shape[0]
    centre = seq.transforms[0] @ np.array([0.27 * size, 0.27 * size, 1.0])
    exemplar = hatch_row((centre[0] - 25 * size / 256, centre[1] - 15 * size / 256), 0.7,
                         12, spacing, 1.75 * spacing)
    ref = reference_from_pixels(seq.frame(seq.first))
    return Style.from_fill(seq.first, exemplar, ref, seq.mask(seq.first),
                           FillParams(spacing), seed=seed)


def motion_between(seq: MovingSequence, a: int, b: int) -> np.ndarray:
    """(2, 3) affine map taking the subject's points on frame ``a`` to frame ``b``."""
    ta = np.vstack([seq.transforms[a - seq.first], [0, 0, 1]])
    tb = seq.transforms[b - seq.first]
    return tb @ np.linalg.inv(ta)


def measure_carry(seq: MovingSequence, results, style) -> list[dict]:
    """Per result frame: what issue 13 measures.

    ``strokes`` count; ``iou`` of the frame's region with the exact mask; ``inside``, the
    fraction of stroke centroids in the frame's region; ``spacing``, the median
    nearest-neighbour distance over the style's spacing; ``hole``, :func:`largest_hole`;
    and against the previous result frame, ``persistence`` (fraction of this frame's
    strokes within half a spacing of a stroke of that frame moved by the exact motion)
    and ``reused`` (fraction of this frame's stroke ids present there).  On the source
    frame the artist's exemplar strokes count among the strokes.
    """
    from scipy.spatial import cKDTree

    spacing = style.params.spacing
    ex_c = np.array([s.centroid for s in style.exemplar])
    out, prev = [], None
    for r in results:
        cents = np.array([s.centroid for s in r.strokes]).reshape(-1, 2)
        ids = np.asarray(r.ids)
        if r.frame == style.frame:
            cents = np.concatenate([cents, ex_c])
            ids = np.concatenate([ids, np.arange(len(ex_c))])
        h, w = r.region.shape
        rows = np.clip(np.floor(cents[:, 1]).astype(int), 0, h - 1)
        cols = np.clip(np.floor(cents[:, 0]).astype(int), 0, w - 1)
        nn = cKDTree(cents).query(cents, k=2)[0][:, 1]
        m = {"frame": r.frame, "strokes": len(cents),
             "iou": iou(r.region, seq.mask(r.frame)),
             "inside": float(r.region[rows, cols].mean()),
             "spacing": float(np.median(nn) / spacing),
             "hole": largest_hole(cents, r.region, spacing)}
        if prev is not None:
            p_frame, p_cents, p_ids = prev
            a = motion_between(seq, p_frame, r.frame)
            moved = p_cents @ a[:, :2].T + a[:, 2]
            m["persistence"] = float(np.mean(cKDTree(moved).query(cents)[0] < 0.5 * spacing))
            m["reused"] = float(np.isin(ids[ids >= 0], p_ids[p_ids >= 0]).sum() / len(ids))
        out.append(m)
        prev = (r.frame, cents, ids)
    return out
