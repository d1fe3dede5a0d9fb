#!/usr/bin/env python3
"""Autostroke's one entry point for developers, CI and pipelines.

Usage::

    python build.py test [--blender 5.0] [-- PYTEST_ARGS...]
    python build.py bench [NAME ...]
    python build.py build [--platform linux-x64 ...]
    python build.py demo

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
import re
import shutil
import subprocess
import sys
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parent
REQUIREMENTS = {"5.0": ROOT / "requirements" / "blender-5.0.txt",
                "4.5": ROOT / "requirements" / "blender-4.5.txt"}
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


# Blender 4.5 and 5.0 bundle CPython 3.11 and numpy; the extension brings the rest.
WHEEL_REQUIREMENTS = ("scipy==1.15.3", "opencv-contrib-python-headless==4.11.0.86")
# Blender platform -> pip platform tags accepted for it, oldest system first: pip takes the
# first tag a wheel has, so the zip gets the wheel that runs on the oldest system (newest
# first took scipy's macOS 14 wheel, though one for macOS 12 exists; OpenCV 4.11's wheels
# need macOS 13, so the macOS zips need macOS 13 or later)
PLATFORMS = {
    "linux-x64": ["manylinux2014_x86_64", "manylinux_2_17_x86_64", "manylinux_2_28_x86_64"],
    "windows-x64": ["win_amd64"],
    "macos-arm64": ["macosx_11_0_arm64", "macosx_12_0_arm64", "macosx_13_0_arm64",
                    "macosx_14_0_arm64"],
    # Blender 4.5 LTS still ships for Intel Macs; 5.0 no longer does
    "macos-x64": ["macosx_10_9_x86_64", "macosx_10_13_x86_64", "macosx_10_14_x86_64",
                  "macosx_10_15_x86_64", "macosx_12_0_x86_64", "macosx_13_0_x86_64",
                  "macosx_14_0_x86_64"],
}


def tag_rank(wheel: Path, tags: list[str]) -> int:
    """Where the first of ``wheel``'s platform tags comes in ``tags`` (len(tags): none)."""
    platform_tags = wheel.name[:-len(".whl")].split("-")[-1].split(".")
    return min((tags.index(t) for t in platform_tags if t in tags), default=len(tags))
BUILD = ROOT / "build"
DIST = ROOT / "dist"


def extension_tool(python: Path) -> Path:
    """Blender's own extension builder, shipped inside the bpy package."""
    out = subprocess.run([str(python), "-c", "import sysconfig; "
                          "print(sysconfig.get_paths()['purelib'])"],
                         capture_output=True, text=True, cwd=ROOT)
    if out.returncode != 0:
        fail("could not ask the venv for its site-packages:\n" + out.stderr)
    tools = sorted(Path(out.stdout.strip()).glob("bpy/*/scripts/addons_core/bl_pkg/cli/"
                                                 "blender_ext.py"))
    if not tools:
        fail("Blender's extension builder (bl_pkg/cli/blender_ext.py) is not in the bpy "
             "package; reinstall the venv (delete .venv) and try again.")
    return tools[-1]


def download_wheels(python: Path, platform: str) -> list[Path]:
    """The run-time wheels for one Blender platform, downloaded once into build/wheels."""
    folder = BUILD / "wheels" / platform
    folder.mkdir(parents=True, exist_ok=True)
    # a cache from builds that preferred the newest systems (before 2026-12-16) is
    # downloaded again, once
    marker = folder / ".oldest-system-first"
    if not marker.exists():
        for old in folder.glob("*.whl"):
            old.unlink()
    wheels = []
    for requirement in WHEEL_REQUIREMENTS:
        name = requirement.split("==")[0].replace("-", "_")
        version = requirement.split("==")[1]
        found = [w for w in folder.glob("*.whl")
                 if w.name.lower().startswith(f"{name.lower()}-{version}-")]
        if not found:
            cmd = [str(python), "-m", "pip", "download", "--disable-pip-version-check", "-q",
                   "--no-deps", "--only-binary=:all:", "--python-version", "3.11",
                   "--implementation", "cp", "--abi", "cp311", "--abi", "abi3",
                   "-d", str(folder), requirement]
            for tag in PLATFORMS[platform]:
                cmd += ["--platform", tag]
            done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
            found = [w for w in folder.glob("*.whl")
                     if w.name.lower().startswith(f"{name.lower()}-{version}-")]
            if done.returncode != 0 or not found:
                fail(f"downloading {requirement} for {platform} failed; check the network "
                     f"and that PyPI has a cp311 wheel for it:\n{done.stderr.strip()}")
        wheels.append(min(found, key=lambda w: tag_rank(w, PLATFORMS[platform])))
    marker.touch()
    return wheels


def stage_package(platforms: list[str], wheels: dict[str, list[Path]]) -> Path:
    """build/autostroke: the add-on, core bundled inside it, the wheels, the manifest."""
    stage = BUILD / "autostroke"
    if stage.exists():
        shutil.rmtree(stage)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    shutil.copytree(ROOT / "autostroke_addon", stage, ignore=ignore)
    shutil.copytree(ROOT / "core", stage / "core", ignore=ignore)
    (stage / "wheels").mkdir()
    listed = []
    for platform in platforms:
        for w in wheels[platform]:
            shutil.copy2(w, stage / "wheels" / w.name)
            listed.append(f"./wheels/{w.name}")
    manifest = (ROOT / "blender_manifest.toml").read_text()
    # only the platforms and wheels lists are written, in the staged copy
    manifest = re.sub(r"(?m)^(platforms|wheels)\s*=.*$\n?", "", manifest)
    lists = "platforms = [%s]\nwheels = [\n%s]\n\n" % (
        ", ".join(f'"{p}"' for p in platforms),
        "".join(f'  "{w}",\n' for w in sorted(set(listed))))
    # top-level keys must come before the first [table]
    table = re.search(r"(?m)^\[", manifest)
    cut = table.start() if table else len(manifest)
    manifest = manifest[:cut] + lists + manifest[cut:]
    import tomllib                 # here: an older Python first hears it needs 3.11

    tomllib.loads(manifest)                      # stop now on a broken manifest
    (stage / "blender_manifest.toml").write_text(manifest)
    return stage


def command_build(args: argparse.Namespace) -> list[Path]:
    python = ensure_venv(args.blender)
    tool = extension_tool(python)
    platforms = args.platform or list(PLATFORMS)
    unknown = [p for p in platforms if p not in PLATFORMS]
    if unknown:
        fail(f"unknown platform(s) {unknown}; choose from {list(PLATFORMS)}")
    wheels = {p: download_wheels(python, p) for p in platforms}
    stage = stage_package(platforms, wheels)
    DIST.mkdir(exist_ok=True)
    # only the zips of the platforms built now are replaced: building one platform after
    # another keeps the first one's zip
    def built() -> list[Path]:
        return sorted(z for p in platforms
                      for z in DIST.glob(f"autostroke-*-{p.replace('-', '_')}.zip"))

    for old in built():
        old.unlink()
    run([str(python), str(tool), "build", "--source-dir", str(stage), "--output-dir",
         str(DIST), "--split-platforms"], what="Blender's extension build")
    zips = built()
    if len(zips) != len(platforms):
        fail(f"expected {len(platforms)} zips in dist/, found {[z.name for z in zips]}")
    for z in zips:
        run([str(python), str(tool), "validate", str(z)], what=f"validating {z.name}")
        print(f"build.py: {z.relative_to(ROOT)} ({z.stat().st_size / 2**20:.1f} MB) validated")
    return zips


def command_demo(args: argparse.Namespace) -> None:
    python = ensure_venv(args.blender)
    run([str(python), str(ROOT / "demo" / "run_demo.py")], what="the demo")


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
    build = sub.add_parser("build", help="build and validate the extension zips")
    build.add_argument("--blender", default="5.0")
    build.add_argument("--platform", action="append",
                       help="only this Blender platform (repeatable); default: all")
    build.set_defaults(func=command_build)
    demo = sub.add_parser("demo", help="a scripted session through the add-on, to demo_output/")
    demo.add_argument("--blender", default="5.0")
    demo.set_defaults(func=command_demo)
    args = parser.parse_args(argv)
    if getattr(args, "pytest_args", None) and args.pytest_args[0] == "--":
        args.pytest_args = args.pytest_args[1:]
    args.func(args)


if __name__ == "__main__":
    main()
