"""The reference image in the scene, and the mapping between stroke points and its pixels.

A reference is an image empty or an image plane (a mesh whose material shows an image, as
Blender's "Import Images as Planes" makes).  Stroke positions are layer-local; pixels are
x right, y down from the image file's top-left corner, as ``core`` expects.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["UnusableReference", "ReferenceMap", "image_of", "image_pixels"]


class UnusableReference(ValueError):
    """A reference that cannot be used, with a sentence saying what to do."""


def _matrix(m) -> np.ndarray:
    return np.array([list(row) for row in m], dtype=np.float64)


def image_of(obj):
    """The bpy image an image empty or an image plane shows, or None."""
    if obj is None:
        return None
    if obj.type == "EMPTY" and obj.empty_display_type == "IMAGE":
        return obj.data
    if obj.type == "MESH":
        for slot in obj.material_slots:
            mat = slot.material
            if mat is None or mat.node_tree is None:
                continue
            for node in mat.node_tree.nodes:
                if node.type == "TEX_IMAGE" and node.image is not None:
                    return node.image
    return None


def image_size(image) -> tuple[int, int]:
    """(W, H) of a bpy image, or UnusableReference when it has no pixels."""
    w, h = image.size
    if w == 0 or h == 0:
        raise UnusableReference(f"The reference image {image.name!r} has no pixels; "
                                "check that its file can be opened.")
    return int(w), int(h)


def image_pixels(image) -> np.ndarray:
    """(H, W, 4) float32 RGBA of a bpy image, row 0 at the top (as in the file)."""
    path = Path(image.filepath_from_user() if image.filepath else "")
    if image.source == "FILE" and image.filepath and not path.is_file() \
            and not image.packed_file:
        raise UnusableReference(f"The reference image file {str(path)!r} is missing; "
                                "relink it (Image > Replace) or pick another reference.")
    w, h = image_size(image)
    buf = np.empty(w * h * 4, np.float32)
    image.pixels.foreach_get(buf)
    return buf.reshape(h, w, 4)[::-1].copy()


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
        if obj.type == "EMPTY":
            # the image spans empty_display_size on its longer side, shifted by the offset
            s = obj.empty_display_size
            ox, oy = obj.empty_image_offset
            m = max(w, h)
            lo = np.array([ox * s * w / m, oy * s * h / m])
            hi = np.array([(ox + 1) * s * w / m, (oy + 1) * s * h / m])
        else:
            co = np.array([v.co[:] for v in obj.data.vertices], dtype=np.float64)
            if len(co) == 0:
                raise UnusableReference(f"The image plane {obj.name!r} has no vertices.")
            lo, hi = co[:, :2].min(axis=0), co[:, :2].max(axis=0)
            if np.any(hi - lo <= 0):
                raise UnusableReference(f"The image plane {obj.name!r} is flat in X or Y; "
                                        "make it with Import Images as Planes.")
        return cls((w, h), np.linalg.inv(world), world, lo, hi)

    def pixels_from_local(self, points: np.ndarray, local_to_world: np.ndarray
                          ) -> tuple[np.ndarray, np.ndarray]:
        """Layer-local points to reference pixels.

        Parameters
        ----------
        points : (N, 3) float array, layer-local
        local_to_world : (4, 4) object matrix_world @ layer matrix_local

        Returns
        -------
        pixels : (N, 2) float array (x right, y down)
        depth : (N,) float array, the distance in front of the reference plane (its local z)
        """
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        m = self.ref_from_world @ local_to_world
        ref = pts @ m[:3, :3].T + m[:3, 3]
        u = (ref[:, 0] - self.lo[0]) / (self.hi[0] - self.lo[0])
        v = (ref[:, 1] - self.lo[1]) / (self.hi[1] - self.lo[1])
        w, h = self.size
        return np.column_stack([u * w, (1.0 - v) * h]), ref[:, 2]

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
        hit = o[:3] + t * d
        pix, _ = self.pixels_from_local(hit[None], self.world_from_ref)
        return pix[0]

    def local_from_pixels(self, pixels: np.ndarray, depth, local_to_world: np.ndarray
                          ) -> np.ndarray:
        """Reference pixels (and a depth above the plane) back to layer-local points."""
        pix = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
        w, h = self.size
        u, v = pix[:, 0] / w, 1.0 - pix[:, 1] / h
        ref = np.column_stack([self.lo[0] + u * (self.hi[0] - self.lo[0]),
                               self.lo[1] + v * (self.hi[1] - self.lo[1]),
                               np.broadcast_to(np.asarray(depth, np.float64), (len(pix),)),
                               np.ones(len(pix))])
        m = np.linalg.inv(local_to_world) @ self.world_from_ref
        return (ref @ m.T)[:, :3]


def layer_to_world(obj, layer) -> np.ndarray:
    """(4, 4) layer-local -> world for a Grease Pencil object's layer."""
    return _matrix(obj.matrix_world) @ _matrix(layer.matrix_local)
