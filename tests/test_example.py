"""The README's headless example runs with bpy from PyPI."""

import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.blender

pytest.importorskip("bpy")          # without Blender as a module these cannot run

ROOT = Path(__file__).resolve().parents[1]


def test_headless_example_autocompletes_and_saves(tmp_path):
    out = tmp_path / "example.blend"
    done = subprocess.run([sys.executable, str(ROOT / "examples" / "headless_autocomplete.py"),
                           str(out)], capture_output=True, text=True, timeout=300,
                          env={"BLENDER_USER_RESOURCES": str(tmp_path / "user"),
                               "PATH": "/usr/bin:/bin"}, cwd=tmp_path)
    line = [l for l in done.stdout.splitlines()
            if l.startswith("autostroke:") and "strokes drawn" in l]
    assert done.returncode == 0 and line, done.stdout[-2000:] + done.stderr[-2000:]
    suggested = int(line[0].split(", ")[1].split()[0])
    assert suggested > 50 and out.is_file()
