"""A single background thread that runs submitted calls in order.

Like a one-worker ``ThreadPoolExecutor``, but the thread is a daemon: it never delays the
interpreter's exit.  The executor joins its threads at exit, and under Blender 4.5 that join
deadlocks with Blender's own shutdown (measured: a process that had run one synthesis never
exited); an idle daemon worker has nothing worth waiting for.
"""

from __future__ import annotations

import queue
import threading
from concurrent.futures import Future

__all__ = ["DaemonWorker"]


class DaemonWorker:
    """Run callables one at a time, in submission order, on one daemon thread."""

    def __init__(self, name: str):
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._loop, name=name, daemon=True)
        self._thread.start()

    def submit(self, fn, *args, **kwargs) -> Future:
        fut: Future = Future()
        self._queue.put((fut, fn, args, kwargs))
        return fut

    def shutdown(self) -> None:
        """Stop after the calls already submitted (does not wait for them)."""
        self._queue.put(None)

    def _loop(self) -> None:
        while True:
            item = self._queue.get()
            if item is None:
                return
            fut, fn, args, kwargs = item
            if not fut.set_running_or_notify_cancel():
                continue
            try:
                fut.set_result(fn(*args, **kwargs))
            except BaseException as exc:          # handed to whoever waits on the future
                fut.set_exception(exc)
