"""One Dask task per chunk, on a scheduler you name or on a local cluster."""

from __future__ import annotations

import time
import uuid
from pathlib import Path

from core.shotfiles import remove_partial_files

from .chunks import plan_chunks, run_chunk


def run_job(style_file, sequence: str, first: int, last: int, out, *, chunk_size: int = 24,
            scheduler: str | None = None, workers: int = 2, retries: int = 3,
            boil: str = "hold", movie_first: int | None = None, client=None) -> dict:
    """Submit every chunk of ``first``..``last`` and wait for all of them.

    Parameters
    ----------
    scheduler : str, optional
        ``tcp://HOST:8786`` of a running Dask scheduler; without it a ``LocalCluster`` of
        ``workers`` processes (one thread each) is started for the job.
    retries : int
        Times a chunk that raised is tried again (a chunk on a worker that died is
        rescheduled by Dask itself).
    client : dask.distributed.Client, optional
        Use this client instead (tests, or a pipeline that already has one).

    Returns
    -------
    dict with ``chunks`` (list of (first, last)), ``files`` (frame files, in frame
    order) and ``seconds``.
    """
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError as exc:                      # the farm extra is optional
        raise RuntimeError("Dask is not installed: pip install '.[farm]' (dask[distributed])"
                           " to run a shot on a cluster.") from exc
    chunks = plan_chunks(first, last, chunk_size)
    out = Path(out)
    if not scheduler:                  # a remote farm's workers make it on their storage
        out.mkdir(parents=True, exist_ok=True)
    own_cluster = own_client = None
    if client is None:
        if scheduler:
            client = own_client = Client(scheduler)
        else:
            own_cluster = LocalCluster(n_workers=int(workers), threads_per_worker=1,
                                       processes=True, dashboard_address=None)
            client = own_client = Client(own_cluster)
    t0 = time.perf_counter()
    token = uuid.uuid4().hex[:8]
    try:
        futures = [client.submit(run_chunk, str(style_file), str(sequence), a, b, str(out),
                                 boil=boil, movie_first=movie_first, opencv_threads=1,
                                 key=f"autostroke-chunk-{a}-{b}-{token}", retries=retries,
                                 pure=False)
                   for a, b in chunks]
        files = [p for f in futures for p in f.result()]
    finally:
        if own_client is not None:
            own_client.close()
        if own_cluster is not None:
            own_cluster.close()
    # every writer is done: files a killed worker was writing can go
    if out.is_dir():
        remove_partial_files(out)
    return {"chunks": chunks, "files": files, "seconds": time.perf_counter() - t0}
