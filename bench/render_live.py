"""Render a live session over a rotated reference plane: ``python bench/render_live.py``.

The artist hatches the table of tests/data/coffee.png with the watcher running (strokes
drawn one at a time, ticks and the worker as in Blender); the reference plane is turned
30 degrees about Z and the Grease Pencil object 10 degrees.  Two Workbench renders: the
artist's view along the drawing plane's normal, where the suggestions sit over the table
they were inferred from, and a view from the side, where they lie on the drawing plane and
not on the turned reference.  Writes ``bench/renders/live_front.png``, ``live_top.png``
and the side-by-side ``docs/live_rotated.jpg``.
"""

from __future__ import annotations

import math
import os
import sys
import tempfile
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="autostroke-render-"))

import bpy  # noqa: E402
import mathutils  # noqa: E402

import autostroke_addon  # noqa: E402
from autostroke_addon import live  # noqa: E402
from core import Stroke  # noqa: E402
from fixtures.blender_scene import Artist, new_drawing, workbench  # noqa: E402

OUT = ROOT / "bench" / "renders"


def render(path: Path, location, rotation, scale: float) -> None:
    workbench(bpy, path, (960, 720), scale=scale, location=location, rotation=rotation)
    bpy.ops.render.render(write_still=True)


def main() -> None:
    import argparse

    argparse.ArgumentParser(description=(__doc__ or "").strip().splitlines()[0]).parse_args()
    OUT.mkdir(parents=True, exist_ok=True)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    autostroke_addon.register()
    obj, layer = new_drawing(bpy, materials=("Ink",))
    obj.data.materials[0].grease_pencil.color = (0.05, 0.03, 0.02, 1.0)
    bpy.ops.autostroke.set_reference(filepath=str(ROOT / "tests" / "data" / "coffee.png"))
    plane = obj.autostroke.reference
    plane.matrix_world = (mathutils.Matrix.Rotation(math.radians(30), 4, "Z")
                          @ plane.matrix_world)
    obj.rotation_euler = (0.0, 0.0, math.radians(10))
    bpy.context.view_layer.update()
    artist = Artist(bpy, obj).start()
    along = np.array([math.cos(0.35), math.sin(0.35)])
    across = np.array([-along[1], along[0]])
    for k in range(7):
        pts = np.array([298.0, 58.0]) + k * 6 * across + np.linspace(-5.5, 5.5, 8)[:, None] \
            * along
        artist.draw([Stroke(pts)], material_index=0)
        artist.tick()
    artist.settle()
    for lay in obj.data.layers:
        lay.use_lights = False
    n = artist.suggested()
    # the artist's view: along the drawing plane's normal (the object's local -Y side)
    rot = obj.matrix_world.to_quaternion()
    normal = rot @ mathutils.Vector((0, 1, 0))
    render(OUT / "live_front.png", obj.matrix_world.translation - 6 * normal,
           (rot @ mathutils.Euler((math.pi / 2, 0, 0)).to_quaternion()).to_euler(), 3.2)
    eye = mathutils.Vector((4.5, -4.0, 4.5))
    render(OUT / "live_top.png", eye, (-eye).to_track_quat("-Z", "Y").to_euler(), 3.6)
    front, top = cv2.imread(str(OUT / "live_front.png")), cv2.imread(str(OUT / "live_top.png"))
    sheet = np.hstack([front, np.full((front.shape[0], 16, 3), 255, np.uint8), top])
    for text, x in ((f"artist's view: {n} suggestions over the table", 12),
                    ("from the side: strokes on the drawing plane, reference turned 30 deg",
                     front.shape[1] + 28)):
        cv2.putText(sheet, text, (x, 32), cv2.FONT_HERSHEY_SIMPLEX, 0.8, (255, 255, 255), 2,
                    cv2.LINE_AA)
    cv2.imwrite(str(ROOT / "docs" / "live_rotated.jpg"), sheet,
                [cv2.IMWRITE_JPEG_QUALITY, 85])
    print(f"{n} suggestions; written bench/renders/live_front.png, live_top.png, "
          "docs/live_rotated.jpg")
    live.close_all()
    autostroke_addon.unregister()


if __name__ == "__main__":
    main()
