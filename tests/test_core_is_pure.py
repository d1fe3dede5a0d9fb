"""core/ must run without Blender: no bpy, no mathutils, anywhere."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_importing_core_pulls_in_no_blender_module():
    code = ("import sys, core, core.synthesis, core.poisson, core.voronoi, core.neighbourhood;"
            "bad = [m for m in sys.modules if m.split('.')[0] in ('bpy', 'mathutils', 'bmesh')];"
            "print(bad); sys.exit(1 if bad else 0)")
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr


def test_no_core_source_mentions_bpy_imports():
    for path in (ROOT / "core").rglob("*.py"):
        text = path.read_text()
        assert "import bpy" not in text and "from bpy" not in text, path
        assert "import mathutils" not in text, path


def test_a_process_that_only_imports_core_exits_cleanly():
    # core starts a thread at import (OpenCV's Lab tables); a process that ends at once
    # must wait for it rather than abort inside OpenCV
    for _ in range(5):
        done = subprocess.run([sys.executable, "-c", "import core"], cwd=ROOT,
                              capture_output=True, text=True)
        assert done.returncode == 0, done.stderr
