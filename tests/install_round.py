"""Run in a fresh process by tests/test_install.py: install the built zip, use it.

Usage: python install_round.py ZIP USER_DIR WORK_DIR -> prints one JSON line of findings.
"""

import importlib
import json
import os
import sys
from pathlib import Path

zip_path, user_dir, work = sys.argv[1], sys.argv[2], Path(sys.argv[3])
os.environ["BLENDER_USER_RESOURCES"] = user_dir
os.environ["BLENDER_USER_EXTENSIONS"] = os.path.join(user_dir, "extensions")

import bpy  # noqa: E402
import cv2  # noqa: E402
import numpy as np  # noqa: E402

found = {}
bpy.ops.wm.read_factory_settings(use_empty=True)
found["install"] = sorted(bpy.ops.extensions.package_install_files(
    filepath=zip_path, repo="user_default", enable_on_install=True))
name = "bl_ext.user_default.autostroke"
found["enabled"] = name in bpy.context.preferences.addons
ext = importlib.import_module(name)
found["package_dir"] = os.path.dirname(ext.__file__)
core = importlib.import_module(name + ".core")
found["core_file"] = core.__file__
site = Path(user_dir, "extensions", ".local", "lib", "python3.11", "site-packages")
found["wheels_installed"] = sorted(p.name for p in site.glob("*")
                                   if p.name.split("-")[0] in ("cv2", "scipy"))
found["operators"] = sorted(op for op in dir(bpy.ops.autostroke))

# one suggest-and-accept round through the installed add-on
adapter = importlib.import_module(name + ".gp_adapter")
refmap = importlib.import_module(name + ".reference_map")
img = np.full((200, 200, 3), 210, np.uint8)
cv2.circle(img, (90, 100), 60, (40, 40, 200), -1)
cv2.imwrite(str(work / "ref.png"), img)
gp = adapter.grease_pencil_data().new("Drawing")
obj = bpy.data.objects.new("Drawing", gp)
bpy.context.scene.collection.objects.link(obj)
mat = bpy.data.materials.new("Ink")
bpy.data.materials.create_gpencil_data(mat)
gp.materials.append(mat)
layer = gp.layers.new("Lines")
layer.frames.new(1)
bpy.context.view_layer.objects.active = obj
found["set_reference"] = sorted(bpy.ops.autostroke.set_reference(filepath=str(work / "ref.png")))
mapping = refmap.ReferenceMap.from_object(obj.autostroke.reference)
l2w = refmap.layer_to_world(obj, layer)
perp = np.array([-np.sin(np.pi / 4), np.cos(np.pi / 4)])
along = np.array([np.cos(np.pi / 4), np.sin(np.pi / 4)])
strokes = [np.array([70, 80]) + k * 6 * perp + np.linspace(-5, 5, 6)[:, None] * along
           for k in range(6)]
buf = adapter.StrokeBuffer(np.arange(0, 37, 6))
buf.point["position"] = ("FLOAT_VECTOR", mapping.local_from_pixels(
    np.concatenate(strokes), -0.02, l2w).astype(np.float32))
buf.point["radius"] = ("FLOAT", np.full(36, 0.005, np.float32))
buf.point["opacity"] = ("FLOAT", np.ones(36, np.float32))
adapter.append_strokes(layer.frames[0].drawing, buf)
found["suggest"] = sorted(bpy.ops.autostroke.suggest())
found["suggested"] = importlib.import_module(name + ".actions").panel_status(obj, 1)["suggested"]
found["accept"] = sorted(bpy.ops.autostroke.accept())
drawing = layer.frames[0].drawing
found["strokes_after_accept"] = len(drawing.curve_offsets) - 1
found["autocompleted"] = int((adapter.stroke_kinds(drawing) == adapter.KIND_AUTOCOMPLETED).sum())
print("RESULT " + json.dumps(found), flush=True)
# bpy 4.5 hangs in Python's finalisation after an add-on has run (see tests/conftest.py)
os._exit(0)
