"""build.py picks, for each platform, the wheel that runs on the oldest system."""

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import build  # noqa: E402


def test_the_wheel_for_the_oldest_system_is_chosen():
    arm = build.PLATFORMS["macos-arm64"]
    newer = Path("scipy-1.15.3-cp311-cp311-macosx_14_0_arm64.whl")
    older = Path("scipy-1.15.3-cp311-cp311-macosx_12_0_arm64.whl")
    assert min([newer, older], key=lambda w: build.tag_rank(w, arm)) == older
    linux = build.PLATFORMS["linux-x64"]
    both = Path("scipy-1.15.3-cp311-cp311-manylinux_2_17_x86_64.manylinux2014_x86_64.whl")
    assert build.tag_rank(both, linux) < build.tag_rank(
        Path("x-1-cp311-cp311-manylinux_2_28_x86_64.whl"), linux)
    assert build.tag_rank(Path("x-1-cp311-cp311-win32.whl"), linux) == len(linux)

