"""Run in fresh processes by tests/test_headless_exit.py: a farm job's file round.

Usage: python exit_round.py make BLEND     -> a drawing with a pending suggestion, saved
       python exit_round.py accept BLEND   -> reopen, accept, and exit the normal way
       python exit_round.py accept-disable BLEND   -> ... then disable the add-on first
                                                      (what Blender's quit does)
       python exit_round.py accept-new BLEND       -> ... then start a new empty file

The reference is big enough (2400 x 2400 of noise) that reopening the file and accepting
leaves its analysis running on the worker when the script ends.
"""

import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

import bpy  # noqa: E402
import cv2  # noqa: E402
import numpy as np  # noqa: E402

import autostroke_addon  # noqa: E402

mode, blend = sys.argv[1], Path(sys.argv[2])
autostroke_addon.register()
if mode == "make":
    from fixtures.blender_scene import draw_strokes, drawing_over
    from fixtures.scenes import hatch_row

    bpy.ops.wm.read_factory_settings(use_empty=True)
    rng = np.random.default_rng(0)
    img = cv2.GaussianBlur((rng.random((2400, 2400, 3)) * 255).astype(np.uint8), (0, 0), 2)
    img[300:2100, 300:2100] = (200, 80, 60)
    obj, layer = drawing_over(bpy, img, blend.with_suffix(".png"))
    draw_strokes(obj, layer, hatch_row((1200, 1200), np.pi / 4, 6, 40.0, 64.0))
    assert bpy.ops.autostroke.suggest() == {"FINISHED"}
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    print("MADE", flush=True)
    if bpy.app.version < (5, 0, 0):
        os._exit(0)       # bpy 4.5 hangs in Python's finalisation (tests/conftest.py)
else:
    bpy.ops.wm.open_mainfile(filepath=str(blend))
    print("ACCEPT", sorted(bpy.ops.autostroke.accept()), flush=True)
    if mode == "accept-disable":
        autostroke_addon.unregister()
    elif mode == "accept-new":
        bpy.ops.wm.read_homefile(use_empty=True)
# the process now ends through the interpreter's own exit, as a farm job's script does
