"""The worker thread: order, cancel, hold, and a fork after a synthesis."""

import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from core.worker import CancelToken, Cancelled, DaemonWorker, check_cancelled

ROOT = Path(__file__).resolve().parents[1]


def test_calls_run_in_order_and_a_cancelled_one_stops_between_steps():
    worker = DaemonWorker("test")
    seen = []
    token = CancelToken()

    def long_job():
        for i in range(200):
            check_cancelled()
            seen.append(i)
            time.sleep(0.005)
        return "finished"

    first = worker.submit(seen.append, "a")
    job = worker.submit_cancellable(token, long_job)
    time.sleep(0.05)
    token.cancel()
    with pytest.raises(Cancelled):
        job.result(timeout=10)
    assert first.result(timeout=10) is None and seen[0] == "a" and len(seen) < 150
    late = CancelToken()
    late.cancel()
    with pytest.raises(Cancelled):
        worker.submit_cancellable(late, seen.append, "never").result(timeout=10)
    assert "never" not in seen
    worker.shutdown()


def test_held_calls_start_when_the_block_ends():
    worker = DaemonWorker("test")
    with worker.held():
        fut = worker.submit(time.perf_counter)
        time.sleep(0.05)
        assert not fut.done()
        t_end = time.perf_counter()
    assert fut.result(timeout=10) >= t_end
    worker.shutdown()


def test_a_fork_after_a_synthesis_does_not_hang():
    code = textwrap.dedent("""
        import os, sys
        sys.path.insert(0, %r)
        import numpy as np
        from core import Reference, synthesize
        from fixtures.scenes import hatch_row
        ref = Reference.from_array(np.full((96, 96, 3), 200, np.uint8))
        region = np.zeros((96, 96), bool); region[10:80, 10:80] = True
        hatch = hatch_row((30, 30), 0.7, 5, 6.0, 8)
        synthesize(hatch, ref, region, radius=6.0, iterations=3)
        pid = os.fork()
        if pid == 0:
            out = synthesize(hatch, ref, region, radius=6.0, iterations=3)
            os._exit(0 if len(out) > 20 else 3)
        _, status = os.waitpid(pid, 0)
        sys.exit(os.waitstatus_to_exitcode(status))
    """) % str(ROOT)
    done = subprocess.run([sys.executable, "-c", code], timeout=120, capture_output=True,
                          text=True)
    assert done.returncode == 0, done.stderr[-2000:]
