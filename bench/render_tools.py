"""Before and after renders of each editing tool (Workbench, headless).

``python bench/render_tools.py`` writes ``bench/renders/tools_*.png`` and a contact sheet
``bench/renders/tools_sheet.png``: the suggestion as inferred, then after scissors (new
region), expand, an orientation gesture, a batch fill of a label segment, and the
manual/autocompleted view.
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

import cv2

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="autostroke-tools-"))

import bpy  # noqa: E402

import autostroke_addon  # noqa: E402
from autostroke_addon import gp_adapter as gpa  # noqa: E402
from bench.render_blender import setup_render, unlit_scene  # noqa: E402
from bench.render_synthesis import contact_sheet  # noqa: E402
from fixtures.blender_scene import draw_strokes, hatch_disk  # noqa: E402

OUT = ROOT / "bench" / "renders"


def pts(points):
    return [{"name": "", "co": (float(x), float(y))} for x, y in points]


def main() -> None:
    import argparse

    argparse.ArgumentParser(description=(__doc__ or "").strip().splitlines()[0]).parse_args()
    obj, layer = unlit_scene()
    draw_strokes(obj, layer, hatch_disk())
    setup_render(bpy.context.scene, OUT / "tools_0.png")
    steps = [
        ("inferred", lambda: bpy.ops.autostroke.suggest()),
        ("scissors_new_square", lambda: bpy.ops.autostroke.edit_region(
            points=pts([(152, 62), (232, 62), (232, 202), (152, 202)]), mode="NEW")),
        ("scissors_add_disk", lambda: bpy.ops.autostroke.edit_region(points=pts(
            [(142, 102), (116, 148), (63, 148), (37, 102), (63, 56), (116, 56)]), mode="ADD")),
        ("expand_6px", lambda: bpy.ops.autostroke.expand_region(width=6.0)),
        ("gesture", lambda: bpy.ops.autostroke.bend_orientation(
            points=pts([(40, 70), (90, 110), (150, 100), (230, 160)]), radius=16.0)),
        ("accepted", lambda: bpy.ops.autostroke.accept()),
        ("kind_view", lambda: bpy.ops.autostroke.kind_view(enable=True)),
    ]
    tiles = []
    for i, (name, action) in enumerate(steps):
        action()
        path = OUT / f"tools_{i}_{name}.png"
        bpy.context.scene.render.filepath = str(path)
        bpy.ops.render.render(write_still=True)
        img = cv2.imread(str(path))
        cv2.rectangle(img, (0, 0), (img.shape[1], 30), (255, 255, 255), -1)
        cv2.putText(img, name.replace("_", " "), (8, 22), cv2.FONT_HERSHEY_SIMPLEX, 0.7,
                    (0, 0, 0), 1, cv2.LINE_AA)
        tiles.append(img)
    kinds = gpa.stroke_kinds(layer.frames[0].drawing)
    contact_sheet(tiles, OUT / "tools_sheet.png", columns=4, width=400)
    print(f"written bench/renders/tools_sheet.png ({len(kinds)} strokes on the layer)")
    autostroke_addon.unregister()


if __name__ == "__main__":
    main()
