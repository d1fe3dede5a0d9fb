"""Autocomplete in a headless Blender: a pipeline's minimal script.

Run either way:

    blender -b --python examples/headless_autocomplete.py -- OUT.blend
    .venv/bin/python examples/headless_autocomplete.py OUT.blend      # bpy from PyPI

It uses the installed Autostroke extension if there is one (enabling it: Blender as a
module starts with factory preferences), else the add-on of this checkout, which needs the
checkout's venv (a stock Blender lacks OpenCV and SciPy; install the extension there).

It hatches a few strokes on the table of tests/data/coffee.png, asks for a suggestion,
accepts it and saves the file.
"""

import argparse
import importlib
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("out", nargs="?", default="autocomplete.blend",
                    help="the .blend file to save (default: autocomplete.blend)")
# Blender passes the script's own arguments after "--"
args = parser.parse_args(sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv
                         else sys.argv[1:])
out = Path(args.out).resolve()

import bpy  # noqa: E402  (after the arguments: --help needs no Blender)
import numpy as np  # noqa: E402

# an empty file first: reading the factory settings disables every add-on
bpy.ops.wm.read_factory_settings(use_empty=True)
sys.path.insert(0, str(ROOT / "examples"))
from _autostroke import load_autostroke  # noqa: E402

addon = load_autostroke()
print(f"autostroke: using {addon.__name__}", flush=True)
gpa = importlib.import_module(addon.__name__ + ".gp_adapter")
refmap = importlib.import_module(addon.__name__ + ".reference_map")
actions = importlib.import_module(addon.__name__ + ".actions")

gp = gpa.grease_pencil_data().new("Drawing")
obj = bpy.data.objects.new("Drawing", gp)
bpy.context.scene.collection.objects.link(obj)
ink = bpy.data.materials.new("Ink")
bpy.data.materials.create_gpencil_data(ink)
gp.materials.append(ink)
layer = gp.layers.new("Ink")
layer.frames.new(1)
bpy.context.view_layer.objects.active = obj
bpy.ops.autostroke.set_reference(filepath=str(ROOT / "tests" / "data" / "coffee.png"))

# six hatches on the table, in reference pixels, written the way drawing writes them
mapping = refmap.ReferenceMap.from_object(obj.autostroke.reference)
to_world = refmap.layer_to_world(obj, layer)
angle, along = 0.35, np.array([np.cos(0.35), np.sin(0.35)])
across = np.array([-along[1], along[0]])
pixels = np.concatenate([np.array([298.0, 58.0]) + k * 6 * across
                         + np.linspace(-5.5, 5.5, 8)[:, None] * along for k in range(6)])
strokes = gpa.StrokeBuffer(np.arange(0, 49, 8))
strokes.point["position"] = ("FLOAT_VECTOR",
                             mapping.local_from_pixels(pixels, -0.01, to_world).astype("f4"))
strokes.point["radius"] = ("FLOAT", np.full(48, 0.005, "f4"))
strokes.point["opacity"] = ("FLOAT", np.ones(48, "f4"))
gpa.append_strokes(layer.frames[0].drawing, strokes)

bpy.ops.autostroke.suggest()          # headless, it waits for the suggestion
suggested = actions.panel_status(obj, bpy.context.scene.frame_current)["suggested"]
bpy.ops.autostroke.accept()
bpy.ops.wm.save_as_mainfile(filepath=str(out))
print(f"autostroke: 6 strokes drawn, {suggested} autocompleted, saved {out}", flush=True)
if bpy.app.version < (5, 0, 0):
    os._exit(0)           # bpy 4.5 can hang in Python's finalisation (see tests/conftest.py)
