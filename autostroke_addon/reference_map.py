"""The reference image in the scene, and the mapping between stroke points and its pixels.

A reference is an image empty or an image plane (a mesh whose material shows an image, as
Blender's "Import Images as Planes" makes).  Stroke positions are layer-local; pixels are
x right, y down from the image file's top-left corner, as ``core`` expects.

The artist draws on a drawing plane (the layer's local X-Z plane, Blender's "Front" drawing
plane, at some depth) and sees the reference behind it.  A stroke point's pixel is the one
on the line of sight through the point: along the view direction when a view is known, and
along the drawing plane's normal otherwise.  Suggestions go back along the same line onto
the drawing plane, so they lie where the artist draws for any rotation of the reference
plane, the Grease Pencil object or its layer.

This module imports no bpy: the mapping is plain numpy, tested without Blender.
"""

from __future__ import annotations

from dataclasses import dataclass
import os
from pathlib import Path

import numpy as np

from ._core import sequence_frame

__all__ = ["UnusableReference", "ReferenceMap", "analysis_size", "fitted", "read_fitted",
           "image_file", "image_of", "image_pixels", "image_size", "image_user_of",
           "layer_to_world", "layer_transform", "map_key", "sequence_frame", "frame_path",
           "frame_settings"]

PARALLEL_TOLERANCE = 1e-6
"""|cos| between a line of sight and a plane below which the two count as parallel."""


class UnusableReference(ValueError):
    """A reference that cannot be used, with a sentence saying what to do."""


def _matrix(m) -> np.ndarray:
    return np.array([list(row) for row in m], dtype=np.float64)


def _image_node(obj):
    """The first image texture node with an image in an image plane's materials."""
    for slot in obj.material_slots:
        mat = slot.material
        if mat is None or mat.node_tree is None:
            continue
        for node in mat.node_tree.nodes:
            if node.type == "TEX_IMAGE" and node.image is not None:
                return node
    return None


def image_of(obj):
    """The bpy image an image empty or an image plane shows, or None."""
    if obj is None:
        return None
    if obj.type == "EMPTY" and obj.empty_display_type == "IMAGE":
        return obj.data
    node = _image_node(obj) if obj.type == "MESH" else None
    return node.image if node is not None else None


def image_user_of(obj):
    """The image user (sequence or movie frame settings) of an image empty or plane."""
    if obj is None:
        return None
    if obj.type == "EMPTY":
        return obj.image_user
    node = _image_node(obj) if obj.type == "MESH" else None
    return node.image_user if node is not None else None


def frame_settings(ref_obj, image) -> tuple:
    """(start, offset, duration, cyclic) of the reference's image user, for
    :func:`sequence_frame` (the duration the image's own when the user's is 0)."""
    user = image_user_of(ref_obj)
    return (user.frame_start, user.frame_offset, user.frame_duration or image.frame_duration,
            user.use_cyclic)


def frame_path(path, frame: int) -> Path:
    """The file of ``frame`` in an image sequence whose files are numbered like ``path``
    (the last run of digits in the file name, zero-padded to its width)."""
    path = Path(path)
    m = _frame_number(path)
    if m is None:
        raise UnusableReference(f"The image sequence file {path.name!r} has no frame number "
                                "in its name; name the files like frame_0001.png.")
    digits = str(int(frame)).zfill(len(m.group()))
    return path.with_name(path.stem[:m.start()] + digits + path.stem[m.end():] + path.suffix)


_FILE_SIZES: dict = {}


def _file_size(image) -> tuple[int, int]:
    """(W, H) of a sequence's or movie's frames, read from its file (Blender loads them
    only for a viewport or a render, so a headless Blender reports 0 x 0)."""
    import bpy
    import cv2

    path = Path(bpy.path.abspath(image.filepath, library=image.library))
    key = (str(path), path.stat().st_mtime if path.is_file() else None)
    if key not in _FILE_SIZES:
        size = (0, 0)
        if path.is_file() and image.source == "MOVIE":
            capture = cv2.VideoCapture(str(path))
            size = (int(capture.get(cv2.CAP_PROP_FRAME_WIDTH)),
                    int(capture.get(cv2.CAP_PROP_FRAME_HEIGHT)))
            capture.release()
        else:
            # a sequence's frames share a size: the first of its files that is there
            # (the one the image names may be gone while the frames drawn on are not)
            for candidate in [path, *_sequence_files(path)]:
                data = cv2.imread(str(candidate), cv2.IMREAD_UNCHANGED) \
                    if candidate.is_file() else None
                if data is not None:
                    size = (data.shape[1], data.shape[0])
                    break
        _FILE_SIZES[key] = size
    return _FILE_SIZES[key]


def image_size(image) -> tuple[int, int]:
    """(W, H) of a bpy image, or UnusableReference when it has no pixels."""
    w, h = image.size
    if (w == 0 or h == 0) and image.source in ("SEQUENCE", "MOVIE"):
        w, h = _file_size(image)
    if (w == 0 or h == 0) and image.source == "FILE" and image.filepath \
            and image.packed_file is None and not Path(image.filepath_from_user()).is_file():
        raise UnusableReference(f"The reference image file {image.filepath_from_user()!r} is "
                                "missing; relink it (Image > Replace) or pick another "
                                "reference.")
    if w == 0 or h == 0:
        raise UnusableReference(f"The reference image {image.name!r} has no pixels; "
                                "check that its file is an image Blender can open.")
    return int(w), int(h)


def _frame_number(path: Path):
    """The match of a sequence file's frame number: the last run of digits in its stem."""
    import re

    match = list(re.finditer(r"\d+", path.stem))
    return match[-1] if match else None


def _sequence_files(path: Path) -> list[Path]:
    """Files numbered like ``path`` in its folder (an image sequence's), in order."""
    import re

    m = _frame_number(path)
    if m is None or not path.parent.is_dir():
        return []
    pattern = re.compile(re.escape(path.stem[:m.start()]) + r"\d+" +
                         re.escape(path.stem[m.end():] + path.suffix) + "$")
    return sorted(p for p in path.parent.iterdir() if pattern.match(p.name))


def image_file(image) -> Path | None:
    """The file a still image was loaded from, when reading that file gives its pixels.

    None for packed, generated, edited (dirty) or missing images, and for sequences and
    movies: those are read through Blender.
    """
    if image.source != "FILE" or not image.filepath or image.packed_file is not None \
            or image.is_dirty:
        return None
    # normalised: a file saved elsewhere holds the path relative to it ("//../plate.png")
    path = Path(os.path.normpath(image.filepath_from_user()))
    return path if path.is_file() else None


def image_pixels(image) -> np.ndarray:
    """(H, W, 4) RGBA of a bpy image, row 0 at the top (as in the file): uint8 for an 8-bit
    image (its float pixels are its bytes over 255, so they round back exactly, and the
    reference keeps 3 bytes a pixel instead of 12), float32 for a float one."""
    path = Path(image.filepath_from_user() if image.filepath else "")
    if image.source == "FILE" and image.filepath and not path.is_file() \
            and not image.packed_file:
        raise UnusableReference(f"The reference image file {str(path)!r} is missing; "
                                "relink it (Image > Replace) or pick another reference.")
    w, h = image_size(image)
    buf = np.empty(w * h * 4, np.float32)
    image.pixels.foreach_get(buf)
    rgba = buf.reshape(h, w, 4)[::-1]
    if not image.is_float:
        return np.rint(rgba * np.float32(255)).astype(np.uint8)
    return rgba.copy()


def _rectangle(obj, w: int, h: int) -> tuple[np.ndarray, np.ndarray]:
    """The image's rectangle (lo, hi) in the reference object's local XY plane."""
    if obj.type == "EMPTY":
        # the image spans empty_display_size on its longer side, shifted by the offset
        s = obj.empty_display_size
        ox, oy = obj.empty_image_offset
        m = max(w, h)
        return (np.array([ox * s * w / m, oy * s * h / m]),
                np.array([(ox + 1) * s * w / m, (oy + 1) * s * h / m]))
    verts = obj.data.vertices
    if len(verts) == 0:
        raise UnusableReference(f"The image plane {obj.name!r} has no vertices.")
    co = np.empty(len(verts) * 3)
    verts.foreach_get("co", co)
    co = co.reshape(-1, 3)
    lo, hi = co[:, :2].min(axis=0), co[:, :2].max(axis=0)
    if np.any(hi - lo <= 0):
        raise UnusableReference(f"The image plane {obj.name!r} is flat in X or Y; "
                                "make it with Import Images as Planes.")
    return lo, hi


def map_key(obj) -> tuple:
    """What a :class:`ReferenceMap` depends on, cheap to read every tick."""
    image = image_of(obj)
    data = obj.data if obj.type == "MESH" else None
    return (obj.name, tuple(np.asarray(obj.matrix_world, np.float64).ravel()),
            None if image is None else (image.name, image.source, tuple(image.size)),
            None if data is None else (data.name, len(data.vertices)),
            (obj.empty_display_size, tuple(obj.empty_image_offset))
            if obj.type == "EMPTY" else None)


def analysis_size(width: int, height: int) -> tuple[int, int]:
    """(W, H) of the pixel grid a reference is analysed on: its own, or, past
    ``core.limits``' largest reference, scaled down to fit it (same aspect).

    Every pixel coordinate of the add-on is on this grid, so a 24-megapixel photograph is
    used at 16.8 megapixels instead of being refused.
    """
    from ._core import MAX_REFERENCE_PIXELS, MAX_REFERENCE_SIDE

    w, h = int(width), int(height)
    scale = min(1.0, (MAX_REFERENCE_PIXELS / max(w * h, 1)) ** 0.5,
                MAX_REFERENCE_SIDE / max(w, h, 1))
    if scale >= 1.0:
        return w, h
    return max(1, int(w * scale)), max(1, int(h * scale))


def fitted(rgb: np.ndarray) -> np.ndarray:
    """``rgb`` resized to :func:`analysis_size` (unchanged when it fits)."""
    import cv2

    h, w = rgb.shape[:2]
    size = analysis_size(w, h)
    if size == (w, h):
        return rgb
    return cv2.resize(rgb, size, interpolation=cv2.INTER_AREA)


def read_fitted(path) -> np.ndarray:
    """An image file as (H, W, 3 or 4) RGB(A), on the analysis grid."""
    import cv2

    try:
        data = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    except cv2.error as exc:      # a codec switched off (OpenEXR read before core set it)
        raise UnusableReference(f"OpenCV could not read {str(path)!r} ({exc.err}); save it "
                                "as PNG, TIFF or JPEG.") from exc
    if data is None:
        raise UnusableReference(f"OpenCV could not read {str(path)!r} as an image; save "
                                "it as PNG or JPEG.")
    if data.ndim == 2:
        data = np.repeat(data[:, :, None], 3, axis=2)
    elif data.shape[2] == 4:
        data = data[:, :, [2, 1, 0, 3]]
    else:
        data = data[:, :, 2::-1]
    return fitted(np.ascontiguousarray(data))


def layer_transform(layer) -> np.ndarray:
    """(4, 4) the layer's own transform (its translation, rotation and scale)."""
    return _matrix(layer.matrix_local)


def layer_to_world(obj, layer) -> np.ndarray:
    """(4, 4) layer-local -> world for a Grease Pencil object's layer."""
    return _matrix(obj.matrix_world) @ _matrix(layer.matrix_local)


def _unit(v) -> np.ndarray:
    v = np.asarray(v, np.float64).reshape(3)
    n = np.linalg.norm(v)
    if not np.isfinite(n) or n == 0:
        raise UnusableReference("The view direction is zero; look at the drawing from a "
                                "3D view.")
    return v / n


@dataclass
class ReferenceMap:
    """Maps points between a Grease Pencil layer's local space and reference pixels.

    Attributes
    ----------
    size : (W, H) pixels
    ref_from_world : (4, 4) world -> reference-object local
    world_from_ref : (4, 4)
    lo, hi : (2,) the image's rectangle in the reference object's local XY plane
    """

    size: tuple[int, int]
    ref_from_world: np.ndarray
    world_from_ref: np.ndarray
    lo: np.ndarray
    hi: np.ndarray

    @classmethod
    def from_object(cls, obj) -> "ReferenceMap":
        image = image_of(obj)
        if image is None:
            raise UnusableReference(f"{obj.name!r} is neither an image empty nor an image "
                                    "plane; set an image as the reference.")
        w, h = image_size(image)
        world = _matrix(obj.matrix_world)
        lo, hi = _rectangle(obj, w, h)
        w, h = analysis_size(w, h)
        if abs(np.linalg.det(world[:3, :3])) < 1e-12:
            raise UnusableReference(f"The reference {obj.name!r} has zero scale; give it "
                                    "a size.")
        return cls((w, h), np.linalg.inv(world), world, lo, hi)

    # ---- lines of sight --------------------------------------------------------------
    @staticmethod
    def plane_normal(local_to_world: np.ndarray) -> np.ndarray:
        """(3,) world unit normal of the layer's drawing plane (its local Y axis)."""
        m = np.asarray(local_to_world, np.float64)[:3, :3]
        return _unit(np.linalg.inv(m).T @ np.array([0.0, 1.0, 0.0]))

    def _sight(self, world: np.ndarray, local_to_world, sight, eye) -> np.ndarray:
        """(N, 3) world directions of the lines of sight through ``world`` points."""
        if eye is not None:
            d = world - np.asarray(eye, np.float64).reshape(1, 3)
            return d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-300)
        d = self.plane_normal(local_to_world) if sight is None else _unit(sight)
        return np.broadcast_to(d, world.shape)

    def pixels_from_local(self, points: np.ndarray, local_to_world: np.ndarray, *,
                          sight=None, eye=None) -> tuple[np.ndarray, np.ndarray]:
        """Layer-local points to the reference pixels seen behind them.

        Parameters
        ----------
        points : (N, 3) float array, layer-local
        local_to_world : (4, 4) object matrix_world @ layer matrix_local
        sight : (3,) world direction of an orthographic view, optional
            None: along the drawing plane's normal.
        eye : (3,) world position of a perspective view's eye, optional

        Returns
        -------
        pixels : (N, 2) float array (x right, y down); NaN where the line of sight runs
            parallel to the reference plane
        plane_y : (N,) float array, each point's layer-local y (its drawing plane)
        """
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        l2w = np.asarray(local_to_world, np.float64)
        # a point stored as NaN or infinite (broken data) maps to NaN, as a parallel line
        # of sight does; the strokes' conversion then leaves its stroke out
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            world = pts @ l2w[:3, :3].T + l2w[:3, 3]
            d = self._sight(world, l2w, sight, eye)
            o = world @ self.ref_from_world[:3, :3].T + self.ref_from_world[:3, 3]
            dr = d @ self.ref_from_world[:3, :3].T
            t = np.where(np.abs(dr[:, 2]) > PARALLEL_TOLERANCE, -o[:, 2] / dr[:, 2], np.nan)
            hit = o[:, :2] + t[:, None] * dr[:, :2]
            return self._pixels_from_plane(hit), pts[:, 1].copy()

    def local_from_pixels(self, pixels: np.ndarray, plane_y, local_to_world: np.ndarray, *,
                          sight=None, eye=None) -> np.ndarray:
        """Reference pixels to the layer-local points on the drawing plane in front of them.

        ``plane_y`` is the drawing plane's layer-local y (a float or one per pixel);
        ``sight`` and ``eye`` as in :meth:`pixels_from_local`.  Returns (N, 3) points,
        NaN where the line of sight runs parallel to the drawing plane.
        """
        pix = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
        w, h = self.size
        u, v = pix[:, 0] / w, 1.0 - pix[:, 1] / h
        ref = np.column_stack([self.lo[0] + u * (self.hi[0] - self.lo[0]),
                               self.lo[1] + v * (self.hi[1] - self.lo[1]),
                               np.zeros(len(pix))])
        world = ref @ self.world_from_ref[:3, :3].T + self.world_from_ref[:3, 3]
        l2w = np.asarray(local_to_world, np.float64)
        d = self._sight(world, l2w, sight, eye)
        w2l = np.linalg.inv(l2w)
        q = world @ w2l[:3, :3].T + w2l[:3, 3]
        dl = d @ w2l[:3, :3].T
        y = np.broadcast_to(np.asarray(plane_y, np.float64), (len(pix),))
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(np.abs(dl[:, 1]) > PARALLEL_TOLERANCE * np.linalg.norm(dl, axis=1),
                         (y - q[:, 1]) / dl[:, 1], np.nan)
        return q + t[:, None] * dl

    def pixel_from_ray(self, origin, direction) -> np.ndarray | None:
        """Where a world-space ray (a mouse ray) meets the reference plane, in pixels.

        Returns (2,) pixels, or None when the ray runs parallel to the plane or points
        away from it.
        """
        o = self.ref_from_world @ np.array([*origin, 1.0])
        d = self.ref_from_world[:3, :3] @ np.asarray(direction, np.float64)
        if abs(d[2]) < 1e-12:
            return None
        t = -o[2] / d[2]
        if t < 0:
            return None
        hit = o[:2] + t * d[:2]
        return self._pixels_from_plane(hit[None])[0]

    def world_from_pixels(self, pixels: np.ndarray) -> np.ndarray:
        """(N, 3) world points of reference pixels on the reference plane itself."""
        pix = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
        w, h = self.size
        u, v = pix[:, 0] / w, 1.0 - pix[:, 1] / h
        ref = np.column_stack([self.lo[0] + u * (self.hi[0] - self.lo[0]),
                               self.lo[1] + v * (self.hi[1] - self.lo[1]), np.zeros(len(pix))])
        return ref @ self.world_from_ref[:3, :3].T + self.world_from_ref[:3, 3]

    def _pixels_from_plane(self, xy: np.ndarray) -> np.ndarray:
        w, h = self.size
        u = (xy[:, 0] - self.lo[0]) / (self.hi[0] - self.lo[0])
        v = (xy[:, 1] - self.lo[1]) / (self.hi[1] - self.lo[1])
        return np.column_stack([u * w, (1.0 - v) * h])
