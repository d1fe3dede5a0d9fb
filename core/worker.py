"""A single background thread that runs submitted calls in order, and cooperative cancel.

Like a one-worker ``ThreadPoolExecutor``, but the thread is a daemon: it never delays the
interpreter's exit.  The executor joins its threads at exit, and under Blender 4.5 that join
deadlocks with Blender's own shutdown (a process that had run one synthesis never exited);
an idle daemon worker has nothing worth waiting for.

At the interpreter's exit every worker is stopped and waited for (up to
:data:`EXIT_WAIT` seconds in all): a process that ends while a worker is inside OpenCV is
aborted ("terminate called without an active exception"), which a headless job that ends
right after an operator did on every exit during a reference analysis.  Whoever submitted
cancellable calls cancels them first (the add-on does at exit), so the wait is short.

Long computations call :func:`check_cancelled` between steps (synthesis does, once per EM
iteration).  A call submitted with a :class:`CancelToken` raises :class:`Cancelled` there
once the token is set, so whoever waits on it can stop a computation it no longer wants.
"""

from __future__ import annotations

import atexit
import os
import queue
import threading
import time
from concurrent.futures import Future
from contextlib import contextmanager

__all__ = ["CancelToken", "Cancelled", "DaemonWorker", "check_cancelled", "EXIT_WAIT"]

EXIT_WAIT = 10.0
"""Seconds the interpreter's exit waits, in all, for the workers' threads to end; a
cancelled reference analysis or fill stops at its next check, well within this."""

_THREADS: list = []
"""(thread, queue) of every worker started in this process, pruned as threads end: a
worker object may be gone (its controller closed) while its thread still computes."""
_THREADS_LOCK = threading.Lock()


def _join_at_exit() -> None:
    deadline = time.monotonic() + EXIT_WAIT
    with _THREADS_LOCK:
        running = [(t, q) for t, q in _THREADS if t.is_alive()]
    for _, jobs in running:
        jobs.put(None)                   # an idle worker ends at once; a busy one after
    for thread, _ in running:
        thread.join(max(deadline - time.monotonic(), 0.0))


atexit.register(_join_at_exit)


class Cancelled(Exception):
    """The computation was cancelled by its caller (not an error in its input)."""


class CancelToken:
    """A flag a caller sets to stop the computation it submitted."""

    def __init__(self):
        self._event = threading.Event()

    def cancel(self) -> None:
        self._event.set()

    @property
    def cancelled(self) -> bool:
        return self._event.is_set()


_current = threading.local()


def check_cancelled() -> None:
    """Raise :class:`Cancelled` when the call running on this thread was cancelled."""
    token = getattr(_current, "token", None)
    if token is not None and token.cancelled:
        raise Cancelled("The computation was cancelled.")


class DaemonWorker:
    """Run callables one at a time, in submission order, on one daemon thread."""

    def __init__(self, name: str):
        self._name = name
        self._held: list | None = None
        self._start()

    def _start(self) -> None:
        self._pid = os.getpid()
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._loop, args=(self._queue,),
                                        name=self._name, daemon=True)
        self._thread.start()
        with _THREADS_LOCK:
            _THREADS[:] = [(t, q) for t, q in _THREADS if t.is_alive()]
            _THREADS.append((self._thread, self._queue))

    def submit(self, fn, *args, **kwargs) -> Future:
        return self.submit_cancellable(None, fn, *args, **kwargs)

    def submit_cancellable(self, token: CancelToken | None, fn, *args, **kwargs) -> Future:
        """Like :meth:`submit`; :func:`check_cancelled` inside ``fn`` watches ``token``.

        A call whose token is set before it starts does not run: its future raises
        :class:`Cancelled`.
        """
        if os.getpid() != self._pid:
            # a forked child inherits this object but not its thread (and maybe a queue
            # whose lock the thread held): start afresh there
            self._held = None
            self._start()
        fut: Future = Future()
        item = (fut, token, fn, args, kwargs)
        if self._held is not None:
            self._held.append(item)
        else:
            self._queue.put(item)
        return fut

    @contextmanager
    def held(self):
        """Calls submitted inside this block start only when it ends.

        For a caller with a deadline (a UI thread's timer tick): a call started at once
        would compete for the interpreter lock with the rest of the caller's work.  Use it
        from the one thread that submits.
        """
        if self._held is not None:              # already held by an outer block
            yield
            return
        self._held = []
        try:
            yield
        finally:
            items, self._held = self._held, None
            for item in items:
                self._queue.put(item)

    def shutdown(self) -> None:
        """Stop after the calls already submitted (does not wait for them)."""
        self._queue.put(None)

    @staticmethod
    def _loop(jobs: queue.SimpleQueue) -> None:
        while True:
            item = jobs.get()
            if item is None:
                return
            fut, token, fn, args, kwargs = item
            if not fut.set_running_or_notify_cancel():
                continue
            _current.token = token
            try:
                if token is not None and token.cancelled:
                    raise Cancelled("The computation was cancelled before it started.")
                fut.set_result(fn(*args, **kwargs))
            except BaseException as exc:          # handed to whoever waits on the future
                fut.set_exception(exc)
            finally:
                _current.token = None
