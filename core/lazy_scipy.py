"""The scipy names core uses, imported on a thread while the first suggestion is prepared.

``scipy.spatial`` (for :class:`scipy.spatial.cKDTree`) brings ``scipy.sparse``,
``scipy.sparse.linalg``, ``scipy.linalg`` and ``scipy.special`` with it, about as long to
import as numpy and OpenCV together, yet the first suggestion needs none of them until
its first nearest-neighbour query: the reference's Lab, labels and region come first, in
OpenCV, which lets go of the GIL.  So the first import of this module starts a thread that
imports them, and each name here imports its module where it is called (Python's import
lock makes a caller wait for a thread still importing it).  A fork and the interpreter's
exit wait for the thread, so no child inherits a half-imported module and no import is
cut off inside an extension's initialisation.

Names
-----
cKDTree(data, ...)
    :class:`scipy.spatial.cKDTree` (the class itself is ``scipy.spatial.cKDTree``).
coo_matrix(...), connected_components(...)
    :func:`scipy.sparse.coo_matrix`, :func:`scipy.sparse.csgraph.connected_components`.
special
    :mod:`scipy.special`, its attributes read when first used.
"""

from __future__ import annotations

import atexit
import importlib
import os
import threading

__all__ = ["cKDTree", "coo_matrix", "connected_components", "special", "wait"]

MODULES = ("scipy.spatial", "scipy.sparse.csgraph", "scipy.special")
"""What the thread imports, in this order (``scipy.spatial`` imports the others' bulk)."""


def _import_modules() -> None:
    for name in MODULES:
        importlib.import_module(name)


_IMPORTS = threading.Thread(target=_import_modules, name="autostroke-scipy-import",
                            daemon=True)
_IMPORTS.start()
os.register_at_fork(before=_IMPORTS.join)
atexit.register(_IMPORTS.join)


def wait() -> None:
    """Block until the thread has imported :data:`MODULES` (a failed import raises when a
    name here is used)."""
    _IMPORTS.join()


def cKDTree(*args, **kwargs):  # noqa: N802 - scipy's name, so call sites read as scipy's
    """:class:`scipy.spatial.cKDTree` ``(*args, **kwargs)``."""
    from scipy.spatial import cKDTree as tree
    return tree(*args, **kwargs)


def coo_matrix(*args, **kwargs):
    """:func:`scipy.sparse.coo_matrix` ``(*args, **kwargs)``."""
    from scipy.sparse import coo_matrix as matrix
    return matrix(*args, **kwargs)


def connected_components(*args, **kwargs):
    """:func:`scipy.sparse.csgraph.connected_components` ``(*args, **kwargs)``."""
    from scipy.sparse.csgraph import connected_components as components
    return components(*args, **kwargs)


class _LazyModule:
    """A module whose import waits until one of its attributes is read."""

    def __init__(self, name: str):
        self._name = name

    def __getattr__(self, attr: str):
        return getattr(importlib.import_module(self._name), attr)

    def __repr__(self) -> str:
        return f"<lazily imported module {self._name!r}>"


special = _LazyModule("scipy.special")
