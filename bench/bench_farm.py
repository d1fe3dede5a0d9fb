"""Benchmark of a shot in chunks: one process against a 2-worker Dask LocalCluster.

Run with ``python build.py bench farm`` (needs the farm extra: dask[distributed]).  A
96-frame shot (the moving cut-out of ``fixtures/sequences.py`` at 512 x 512, ~1,000 strokes
a frame, PNG frames on disk), carried in hold mode: once by one process, then as 4 chunks
of 24 frames on a ``LocalCluster`` of 2 worker processes.  Prints and writes
``bench/results/farm.json``: time per frame each way, the speed-up (the VM has 2
cores, shared), whether the files are identical, and the time to read the 96 result
files back (the core side of the import step; writing them into Blender is the add-on's).
"""

from __future__ import annotations

import filecmp
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.machine import write_results  # noqa: E402
from core.sequence import open_sequence  # noqa: E402
from core.shotfiles import frame_path, load_style, read_frame, save_style, write_chunk  # noqa: E402,E501
from fixtures.sequences import hatch_style, moving_sequence  # noqa: E402

FRAMES = 96
SIZE = 512
SPACING = 5.75
CHUNK = 24


def main() -> None:
    import argparse

    argparse.ArgumentParser(description=(__doc__ or "").strip().splitlines()[0]).parse_args()
    from dask.distributed import Client, LocalCluster

    from autostroke_farm.dask_job import run_job

    work = Path(tempfile.mkdtemp(prefix="autostroke-farm-bench-"))
    try:
        seq = moving_sequence("object", n_frames=FRAMES, size=SIZE)
        seq.write_pngs(work / "frames")
        save_style(hatch_style(seq, spacing=SPACING), work / "style.npz")
        pattern = str(work / "frames" / "frame_####.png")
        load = list(os.getloadavg())

        t0, cpu0 = time.perf_counter(), time.process_time()
        write_chunk(load_style(work / "style.npz"), open_sequence(pattern), 1, FRAMES,
                    work / "one")
        one = time.perf_counter() - t0
        cpu_one = time.process_time() - cpu0

        t0 = time.perf_counter()
        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                          dashboard_address=None) as cluster, Client(cluster) as client:
            started = time.perf_counter() - t0
            before = client.run(time.process_time)
            done = run_job(work / "style.npz", pattern, 1, FRAMES, work / "dask",
                           chunk_size=CHUNK, client=client)
            after = client.run(time.process_time)
            cpu_cluster = sum(after[w] - before[w] for w in after)
        farm = done["seconds"]

        identical = all(filecmp.cmp(frame_path(work / "one", f), frame_path(work / "dask", f),
                                    shallow=False) for f in range(1, FRAMES + 1))
        t0 = time.perf_counter()
        strokes = [len(read_frame(frame_path(work / "dask", f)).strokes)
                   for f in range(1, FRAMES + 1)]
        read = time.perf_counter() - t0
    finally:
        shutil.rmtree(work, ignore_errors=True)

    results = {
        "note": "2-core VM shared with other tenants; one run each way",
        "load_average_at_start": load, "load_average_at_end": list(os.getloadavg()),
        "frames": FRAMES, "size": SIZE, "chunks": len(done["chunks"]), "chunk_frames": CHUNK,
        "strokes_per_frame_median": sorted(strokes)[len(strokes) // 2],
        "one_process_s": one, "one_process_ms_per_frame": 1e3 * one / FRAMES,
        "cluster_start_s": started,
        "cluster_s": farm, "cluster_ms_per_frame": 1e3 * farm / FRAMES,
        "speed_up": one / farm, "speed_up_with_start": one / (farm + started),
        "cpu_one_process_s": cpu_one, "cpu_cluster_workers_s": cpu_cluster,
        "cpu_ratio_cluster_to_one": cpu_cluster / cpu_one,
        "files_identical": identical,
        "read_96_files_s": read, "read_ms_per_frame": 1e3 * read / FRAMES,
    }
    print(f"one process: {results['one_process_ms_per_frame']:.0f} ms/frame; "
          f"2 workers, {results['chunks']} chunks: {results['cluster_ms_per_frame']:.0f} "
          f"ms/frame (cluster start {started:.1f} s); speed-up {results['speed_up']:.2f} "
          f"({results['speed_up_with_start']:.2f} with the start); files identical: "
          f"{identical}; CPU seconds {cpu_one:.1f} one process, {cpu_cluster:.1f} the two "
          f"workers; reading the 96 files back: {read:.2f} s "
          f"({results['strokes_per_frame_median']} strokes a frame)")
    write_results("farm", results)


if __name__ == "__main__":
    main()
