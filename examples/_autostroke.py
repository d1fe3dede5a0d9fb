"""How the example scripts find Autostroke: the installed extension, else this checkout.

Blender as a module (bpy from PyPI) starts with factory preferences, so an installed
extension is not enabled there: it is enabled here.  Without an installed extension the
checkout's add-on is registered, which needs OpenCV and SciPy in Blender's Python (the
checkout's ``.venv`` has them; a stock Blender does not, and then this says what to do).
"""

from __future__ import annotations

import importlib
import sys
from pathlib import Path

import addon_utils
import bpy

ROOT = Path(__file__).resolve().parents[1]


def load_autostroke():
    """The Autostroke add-on's package, enabled or registered."""
    for module in addon_utils.modules():
        name = module.__name__
        if name.startswith("bl_ext.") and name.rsplit(".", 1)[-1] == "autostroke":
            if name not in bpy.context.preferences.addons:
                if addon_utils.enable(name, default_set=True) is None:
                    sys.exit(f"autostroke: the installed extension {name} could not be "
                             "enabled; see the messages above.")
            return importlib.import_module(name)
    try:
        import cv2  # noqa: F401
        import scipy  # noqa: F401
    except ImportError as exc:
        sys.exit(f"autostroke: the extension is not installed and this Python has no "
                 f"{exc.name}; install the extension zip (python build.py build, then "
                 "Blender's Install from Disk or blender --command extension install-file) "
                 "or run the script with the checkout's .venv/bin/python.")
    sys.path.insert(0, str(ROOT))
    addon = importlib.import_module("autostroke_addon")
    addon.register()
    return addon
