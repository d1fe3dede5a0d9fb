"""Tiny Grease Pencil scenes built by hand, in real Blender, for the add-on tests."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from autostroke_addon import gp_adapter as gpa
from autostroke_addon.reference_map import ReferenceMap, layer_to_world
from tests.scenes import hatch_row, regions_scene


def new_drawing(bpy, materials=("Ink", "Ink 2")):
    """An active Grease Pencil object "Drawing" with layer "Lines" keyed on frame 1."""
    gp = gpa.grease_pencil_data().new("Drawing")
    obj = bpy.data.objects.new("Drawing", gp)
    bpy.context.scene.collection.objects.link(obj)
    for name in materials:
        mat = bpy.data.materials.new(name)
        bpy.data.materials.create_gpencil_data(mat)
        gp.materials.append(mat)
    layer = gp.layers.new("Lines")
    layer.frames.new(1)
    bpy.context.scene.frame_set(1)
    bpy.context.view_layer.objects.active = obj
    return obj, layer


def make_scene(bpy, tmp_path: Path):
    """A GP object with a layer and frame 1, two materials, and a reference plane."""
    img, disk, square = regions_scene()
    path = tmp_path / "reference.png"
    cv2.imwrite(str(path), img[:, :, ::-1])
    obj, layer = new_drawing(bpy)
    result = bpy.ops.autostroke.set_reference(filepath=str(path))
    assert result == {"FINISHED"}
    return obj, layer, disk, square, path


def draw_strokes(obj, layer, pixel_strokes, *, material_index: int = 1, t0: float = 0.0):
    """Append strokes the way drawing does: positions, radius, opacity, colour, timing."""
    ref = ReferenceMap.from_object(obj.autostroke.reference)
    l2w = layer_to_world(obj, layer)
    drawing = layer.frames[0].drawing
    sizes = [len(s.points) for s in pixel_strokes]
    pix = np.concatenate([s.points for s in pixel_strokes])
    pos = ref.local_from_pixels(pix, -0.05, l2w)
    buf = gpa.StrokeBuffer(np.concatenate([[0], np.cumsum(sizes)]))
    n = len(pix)
    taper = np.concatenate([1.0 - 0.5 * np.abs(np.linspace(-1, 1, k)) for k in sizes])
    buf.point["position"] = ("FLOAT_VECTOR", pos.astype(np.float32))
    buf.point["radius"] = ("FLOAT", (0.004 * taper).astype(np.float32))
    buf.point["opacity"] = ("FLOAT", (0.6 + 0.4 * taper).astype(np.float32))
    buf.point["vertex_color"] = ("FLOAT_COLOR",
                                 np.tile(np.float32([0.1, 0.2, 0.3, 1.0]), (n, 1)))
    buf.point["delta_time"] = ("FLOAT", np.concatenate(
        [np.linspace(0, 0.2, k) for k in sizes]).astype(np.float32))
    buf.curve["init_time"] = ("FLOAT", (t0 + np.arange(len(sizes)) * 0.5).astype(np.float32))
    buf.curve["material_index"] = ("INT", np.full(len(sizes), material_index, np.int32))
    return gpa.append_strokes(drawing, buf)


def hatch_disk(n: int = 6):
    return hatch_row((80, 85), np.pi / 4, n, 6.0, 10)
