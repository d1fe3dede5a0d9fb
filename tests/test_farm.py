"""Shots in chunks: the file format, Dask, a killed worker, Open Job Description.

A 24-frame shot at 128 px (about 60 strokes a frame) keeps the cluster tests to seconds.
"""

import filecmp
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from core.sequence import open_sequence
from core.shotfiles import (STYLE_MARK, TEMP_MARK, frame_path, frames_in, load_style, read_frame,
                            save_style, write_chunk, write_frame)
from fixtures.sequences import hatch_style, moving_sequence

ROOT = Path(__file__).resolve().parents[1]
FRAMES = 24
dask_distributed = pytest.importorskip("dask.distributed")


@pytest.fixture(scope="module")
def shot(tmp_path_factory):
    """The shot's files and a one-process run of all of it."""
    root = tmp_path_factory.mktemp("shot")
    seq = moving_sequence("object", n_frames=FRAMES, size=128)
    seq.write_pngs(root / "frames")
    style = hatch_style(seq, spacing=6.0)
    save_style(style, root / "style.npz")
    pattern = str(root / "frames" / "frame_####.png")
    write_chunk(load_style(root / "style.npz"), open_sequence(pattern), 1, FRAMES,
                root / "one")
    return {"root": root, "style": root / "style.npz", "pattern": pattern,
            "one": root / "one", "seq": seq}


@pytest.fixture(scope="module")
def cluster():
    from dask.distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as lc, Client(lc) as client:
        yield client


def same_files(a: Path, b: Path, frames) -> list[int]:
    return [f for f in frames
            if not filecmp.cmp(frame_path(a, f), frame_path(b, f), shallow=False)]


def test_a_frame_file_reads_back_exactly(shot, tmp_path):
    r = read_frame(frame_path(shot["one"], 9))
    assert r.frame == 9 and len(r.strokes) > 30 and len(r.ids) == len(r.strokes)
    again = write_frame(tmp_path, r)
    assert filecmp.cmp(again, frame_path(shot["one"], 9), shallow=False)   # same bytes
    back = read_frame(again)
    for a, b in zip(r.strokes, back.strokes):
        np.testing.assert_array_equal(a.points, b.points)
        np.testing.assert_array_equal(a.radius, b.radius)
        np.testing.assert_array_equal(a.color, b.color)
    np.testing.assert_array_equal(back.region, r.region)
    assert back.params == r.params
    assert not list(tmp_path.glob(f"*{TEMP_MARK}*"))


def test_a_style_file_round_trips(shot):
    style = load_style(shot["style"])
    original = hatch_style(shot["seq"], spacing=6.0)
    assert style.frame == original.frame and style.params == original.params
    np.testing.assert_array_equal(style.region, original.region)
    np.testing.assert_array_equal(style.sources, original.sources)
    for a, b in zip(style.strokes, original.strokes):
        np.testing.assert_array_equal(a.points, b.points)


def test_four_chunks_on_two_dask_workers_write_the_one_process_files(shot, cluster,
                                                                    tmp_path):
    from autostroke_farm.dask_job import run_job

    done = run_job(shot["style"], shot["pattern"], 1, FRAMES, tmp_path, chunk_size=6,
                   client=cluster)
    assert done["chunks"] == [(1, 6), (7, 12), (13, 18), (19, 24)]
    assert frames_in(tmp_path) == list(range(1, FRAMES + 1))
    assert same_files(tmp_path, shot["one"], range(1, FRAMES + 1)) == []
    # and the chunks really ran on both worker processes
    workers = cluster.run(os.getpid)
    assert len(set(workers.values())) == 2


def test_a_worker_killed_mid_run_still_leaves_every_frame_once(shot, cluster, tmp_path):
    from autostroke_farm.dask_job import run_job

    outcome = {}

    def job():
        outcome["done"] = run_job(shot["style"], shot["pattern"], 1, FRAMES, tmp_path,
                                  chunk_size=6, client=cluster)

    runner = threading.Thread(target=job)
    runner.start()
    killed = None
    deadline = time.monotonic() + 60
    while killed is None and time.monotonic() < deadline:
        busy = [w for w, keys in cluster.processing().items() if keys]
        if busy and frames_in(tmp_path):                  # started writing: mid-run
            pids = cluster.run(os.getpid, workers=busy[:1])
            killed = next(iter(pids.values()))
            os.kill(killed, signal.SIGKILL)
        time.sleep(0.05)
    runner.join(timeout=120)
    assert killed is not None and "done" in outcome
    assert frames_in(tmp_path) == list(range(1, FRAMES + 1))       # each exactly once
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(      # nothing else
        [frame_path(tmp_path, f).name for f in range(1, FRAMES + 1)] + [STYLE_MARK])
    assert same_files(tmp_path, shot["one"], range(1, FRAMES + 1)) == []
    cluster.wait_for_workers(2, timeout=60)               # the nanny restarted it


def test_a_retried_chunk_rewrites_nothing_and_skips_done_frames(shot, tmp_path):
    style = load_style(shot["style"])
    reader = open_sequence(shot["pattern"])
    write_chunk(style, reader, 7, 9, tmp_path)
    first = {f: frame_path(tmp_path, f).stat().st_mtime_ns for f in (7, 8, 9)}
    frame_path(tmp_path, 8).unlink()                      # as if the worker died there
    write_chunk(style, reader, 7, 9, tmp_path)
    assert frame_path(tmp_path, 7).stat().st_mtime_ns == first[7]
    assert same_files(tmp_path, shot["one"], [7, 8, 9]) == []


def test_a_chunk_with_another_style_refuses_the_folder_instead_of_keeping_old_frames(
        shot, tmp_path):
    import dataclasses

    style = load_style(shot["style"])
    reader = open_sequence(shot["pattern"])
    write_chunk(style, reader, 2, 3, tmp_path)
    looser = dataclasses.replace(style, params=dataclasses.replace(style.params,
                                                                   spacing=12.0))
    with pytest.raises(ValueError, match="frames made with another style or boil"):
        write_chunk(looser, reader, 2, 3, tmp_path)
    # the same style with another boil makes other frames: refused too, not kept
    with pytest.raises(ValueError, match="another style or boil"):
        write_chunk(style, reader, 2, 3, tmp_path, boil="every frame")
    write_chunk(looser, reader, 2, 3, tmp_path / "looser")          # a new folder is fine
    write_chunk(style, reader, 4, 4, tmp_path)                     # the same style goes on
    assert frames_in(tmp_path) == [2, 3, 4]
    # a folder of frames from before shots kept their style's fingerprint: not guessed
    old = tmp_path / "old"
    write_frame(old, read_frame(frame_path(tmp_path, 2)))
    with pytest.raises(ValueError, match="of a style it does not name"):
        write_chunk(style, reader, 3, 3, old)


def test_the_command_line_answers_bad_folders_and_files_with_a_sentence(shot, tmp_path,
                                                                          capsys):
    from autostroke_farm.__main__ import main

    a_file = tmp_path / "a_file"
    a_file.write_text("")
    bad_style = tmp_path / "bad.npz"
    bad_style.write_text("not a style")
    base = ["chunk", "--sequence", str(shot["pattern"]), "--first", "2", "--last", "3"]
    style = str(shot["style"])
    for extra, said in ((["--style", style, "--out", str(a_file)], "is a file"),
                        (["--style", style, "--out", str(a_file / "sub")],
                         "is a file"),
                        (["--style", str(bad_style), "--out", str(tmp_path / "o")],
                         "is not an Autostroke style"),
                        (["--style", str(tmp_path), "--out", str(tmp_path / "o")],
                         "is a folder; give the style file itself"),
                        (["--style", style, "--out", str(tmp_path / "o"), "--count", "0"],
                         "--count is the chunk's size in frames and must be at least 1"),
                        (["--style", style, "--out", str(tmp_path / "o"), "--movie-first",
                          "5"], "numbers a movie's frames, and")):
        assert main(base + extra) == 2
        err = capsys.readouterr().err
        assert said in err and "Traceback" not in err, err
    run = ["run", "--style", style, "--sequence", str(shot["pattern"]), "--out",
           str(tmp_path / "r"), "--frames", "1-3"]
    assert main(run + ["--workers", "0"]) == 2
    assert "at least one worker" in capsys.readouterr().err
    assert main(run[:2] + [str(bad_style)] + run[3:]) == 2       # said once, not retried
    assert "is not an Autostroke style" in capsys.readouterr().err
    # a plate missing from the range: one sentence before any chunk runs, no retries
    import shutil

    def without_plate(frame: int) -> list[str]:
        """The shot's arguments, over a copy of its plates that lacks ``frame``'s."""
        folder = tmp_path / f"without_{frame}"
        shutil.copytree(Path(shot["pattern"]).parent, folder)
        (folder / f"frame_{frame:04d}.png").unlink()
        return ["--style", style, "--sequence", str(folder / "frame_####.png")]

    holed = without_plate(3)
    assert main(["run"] + holed + ["--out", str(tmp_path / "g"), "--frames", "1-4"]) == 2
    err = capsys.readouterr().err
    assert "has no plate 3 for frame 3" in err and "Traceback" not in err, err
    assert main(["chunk"] + holed + ["--out", str(tmp_path / "h"), "--first", "1",
                                     "--last", "4"]) == 2
    assert "no plate 3" in capsys.readouterr().err
    assert not (tmp_path / "h").exists() or not frames_in(tmp_path / "h")
    # ...or missing before the range: the carry from the style's frame reads the chain's
    # anchors on its way (between the source and the range), and every chunk after one
    # would fail
    before = without_plate(5)
    assert main(["run"] + before + ["--out", str(tmp_path / "i"), "--frames", "7-8"]) == 2
    err = capsys.readouterr().err
    assert "no plate 5 for frame 5, which the carry from frame 1 reads on its way to " \
        "frames 7-8" in err and "Traceback" not in err, err
    assert main(["chunk"] + before + ["--out", str(tmp_path / "j"), "--first", "7",
                                      "--last", "8"]) == 2
    assert "no plate 5" in capsys.readouterr().err
    # frames the chain does not pass are not needed: from 1 to 4 never reads frame 5
    assert main(["chunk"] + before + ["--out", str(tmp_path / "k"), "--first", "2",
                                      "--last", "4"]) == 0
    capsys.readouterr()


def test_the_open_job_template_validates_and_runs_one_chunk(shot, tmp_path):
    template = ROOT / "jobs" / "autostroke_chunks.yaml"
    openjd = [sys.executable, "-m", "openjd"]
    check = subprocess.run(openjd + ["check", str(template)], capture_output=True, text=True)
    assert check.returncode == 0, check.stdout + check.stderr
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    # the README's form: paths relative to where the job is run from (each task runs in a
    # session folder of its own, so a relative sequence kept as text found no frames)
    out = os.path.relpath(tmp_path, shot["root"])
    run = subprocess.run(openjd + [
        "run", str(template), "--step", "TextureChunks",
        "-p", "StyleFile=style.npz", "-p", "Sequence=frames/frame_####.png",
        "-p", f"OutputDir={out}", "-p", "FirstFrame=1", "-p", f"LastFrame={FRAMES}",
        "-p", "ChunkSize=6", "-p", "Boil=hold", "-p", f"Python={sys.executable}",
        "--task-param", "ChunkStart=13"], capture_output=True, text=True, env=env,
        timeout=300, cwd=shot["root"])
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    assert frames_in(tmp_path) == list(range(13, 19))
    assert same_files(tmp_path, shot["one"], range(13, 19)) == []


def test_the_chunk_command_says_what_is_wrong(tmp_path):
    done = subprocess.run([sys.executable, "-m", "autostroke_farm", "chunk", "--style",
                           str(tmp_path / "none.npz"), "--sequence", str(tmp_path), "--out",
                           str(tmp_path), "--first", "1", "--last", "2"],
                          capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 2 and "does not exist" in done.stderr


def test_the_farm_side_is_never_bundled_in_the_extension():
    sys.path.insert(0, str(ROOT))
    import build

    stage = build.stage_package([], {})
    names = {p.relative_to(stage).parts[0] for p in stage.rglob("*")}
    assert "autostroke_farm" not in names and "jobs" not in names
    for path in (stage / "core").rglob("*.py"):
        for line in path.read_text().splitlines():
            words = line.split()
            if words[:1] in (["import"], ["from"]) and len(words) > 1:
                assert words[1].split(".")[0] not in ("dask", "distributed", "openjd"), path
    assert not any("dask" in w or "openjd" in w for w in build.WHEEL_REQUIREMENTS)


def test_a_damaged_frame_or_style_file_is_a_sentence_however_it_is_damaged(shot, tmp_path):
    from core.shotfiles import read_frame

    style = load_style(shot["style"])
    write_chunk(style, open_sequence(shot["pattern"]), 2, 2, tmp_path)
    good = frame_path(tmp_path, 2).read_bytes()
    rng = np.random.default_rng(3)
    bad = tmp_path / "bad.npz"
    for trial in range(60):                 # bytes flipped anywhere: zlib, headers, zip
        data = bytearray(good)
        for at in rng.integers(0, len(data), 3):
            data[at] ^= 0xFF
        bad.write_bytes(bytes(data))
        for read in (read_frame, load_style):
            try:
                read(bad)
            except ValueError as exc:
                assert "write it again" in str(exc) or "is not an Autostroke" in str(exc)
