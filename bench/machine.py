"""The machine a benchmark ran on, and the one writer of ``bench/results/NAME.json``.

Every benchmark stores its figures the same way: the machine's description first, then
the figures, as indented JSON under ``bench/results``, and says where it wrote them.
"""

from __future__ import annotations

import json
import os
import platform
import resource
import sys
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def describe_machine() -> dict:
    import cv2
    import numpy
    import scipy

    return {
        "cpu": _cpu_model(),
        "cores": os.cpu_count(),
        "platform": platform.platform(),
        "python": sys.version.split()[0],
        "numpy": numpy.__version__,
        "scipy": scipy.__version__,
        "opencv": cv2.__version__,
    }


def peak_rss_mb() -> float:
    """Peak resident set size of this process so far, in MiB (Linux reports KiB)."""
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / 1024.0 if sys.platform != "darwin" else peak / 2 ** 20


def write_results(name: str, figures: dict, path: Path | None = None) -> Path:
    """Write ``figures`` with the machine's description to ``bench/results/<name>.json``.

    Parameters
    ----------
    name : str
        The benchmark's name: the file's stem.
    figures : dict
        JSON-serialisable figures; a ``"machine"`` entry, if any, is replaced.
    path : Path, optional
        Another file to write instead (a benchmark's ``--out``).

    Returns
    -------
    Path
        The file written.
    """
    path = Path(path) if path is not None else RESULTS / f"{name}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    body = {"machine": describe_machine()}
    body.update((k, v) for k, v in figures.items() if k != "machine")
    path.write_text(json.dumps(body, indent=2) + "\n")
    print(f"written {path}")
    return path
