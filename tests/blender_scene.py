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


def draw_strokes(obj, layer, pixel_strokes, *, material_index: int = 1, t0: float = 0.0,
                 drawing=None):
    """Append strokes the way drawing does: positions, radius, opacity, colour, timing.

    The strokes lie on the layer's drawing plane (layer-local y = 0) over the given
    reference pixels, seen along the plane's normal; they go into ``drawing`` or the
    drawing the layer shows at the current frame.
    """
    import bpy

    ref = ReferenceMap.from_object(obj.autostroke.reference)
    l2w = layer_to_world(obj, layer)
    if drawing is None:
        drawing = gpa.drawing_at(layer, bpy.context.scene.frame_current)
    sizes = [len(s.points) for s in pixel_strokes]
    pix = np.concatenate([s.points for s in pixel_strokes])
    pos = ref.local_from_pixels(pix, 0.0, l2w)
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


def reopen(bpy, path, name: str = "Drawing"):
    """Save the file to ``path``, start from an empty one, open it again: the object
    ``name``, active, as an artist finds it after reopening."""
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.wm.open_mainfile(filepath=str(path))
    obj = bpy.data.objects[name]
    bpy.context.view_layer.objects.active = obj
    return obj


class Artist:
    """Drives the add-on the way an artist does, through the watcher's own path.

    ``start()`` is what the modal's invoke does; ``settle()`` runs watcher ticks (the
    modal's TIMER branch) while the worker computes, until nothing is queued.
    """

    def __init__(self, bpy, obj):
        self.bpy = bpy
        self.obj_name = obj.name

    @property
    def obj(self):
        return self.bpy.data.objects[self.obj_name]      # re-fetched: undo replaces IDs

    @property
    def frame(self) -> int:
        return self.bpy.context.scene.frame_current

    def start(self):
        from autostroke_addon import actions

        actions.start_watching(self.obj)
        return self

    def layer(self, name=None):
        layers = self.obj.data.layers
        return layers.active if name is None else layers[name]

    def draw(self, strokes, layer=None, **kwargs):
        """Draw on the active layer (or ``layer``) at the current frame; Blender then
        evaluates the depsgraph, as after every real stroke."""
        layer = self.layer(layer)
        draw_strokes(self.obj, layer, strokes, **kwargs)
        self.bpy.context.view_layer.update()

    def tick(self) -> str:
        from autostroke_addon import actions

        return actions.watch_step(self.obj, self.frame)

    def settle(self, timeout: float = 60.0) -> str:
        import time

        from autostroke_addon import live

        deadline = time.time() + timeout
        status = self.tick()
        while time.time() < deadline:
            ctl = live.existing_controller(self.obj)
            if ctl is None or not ctl.jobs:
                return self.tick()
            time.sleep(0.01)
            status = self.tick()
        raise AssertionError(f"the worker did not finish within {timeout} s ({status})")

    def preview(self, layer=None):
        """The preview drawing shown with ``layer`` at the current frame, or None."""
        from autostroke_addon.live import preview_layer_name

        layer = self.layer(layer)
        p = self.obj.data.layers.get(preview_layer_name(layer.name))
        if p is None:
            return None
        shown = p.get_frame_at(self.frame)
        return shown.drawing if shown is not None else None

    def suggested(self, layer=None) -> int:
        d = self.preview(layer)
        return 0 if d is None else gpa.stroke_count(d)

    def status(self) -> dict:
        from autostroke_addon import actions

        return actions.panel_status(self.obj, self.frame)
