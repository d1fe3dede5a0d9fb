#!/usr/bin/env python3
"""Autostroke's one entry point for developers, CI and pipelines.

Usage::

    python build.py test [--blender 5.0] [-- PYTEST_ARGS...]
    python build.py bench [NAME ...]

``test`` creates (or reuses) a virtual environment pinned to the Blender version, installs
the pinned requirements and runs the whole test suite with pytest.  ``bench`` runs the
benchmarks in ``bench/`` with the same environment; each prints its figures and writes them
to ``bench/results/``.

Only the standard library is used here, so the script runs on a bare Python 3.11.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import subprocess
import sys
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parent
REQUIREMENTS = {"5.0": ROOT / "requirements" / "blender-5.0.txt"}
# Blender 5.0 and 4.5 both bundle CPython 3.11; bpy wheels exist for that version only.
PYTHON_REQUIRED = (3, 11)


def fail(message: str) -> None:
    """Stop the build with a message on stderr and a non-zero exit code."""
    print(f"build.py: {message}", file=sys.stderr)
    raise SystemExit(1)


def venv_dir(blender: str) -> Path:
    return ROOT / (".venv" if blender == "5.0" else f".venv-{blender}")


def venv_python(path: Path) -> Path:
    return path / ("Scripts/python.exe" if os.name == "nt" else "bin/python")


def ensure_venv(blender: str) -> Path:
    """Create the pinned environment for ``blender`` once; reuse it while it matches.

    The requirements file's hash is stored inside the venv, so editing the pins triggers a
    reinstall and an unchanged file costs nothing on the next run.
    """
    if blender not in REQUIREMENTS:
        fail(f"unknown Blender version {blender!r}; choose one of {sorted(REQUIREMENTS)}")
    if sys.version_info[:2] != PYTHON_REQUIRED:
        fail(
            "Python %d.%d is required (bpy is only published for it); this is %s. "
            "Run the command with python3.11." % (*PYTHON_REQUIRED, sys.version.split()[0])
        )
    requirements = REQUIREMENTS[blender]
    digest = hashlib.sha256(requirements.read_bytes()).hexdigest()
    path = venv_dir(blender)
    stamp = path / ".autostroke-requirements.sha256"
    python = venv_python(path)
    if python.exists() and stamp.exists() and stamp.read_text().strip() == digest:
        return python
    print(f"build.py: setting up {path.name} for Blender {blender} (first run downloads ~1 GB)")
    if not python.exists():
        venv.EnvBuilder(with_pip=True, clear=True).create(path)
    run([str(python), "-m", "pip", "install", "--disable-pip-version-check", "-q",
         "-r", str(requirements)], what="installing the pinned requirements")
    stamp.write_text(digest + "\n")
    return python


def run(cmd: list[str], *, what: str, env: dict | None = None) -> int:
    """Run ``cmd`` from the repository root; stop loudly if it fails."""
    result = subprocess.run(cmd, cwd=ROOT, env=env)
    if result.returncode != 0:
        fail(f"{what} failed (exit code {result.returncode}): {' '.join(cmd)}")
    return result.returncode


def command_test(args: argparse.Namespace) -> None:
    python = ensure_venv(args.blender)
    env = dict(os.environ, AUTOSTROKE_BLENDER=args.blender)
    code = subprocess.run([str(python), "-m", "pytest", *args.pytest_args], cwd=ROOT,
                          env=env).returncode
    raise SystemExit(code)


def command_bench(args: argparse.Namespace) -> None:
    python = ensure_venv(args.blender)
    names = args.names or sorted(p.stem.removeprefix("bench_")
                                 for p in (ROOT / "bench").glob("bench_*.py"))
    for name in names:
        script = ROOT / "bench" / f"bench_{name}.py"
        if not script.exists():
            fail(f"no benchmark {script.relative_to(ROOT)}")
        run([str(python), str(script)], what=f"benchmark {name}")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="build.py", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    test = sub.add_parser("test", help="set up the pinned venv and run the whole test suite")
    test.add_argument("--blender", default="5.0", help="Blender/bpy version (default 5.0)")
    test.add_argument("pytest_args", nargs=argparse.REMAINDER,
                      help="extra arguments for pytest, after --")
    test.set_defaults(func=command_test)
    bench = sub.add_parser("bench", help="run benchmarks and write bench/results/*.json")
    bench.add_argument("--blender", default="5.0")
    bench.add_argument("names", nargs="*", help="e.g. synthesis (default: all)")
    bench.set_defaults(func=command_bench)
    args = parser.parse_args(argv)
    if getattr(args, "pytest_args", None) and args.pytest_args[0] == "--":
        args.pytest_args = args.pytest_args[1:]
    args.func(args)


if __name__ == "__main__":
    main()
