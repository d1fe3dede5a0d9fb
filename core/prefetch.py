"""A reference's first-suggestion features, computed on a thread when a session starts.

A first suggestion converts the reference to Lab at once (its first stroke's colour), then
needs the segmentation (the strokes' material) and, once the region is found, the tangent
field (the strokes' orientation).  Both are OpenCV and numpy work that lets go of the GIL,
so a thread computes them while the session's first strokes convert and group: a
two-core machine then does them side by side.  Features are the reference's own cached
properties, so what the thread has not finished the caller computes or waits for, and the
values are the same either way.

A fork and the interpreter's exit wait for running threads: a child would otherwise inherit
OpenCV's locks held by a thread it does not have, and a thread cut off inside OpenCV at exit
aborts the process.
"""

from __future__ import annotations

import atexit
import os
import threading

__all__ = ["PREFETCH_PIXELS", "PREFETCHED", "prefetch_features", "wait_for_prefetches"]

PREFETCH_PIXELS = 1024 * 1024
"""References up to this many pixels are prefetched (about 0.1-0.3 s of work at this size).
Larger ones are left to their caller, which can analyse them where it can cancel and report
the work (the add-on does so on its worker before it starts a session)."""

PREFETCHED = ("labels", "_tangent")
"""The :class:`core.Reference` properties computed, in this order."""

_RUNNING: set[threading.Thread] = set()
_LOCK = threading.Lock()


def prefetch_features(reference) -> threading.Thread | None:
    """Start computing :data:`PREFETCHED` of ``reference`` on a daemon thread.

    Parameters
    ----------
    reference : core.Reference

    Returns
    -------
    threading.Thread or None
        The thread, or None when every feature is computed already or the reference has
        more than :data:`PREFETCH_PIXELS` pixels.
    """
    missing = [name for name in PREFETCHED if name not in reference.__dict__]
    h, w = reference.shape
    if not missing or h * w > PREFETCH_PIXELS:
        return None
    thread = threading.Thread(target=_compute, args=(reference, missing),
                              name="autostroke-prefetch", daemon=True)
    with _LOCK:
        _RUNNING.add(thread)
        thread.start()
    return thread


def _compute(reference, names) -> None:
    try:
        for name in names:
            getattr(reference, name)
    finally:
        with _LOCK:
            _RUNNING.discard(threading.current_thread())


def wait_for_prefetches() -> None:
    """Block until every running prefetch has finished."""
    with _LOCK:
        running = list(_RUNNING)
    for thread in running:
        thread.join()


os.register_at_fork(before=wait_for_prefetches)
atexit.register(wait_for_prefetches)
