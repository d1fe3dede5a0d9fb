"""Texture a shot headless: carry one keyframe's fill to a frame range, then save.

    blender -b shot.blend --python examples/carry_shot.py -- --start 1 --end 48 [--boil TWOS]
    .venv/bin/python examples/carry_shot.py shot.blend --start 1 --end 48   # bpy from PyPI

The file's active Grease Pencil object must have a reference (a still, an image sequence
or a movie) and, on the active layer's keyframe at ``--source`` (default: the scene's
current frame), a pending or accepted suggestion (accepted before the file was saved
will do: the file keeps its style): its style is carried.  The frames become
keyframes of that layer, marked autocompleted; the file is saved in place (or to --out).
With ``--import-shot DIR`` the frames come instead from a farm's result files
(``python -m autostroke_farm``).  Like examples/headless_autocomplete.py it uses the
installed extension if there is one, else this checkout's add-on (examples/_autostroke.py).
"""

import argparse
import importlib
import os
import sys
from pathlib import Path

import bpy

ROOT = Path(__file__).resolve().parents[1]
argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
if "--" not in sys.argv:
    parser.add_argument("blend", help="the .blend file (with bpy from PyPI)")
parser.add_argument("--start", type=int)
parser.add_argument("--end", type=int)
parser.add_argument("--source", type=int, help="the keyframe to carry (default: current)")
parser.add_argument("--boil", default="HOLD", choices=["HOLD", "TWOS", "THREES", "EVERY"])
parser.add_argument("--import-shot", dest="shot", help="a folder of farm frame files")
parser.add_argument("--out", help="save here instead of in place")
args = parser.parse_args(argv)

sys.path.insert(0, str(ROOT / "examples"))
from _autostroke import load_autostroke  # noqa: E402

addon = load_autostroke()              # the installed extension, else this checkout's
print(f"autostroke: using {addon.__name__}", flush=True)
actions = importlib.import_module(addon.__name__ + ".actions")

if "--" not in sys.argv:
    blend = Path(args.blend).resolve()
    if not blend.is_file():
        print(f"autostroke: {str(blend)!r} is not a file; give the .blend to carry in.",
              file=sys.stderr, flush=True)
        sys.exit(1)
    bpy.ops.wm.open_mainfile(filepath=str(blend))
obj = bpy.context.view_layer.objects.active
scene = bpy.context.scene
source = args.source if args.source is not None else scene.frame_current
scene.frame_set(source)
live = importlib.import_module(addon.__name__ + ".live")


def refused(exc) -> None:
    """The add-on's sentence, without a traceback, and a failing exit status."""
    print(f"autostroke: {exc}", file=sys.stderr, flush=True)
    os._exit(1) if bpy.app.version < (5, 0, 0) else sys.exit(1)


try:
    if args.shot:
        frames = actions.import_shot(obj, source, args.shot)
        gaps = actions.shot_gaps(args.shot)
        if gaps:
            print(f"autostroke: {gaps}", file=sys.stderr, flush=True)
    else:
        # the add-on's own range check (start <= end), as the operator's
        targets = actions.carry_frames(
            obj, source,
            frame_start=args.start if args.start is not None else scene.frame_start,
            frame_end=args.end if args.end is not None else scene.frame_end)
        frames = actions.carry_to_frames(
            obj, source, targets, args.boil,
            progress=lambda done, total: print(f"autostroke: {done}/{total}", flush=True))
except live.ARTIST_ERRORS as exc:
    refused(exc)
out = args.out or bpy.data.filepath
bpy.ops.wm.save_as_mainfile(filepath=out)
print(f"autostroke: {len(frames)} frames written, saved {out}", flush=True)
if bpy.app.version < (5, 0, 0):
    os._exit(0)           # bpy 4.5 can hang in Python's finalisation (see tests/conftest.py)
