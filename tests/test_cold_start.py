"""Cold start: what a fresh process that imports core does next must not hang.

Each test runs a fresh interpreter, since the point is what a process does the first time.
"""

import subprocess
import sys
from pathlib import Path

ROOT = str(Path(__file__).resolve().parents[1])


def _run(script: str, timeout: float = 120) -> list[str]:
    done = subprocess.run([sys.executable, "-c", f"import sys; sys.path.insert(0, {ROOT!r})\n"
                           + script], capture_output=True, text=True, timeout=timeout,
                          check=True)
    return done.stdout.split()


def test_importing_bpy_right_after_core_does_not_hang():
    # A pipeline script may import core before bpy.  bpy's libraries take the interpreter
    # lock inside their dynamic loading; a core thread importing an extension module at
    # that moment (it holds the lock and waits for the loader's) deadlocked the process.
    out = _run("""
import threading
import core
import bpy
print(bpy.app.version >= (4, 5, 0), sorted(t.name for t in threading.enumerate()
                                         if t.name.startswith("autostroke-scipy")))
""")
    assert out == ["True", "[]"]


def test_a_fork_right_after_import_core_does_not_hang():
    out = _run("""
import os
import core
import numpy as np
from core import Reference
pid = os.fork()
if pid == 0:
    ref = Reference.from_array(np.full((8, 8, 3), 128, np.uint8))
    os._exit(0 if ref.lab.shape == (8, 8, 3) else 3)
print(os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1]))
""", timeout=60)
    assert out == ["0"]
