"""The built extension installs with Blender's own tooling and works (Linux zip)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.blender

pytest.importorskip("bpy")          # without Blender as a module these cannot run

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def linux_zip():
    """Build the Linux zip with the README's build command (wheels are cached in build/)."""
    (ROOT / "dist").mkdir(exist_ok=True)
    other = ROOT / "dist" / "autostroke-0.0.0-windows_x64.zip"   # built before, say
    other.write_bytes(b"another platform's zip")
    try:
        done = subprocess.run([sys.executable, str(ROOT / "build.py"), "build", "--platform",
                               "linux-x64"], cwd=ROOT, capture_output=True, text=True)
        assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
        assert other.exists()             # building one platform keeps the others' zips
    finally:
        other.unlink(missing_ok=True)
    zips = sorted((ROOT / "dist").glob("autostroke-*-linux_x64.zip"))
    assert zips, done.stdout
    return zips[-1]


def install_round(linux_zip, tmp_path) -> tuple[subprocess.CompletedProcess, Path]:
    """tests/install_round.py in a fresh process, into the user folder it returns."""
    user = tmp_path / "user"
    work = tmp_path / "work"
    work.mkdir()
    done = subprocess.run([sys.executable, str(ROOT / "tests" / "install_round.py"),
                           str(linux_zip), str(user), str(work)],
                          capture_output=True, text=True, cwd=tmp_path, timeout=600)
    return done, user


def test_the_linux_zip_installs_enables_and_runs_a_round(linux_zip, tmp_path):
    done, _ = install_round(linux_zip, tmp_path)
    lines = [l for l in done.stdout.splitlines() if l.startswith("RESULT ")]
    assert done.returncode == 0 and lines, done.stdout[-3000:] + done.stderr[-3000:]
    found = json.loads(lines[-1][len("RESULT "):])
    assert found["install"] == ["FINISHED"] and found["enabled"]
    package = Path(found["package_dir"])
    assert package.parts[-2:] == ("user_default", "autostroke")
    assert Path(found["core_file"]).parent.parent == package       # core bundled inside
    assert any(n.startswith("cv2") for n in found["wheels_installed"])
    assert any(n.startswith("scipy") for n in found["wheels_installed"])
    assert {"accept", "accept_selected", "autocomplete", "regenerate", "reject",
            "set_reference", "suggest", "switch_view"} <= set(found["operators"])
    assert found["set_reference"] == ["FINISHED"] and found["suggest"] == ["FINISHED"]
    assert found["suggested"] > 20
    assert found["accept"] == ["FINISHED"]
    assert found["strokes_after_accept"] == 6 + found["suggested"]
    assert found["autocompleted"] == found["suggested"]


def test_the_example_scripts_use_the_installed_extension(linux_zip, tmp_path):
    """README: the pipeline examples run with the extension installed; Blender as a module
    starts with factory preferences, where the installed extension is not enabled."""
    installed, user = install_round(linux_zip, tmp_path)
    assert installed.returncode == 0, installed.stderr[-3000:]
    env = {"BLENDER_USER_RESOURCES": str(user),
           "BLENDER_USER_EXTENSIONS": str(user / "extensions"), "PATH": "/usr/bin:/bin"}
    out = tmp_path / "example.blend"
    done = subprocess.run([sys.executable, str(ROOT / "examples" / "headless_autocomplete.py"),
                           str(out)], capture_output=True, text=True, timeout=300, env=env,
                          cwd=tmp_path)
    said = [l for l in done.stdout.splitlines() if l.startswith("autostroke:")]
    assert done.returncode == 0 and len(said) == 2, done.stdout[-2000:] + done.stderr[-2000:]
    assert said[0] == "autostroke: using bl_ext.user_default.autostroke"
    assert int(said[1].split(", ")[1].split()[0]) > 50 and out.is_file()
    # the carry example, through the extension too, on a file with a pending suggestion
    shot = tmp_path / "shot.blend"
    made = subprocess.run([sys.executable, str(ROOT / "tests" / "exit_round.py"), "make",
                           str(shot)], capture_output=True, text=True, timeout=300,
                          cwd=tmp_path)
    assert made.returncode == 0, made.stdout[-2000:] + made.stderr[-2000:]
    carried = subprocess.run([sys.executable, str(ROOT / "examples" / "carry_shot.py"),
                              str(shot), "--start", "1", "--end", "3"], capture_output=True,
                             text=True, timeout=300, env=env, cwd=tmp_path)
    said = [l for l in carried.stdout.splitlines() if l.startswith("autostroke:")]
    assert carried.returncode == 0, carried.stdout[-2000:] + carried.stderr[-2000:]
    assert said[0] == "autostroke: using bl_ext.user_default.autostroke"
    assert said[-1].startswith("autostroke: 2 frames written")     # 2 and 3, not the source
