"""Test set-up: Blender's user folders in a temporary place, a clean file per Blender test."""

import os
import sys
import tempfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

# Before bpy is imported anywhere: never write to the user's real Blender configuration.
_USER = tempfile.mkdtemp(prefix="autostroke-blender-user-")
os.environ.setdefault("BLENDER_USER_RESOURCES", _USER)
os.environ.setdefault("BLENDER_USER_CONFIG", os.path.join(_USER, "config"))
os.environ.setdefault("BLENDER_USER_SCRIPTS", os.path.join(_USER, "scripts"))
os.environ.setdefault("BLENDER_USER_EXTENSIONS", os.path.join(_USER, "extensions"))

_REGISTERED = False


def pytest_addoption(parser):
    group = parser.getgroup("autostroke fuzzing")
    group.addoption("--fuzz", action="store_true", default=False,
                    help="run the property-based fuzz tests with a large budget, over "
                         "--fuzz-seeds, instead of CI's small fixed one")
    group.addoption("--fuzz-seeds", default="0,1,2,3",
                    help="comma-separated hypothesis seeds for --fuzz (default 0,1,2,3)")
    group.addoption("--fuzz-examples", type=int, default=None,
                    help="state-machine runs per seed for --fuzz (default 60)")
    group.addoption("--fuzz-report", default=None,
                    help="write the --fuzz run's figures as JSON to this path")


@pytest.fixture()
def bpy_clean():
    """bpy with the add-on registered and an empty factory file, reset after the test."""
    import bpy

    import autostroke_addon

    global _REGISTERED
    autostroke_addon.live.close_all()
    bpy.ops.wm.read_factory_settings(use_empty=True)
    if not _REGISTERED:
        autostroke_addon.register()
        _REGISTERED = True
    yield bpy
    autostroke_addon.live.close_all()
    bpy.ops.wm.read_factory_settings(use_empty=True)


def pytest_sessionfinish(session, exitstatus):
    session.config._autostroke_exitstatus = int(exitstatus)


def pytest_unconfigure(config):
    """Under bpy 4.5 the process hangs at exit once an add-on has registered anything and
    a synthesis has run (a load_post handler alone is enough; bpy 5.0 exits cleanly).  The results are all reported by now, so leave without Python's
    finalisation, keeping pytest's exit status."""
    bpy = sys.modules.get("bpy")
    if bpy is None or bpy.app.version >= (5, 0, 0):
        return
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(getattr(config, "_autostroke_exitstatus", 0))
