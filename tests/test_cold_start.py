"""Cold start: what ``import core`` leaves to its threads, and forks while they run.

Each test runs a fresh interpreter, since the point is what a process does the first time.
"""

import subprocess
import sys
from pathlib import Path

ROOT = str(Path(__file__).resolve().parents[1])

# records the threads that look for each scipy module, and makes scipy.spatial's module
# body take argv[2] seconds longer, so what the main thread does next happens meanwhile
# (the delay is in the body, not the search, which Python runs under its global import lock)
RECORDER = """
import importlib.machinery, sys, threading, time
sys.path.insert(0, sys.argv[1])
importers = {}
class Recorder:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] != "scipy":
            return None
        importers.setdefault(name, []).append(threading.current_thread().name)
        if name != "scipy.spatial":
            return None
        spec = importlib.machinery.PathFinder.find_spec(name, path)
        run = spec.loader.exec_module
        def slow(module):
            time.sleep(float(sys.argv[2]))
            run(module)
        spec.loader.exec_module = slow
        return spec
sys.meta_path.insert(0, Recorder())
"""


def _run(script: str, delay: float) -> list[str]:
    done = subprocess.run([sys.executable, "-c", RECORDER + script, ROOT, str(delay)],
                          capture_output=True, text=True, timeout=60, check=True)
    return done.stdout.split()


def test_import_core_leaves_scipy_to_its_thread():
    out = _run("""
import core
main = [m for m, names in importers.items() if threading.main_thread().name in names]
print(len(main), hasattr(sys.modules.get("scipy.spatial"), "cKDTree"))
import core.lazy_scipy
core.lazy_scipy.wait()
print(*importers["scipy.spatial"], "scipy.sparse.csgraph" in sys.modules)
""", 3.0)
    # core imported without scipy on the main thread, nor waiting for the thread's
    assert out == ["0", "False", "autostroke-scipy-import", "True"]


def test_a_name_used_during_the_import_waits_for_it():
    out = _run("""
from core.lazy_scipy import cKDTree
import numpy as np
d, i = cKDTree(np.array([[0.0, 0.0], [3.0, 4.0]])).query([[0.0, 0.0]], k=2)
print(d[0].tolist(), i[0].tolist(), *importers["scipy.spatial"])
""", 0.5)
    assert out == ["[0.0,", "5.0]", "[0,", "1]", "autostroke-scipy-import"]


def test_a_fork_during_the_scipy_import_waits_for_it():
    out = _run("""
import os
import core
pid = os.fork()
if pid == 0:
    # the child has no import thread: a module left half imported would hang this
    from scipy.spatial import cKDTree
    os._exit(0 if "scipy.spatial" in sys.modules else 3)
print(os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1]))
""", 0.5)
    assert out == ["0"]
