"""The demo: a scripted drawing session through the real add-on, headless.

Run with ``python build.py demo``.  Replays ``demo/session.json`` (an artist hatching and
stippling over ``tests/data/coffee.png``) stroke by stroke through the add-on's watcher
step, accepts each region's suggestion as an artist would, and writes to
``demo_output/``: the ``.blend``, a Workbench render of the drawing over the reference,
a render with manual strokes black and autocompleted ones red, and ``summary.json``.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="autostroke-demo-"))

import bpy  # noqa: E402

import autostroke_addon  # noqa: E402
from autostroke_addon import gp_adapter as gpa  # noqa: E402
from autostroke_addon import actions  # noqa: E402
from autostroke_addon.reference_map import ReferenceMap, layer_to_world  # noqa: E402
from fixtures.blender_scene import new_drawing, workbench  # noqa: E402

OUT = ROOT / "demo_output"
INK = (0.08, 0.06, 0.05, 1.0)


def new_scene(reference: Path):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    obj, layer = new_drawing(bpy, materials=("Ink",))
    obj.data.materials[0].grease_pencil.color = INK
    layer.use_lights = False
    result = bpy.ops.autostroke.set_reference(filepath=str(reference))
    if result != {"FINISHED"}:
        raise SystemExit("demo: could not set the reference image")
    return obj, layer


def draw(obj, layer, record) -> None:
    """Append one recorded stroke the way drawing does (radius from pen pressure)."""
    mapping = ReferenceMap.from_object(obj.autostroke.reference)
    pts = np.asarray(record["points"], float)
    n = len(pts)
    buf = gpa.StrokeBuffer(np.array([0, n]))
    buf.point["position"] = ("FLOAT_VECTOR", mapping.local_from_pixels(
        pts, -0.01, layer_to_world(obj, layer)).astype(np.float32))
    buf.point["radius"] = ("FLOAT", 0.006 * np.asarray(record["pressure"], np.float32))
    buf.point["opacity"] = ("FLOAT", np.ones(n, np.float32))
    buf.point["vertex_color"] = ("FLOAT_COLOR", np.tile(np.float32(INK), (n, 1)))
    buf.point["delta_time"] = ("FLOAT", np.asarray(record["delta_time"], np.float32))
    buf.curve["init_time"] = ("FLOAT", np.float32([record["start_time"]]))
    buf.curve["material_index"] = ("INT", np.int32([0]))
    gpa.append_strokes(layer.frames[0].drawing, buf)


def render(path: Path, aspect: float, world=(0.05, 0.05, 0.05)) -> None:
    """The reference framed whole, 1080 pixels wide."""
    workbench(bpy, path, (1080, round(1080 / aspect)), scale=2.0 * aspect * 1.02, world=world)
    bpy.ops.render.render(write_still=True)


def main() -> None:
    OUT.mkdir(exist_ok=True)
    session = json.loads((ROOT / "demo" / "session.json").read_text())
    reference = ROOT / session["reference"]
    autostroke_addon.register()
    obj, layer = new_scene(reference)
    ctx = bpy.context
    records = session["strokes"]
    suggestion_ms, accepted = [], 0
    for i, record in enumerate(records):
        draw(obj, layer, record)
        t0 = time.perf_counter()
        frame = ctx.scene.frame_current
        actions.watch_step(obj, frame, wait=True)     # the watcher's step, results written
        suggested = actions.panel_status(obj, frame)["suggested"]
        if suggested:
            suggestion_ms.append(1e3 * (time.perf_counter() - t0))
        last_of_region = i + 1 == len(records) or records[i + 1]["region"] != record["region"]
        if last_of_region and suggested:
            accepted += actions.accept(obj, frame)
            actions.watch_step(obj, frame, wait=True)
    kinds = gpa.stroke_kinds(layer.frames[0].drawing)
    manual = int(np.sum(kinds == gpa.KIND_MANUAL))
    auto = int(np.sum(kinds == gpa.KIND_AUTOCOMPLETED))
    blend = OUT / "autostroke_demo.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))

    image = obj.autostroke.reference.active_material.node_tree.nodes["Image Texture"].image
    aspect = image.size[0] / image.size[1]
    render(OUT / "render.png", aspect)
    # the saved file is untouched from here on: split the strokes by kind into two tinted
    # layers (black manual, red autocompleted) over white, for the second render
    drawing = layer.frames[0].drawing
    for name, kind, tint in (("Manual", gpa.KIND_MANUAL, (0, 0, 0)),
                             ("Autocompleted", gpa.KIND_AUTOCOMPLETED, (0.9, 0.05, 0.05))):
        target = obj.data.layers.new(name, set_active=False)
        target.tint_color, target.tint_factor, target.use_lights = tint, 1.0, False
        target.frames.new(1)
        idx = np.flatnonzero(gpa.stroke_kinds(drawing) == kind)
        gpa.move_strokes(drawing, target.frames[0].drawing, idx)
    obj.autostroke.reference.hide_render = True
    render(OUT / "render_manual_autocompleted.png", aspect, world=(1, 1, 1))

    summary = {"manual_strokes": manual, "autocompleted_strokes": auto,
               "accepted": accepted, "suggestions": len(suggestion_ms),
               "ms_per_suggestion_mean": float(np.mean(suggestion_ms)) if suggestion_ms else 0,
               "blend": str(blend.relative_to(ROOT))}
    (OUT / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(f"demo: {manual} manual strokes, {auto} autocompleted; "
          f"{np.mean(suggestion_ms):.0f} ms per suggestion "
          f"({len(suggestion_ms)} suggestions); files in demo_output/")
    autostroke_addon.unregister()


if __name__ == "__main__":
    main()
