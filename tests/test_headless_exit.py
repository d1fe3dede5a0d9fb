"""A headless script may end right after an operator: the process still exits cleanly."""

import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.blender

bpy = pytest.importorskip("bpy")          # without Blender as a module these cannot run

ROOT = Path(__file__).resolve().parents[1]


def _round(mode: str, blend: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(ROOT / "tests" / "exit_round.py"), mode,
                           str(blend)], capture_output=True, text=True, timeout=300,
                          cwd=blend.parent)


@pytest.mark.skipif(bpy.app.version < (5, 0, 0),
                    reason="bpy 4.5 hangs in Python's finalisation once an add-on has "
                           "registered anything (tests/conftest.py); scripts leave with "
                           "os._exit there")
def test_a_job_that_accepts_and_exits_while_the_reference_is_analysed_exits_cleanly(tmp_path):
    blend = tmp_path / "shot.blend"
    made = _round("make", blend)
    assert made.returncode == 0 and "MADE" in made.stdout, made.stdout[-2000:] + made.stderr[-2000:]
    # reopened, the big reference is analysed again on the worker while the script ends;
    # the process was aborted by OpenCV's threads on every such exit before the exit hook
    # plain, after the add-on was disabled (Blender's quit disables every add-on before
    # Python's exit), after a new file (whose handler lets the controllers go)
    for mode in ("accept", "accept-disable", "accept-new"):
        done = _round(mode, blend)
        assert "ACCEPT ['FINISHED']" in done.stdout, done.stdout[-2000:] + done.stderr[-2000:]
        assert done.returncode == 0, (mode, done.stderr[-2000:])
        assert "terminate called" not in done.stderr
