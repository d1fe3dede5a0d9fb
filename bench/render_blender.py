"""Render a headless autocomplete session with Workbench: ``python bench/render_blender.py``.

A Grease Pencil drawing over the reference plane: the artist stipples the square and
hatches the disk; the suggestion is rendered pending (tinted preview layer), then
accepted.  Writes ``bench/renders/blender_pending.png`` and ``blender_accepted.png``.
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="autostroke-render-"))

import bpy  # noqa: E402

import autostroke_addon  # noqa: E402
from core import Stroke  # noqa: E402
from fixtures.blender_scene import draw_strokes, hatch_disk, make_scene, workbench  # noqa: E402

OUT = ROOT / "bench" / "renders"


def setup_render(scene, path: Path) -> None:
    """The test scene's square reference, framed whole at 768 x 768."""
    workbench(bpy, path, (768, 768), scale=2.1)


def unlit_scene():
    """A fresh file with the add-on registered and the test scene, its layers unlit."""
    OUT.mkdir(parents=True, exist_ok=True)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    autostroke_addon.register()
    obj, layer, *_ = make_scene(bpy, Path(tempfile.mkdtemp()))
    for each in obj.data.layers:
        each.use_lights = False                   # strokes show their own colours
    return obj, layer


def main() -> None:
    import argparse

    argparse.ArgumentParser(description=(__doc__ or "").strip().splitlines()[0]).parse_args()
    obj, layer = unlit_scene()
    obj.data.materials[1].grease_pencil.color = (0.05, 0.05, 0.1, 1.0)
    dots = [Stroke([[165.0 + 6 * k, 110.0], [165.5 + 6 * k, 110.5]]) for k in range(6)]
    draw_strokes(obj, layer, dots)
    draw_strokes(obj, layer, hatch_disk())
    bpy.ops.autostroke.suggest()
    setup_render(bpy.context.scene, OUT / "blender_pending.png")
    bpy.ops.render.render(write_still=True)
    bpy.ops.autostroke.accept()
    bpy.context.scene.render.filepath = str(OUT / "blender_accepted.png")
    bpy.ops.render.render(write_still=True)
    print("written bench/renders/blender_pending.png, bench/renders/blender_accepted.png")
    autostroke_addon.unregister()


if __name__ == "__main__":
    main()
