"""Reference sequences without Blender: numbered image files or a movie, frame by frame.

A reader turns a frame number into an RGB array; :class:`ReferenceCache` turns it into an
analysed :class:`core.Reference`, keeping the most recently used ones under a byte budget.
The carry functions (:mod:`core.animation`) take any callable ``frame -> (H, W, 3) uint8``,
so the add-on can pass one that reads through Blender instead.

Frame numbers are Blender's: the first frame of a movie is 1 unless told otherwise, and an
image sequence's frames are the numbers in its file names.
"""

from __future__ import annotations

import re
import threading
from collections import OrderedDict
from pathlib import Path
from typing import Callable

import cv2
import numpy as np

from .reference import Reference

__all__ = ["ImageSequence", "MovieSequence", "PlateNumbers", "ReferenceCache", "open_sequence",
           "reference_from_pixels", "reference_bytes", "sequence_frame", "IMAGE_SUFFIXES"]

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".exr", ".bmp", ".webp")

_TRAILING_NUMBER = re.compile(r"(\d+)(?=\D*$)")
_HASHES = re.compile(r"#+")
_PRINTF = re.compile(r"%0?(\d*)d")


def _to_rgb(data: np.ndarray, what: str) -> np.ndarray:
    """OpenCV's BGR(A)/grey pixels as (H, W, 3) RGB, keeping the bit depth."""
    if data is None:
        raise ValueError(f"OpenCV could not read {what}: the file is damaged or in a format "
                         "it does not read; render or save that frame again (PNG or JPEG).")
    if data.ndim == 2:
        return np.repeat(data[:, :, None], 3, axis=2)
    if data.shape[2] == 4:
        # composited over white, as Reference does for a still image with alpha
        top = float(np.iinfo(data.dtype).max) if data.dtype.kind == "u" else 1.0
        rgb = data[:, :, 2::-1].astype(np.float32)
        alpha = data[:, :, 3:4].astype(np.float32) / top
        return np.round(rgb * alpha + top * (1.0 - alpha)).astype(data.dtype)
    return np.ascontiguousarray(data[:, :, 2::-1])


class ImageSequence:
    """Numbered image files: a folder of them, a ``####`` / ``%04d`` pattern, or a list.

    Parameters
    ----------
    source : str or Path
        A folder (every image file in it whose name ends in a number), or a pattern such as
        ``"shot/frame_####.png"`` or ``"shot/frame_%04d.png"`` (the hashes or the printf
        field stand for the frame number), or one file of the sequence
        (``"shot/frame_0001.png"``: the other files with the same name around the number).

    Attributes
    ----------
    paths : dict of int to Path
        Frame number to file.
    """

    def __init__(self, source):
        self.paths = _sequence_files(Path(source))
        if not self.paths:
            raise ValueError(f"No numbered image files found for {str(source)!r}; give a "
                             "folder of frames or a pattern like frame_####.png.")

    @property
    def frames(self) -> list[int]:
        """The frame numbers present, ascending."""
        return sorted(self.paths)

    def has(self, frame: int) -> bool:
        """Whether the sequence holds ``frame``."""
        return int(frame) in self.paths

    def __call__(self, frame: int) -> np.ndarray:
        """(H, W, 3) RGB array of ``frame`` (uint8 or uint16, as stored)."""
        frame = int(frame)
        if frame not in self.paths:
            lo, hi = self.frames[0], self.frames[-1]
            raise ValueError(f"Frame {frame} is not in the sequence (frames {lo}-{hi}, "
                             f"{len(self.paths)} files).")
        path = self.paths[frame]
        return _to_rgb(cv2.imread(str(path), cv2.IMREAD_UNCHANGED), repr(str(path)))


def _sequence_files(source: Path) -> dict[int, Path]:
    if source.is_dir():
        found = {}
        for p in sorted(source.iterdir()):
            m = _TRAILING_NUMBER.search(p.stem)
            if p.suffix.lower() in IMAGE_SUFFIXES and m:
                found.setdefault(int(m.group(1)), p)
        return found
    name = source.name
    m_hash, m_printf = _HASHES.search(name), _PRINTF.search(name)
    if m_hash or m_printf:
        m = m_hash or m_printf
        prefix, suffix = name[:m.start()], name[m.end():]
    else:
        m = _TRAILING_NUMBER.search(source.stem)
        if not m or not source.is_file():
            return {}
        prefix, suffix = source.stem[:m.start()], source.stem[m.end():] + source.suffix
    pattern = re.compile(re.escape(prefix) + r"(\d+)" + re.escape(suffix) + "$")
    folder = source.parent
    if not folder.is_dir():
        return {}
    found = {}
    for p in sorted(folder.iterdir()):
        mm = pattern.match(p.name)
        if mm:
            found.setdefault(int(mm.group(1)), p)
    return found


class MovieSequence:
    """A movie file read with ``cv2.VideoCapture``; frame ``first`` is the movie's first.

    Reading frames in order decodes each once; a jump backwards or far ahead seeks.  One
    capture is shared, so calls are serialised by a lock (OpenCV's capture is not
    thread-safe).

    Parameters
    ----------
    path : str or Path
    first : int
        Frame number of the movie's first frame (Blender's default is 1).
    """

    def __init__(self, path, first: int = 1):
        self.path = Path(path)
        if not self.path.is_file():
            raise ValueError(f"Movie {str(self.path)!r} does not exist; check the path.")
        self.first = int(first)
        self._capture = cv2.VideoCapture(str(self.path))
        if not self._capture.isOpened():
            raise ValueError(f"OpenCV could not open {str(self.path)!r} as a movie; "
                             "convert it to an image sequence or to H.264/MJPEG.")
        self.count = int(self._capture.get(cv2.CAP_PROP_FRAME_COUNT))
        self._next = 0                    # index the capture will decode next
        self._lock = threading.Lock()

    @property
    def frames(self) -> list[int]:
        return list(range(self.first, self.first + self.count))

    def has(self, frame: int) -> bool:
        """Whether the movie holds ``frame``."""
        return 0 <= int(frame) - self.first < self.count

    def __call__(self, frame: int) -> np.ndarray:
        """(H, W, 3) uint8 RGB array of ``frame``."""
        index = int(frame) - self.first
        if not 0 <= index < self.count:
            raise ValueError(f"Frame {frame} is not in the movie (frames {self.first}-"
                             f"{self.first + self.count - 1}).")
        with self._lock:
            if index != self._next:
                self._capture.set(cv2.CAP_PROP_POS_FRAMES, index)
            ok, data = self._capture.read()
            self._next = index + 1 if ok else -1
        if not ok:
            raise ValueError(f"OpenCV could not decode frame {frame} of "
                             f"{str(self.path)!r}.")
        return _to_rgb(data, f"frame {frame} of {str(self.path)!r}")

    def close(self) -> None:
        with self._lock:
            self._capture.release()


MOVIE_SUFFIXES = (".mp4", ".mov", ".avi", ".mkv", ".webm", ".m4v", ".mpg", ".mpeg")


def sequence_frame(scene_frame: int, start: int, offset: int, duration: int,
                   cyclic: bool) -> int:
    """The frame of an image sequence or movie shown at ``scene_frame``, as Blender counts.

    ``start``, ``offset``, ``duration`` and ``cyclic`` are the image user's
    ``frame_start``, ``frame_offset``, ``frame_duration`` and ``use_cyclic``.  Frames before
    the start hold the first, after the end the last (or wrap around when cyclic); the
    offset is added last.  Returns the sequence's frame number (1 for the first file or
    movie frame when the offset is 0).

    Examples
    --------
    >>> sequence_frame(1, 1, 1000, 48, False), sequence_frame(60, 1, 0, 48, False)
    (1001, 48)
    """
    duration = max(int(duration), 1)
    frame = int(scene_frame) - int(start) + 1
    if cyclic:
        frame %= duration
        if frame <= 0:
            frame += duration
    frame = min(max(frame, 1), duration)
    return frame + int(offset)


class PlateNumbers:
    """A reader of scene frames over a reader of a sequence's own frame numbers: frame
    ``f`` reads the plate Blender shows at scene frame ``f`` (:func:`sequence_frame` with
    the image user's ``numbering``, (start, offset, duration, cyclic))."""

    def __init__(self, reader, numbering):
        start, offset, duration, cyclic = numbering
        self.reader = reader
        self.numbering = (int(start), int(offset), int(duration), bool(cyclic))

    def plate(self, frame: int) -> int:
        """The plate number shown at scene frame ``frame``."""
        return sequence_frame(frame, *self.numbering)

    def has(self, frame: int) -> bool:
        """Whether the plate shown at scene frame ``frame`` is there."""
        return self.reader.has(self.plate(frame))

    def __call__(self, frame: int) -> np.ndarray:
        return self.reader(self.plate(frame))


def open_sequence(source, first: int = 1):
    """A reader for ``source``: an :class:`ImageSequence` or a :class:`MovieSequence`.

    Parameters
    ----------
    source : str or Path
        A movie file (by its suffix), or an image sequence: a folder, a pattern with
        ``#`` for the frame number, or one of its numbered files.
    first : int, default 1
        The scene frame of a movie's first frame (image sequences are numbered by their
        file names).

    Returns
    -------
    ImageSequence or MovieSequence
        ``reader(frame)`` gives that frame's (H, W, 3) uint8 RGB image; ``reader.frames``
        the frame numbers there are.

    Examples
    --------
    >>> import tempfile, cv2, numpy as np
    >>> folder = tempfile.mkdtemp()
    >>> for f in (1, 2):
    ...     _ = cv2.imwrite(f"{folder}/shot_{f:04d}.png", np.full((4, 6, 3), 10 * f, np.uint8))
    >>> reader = open_sequence(folder)
    >>> reader.frames, reader(2).shape, int(reader(2)[0, 0, 0])
    ([1, 2], (4, 6, 3), 20)
    """
    path = Path(source)
    if path.suffix.lower() in MOVIE_SUFFIXES:
        return MovieSequence(path, first)
    return ImageSequence(path)


def reference_bytes(ref: Reference) -> int:
    """Bytes held by ``ref``'s pixels and every feature computed so far."""
    total = 0
    for value in vars(ref).values():
        for arr in (value if isinstance(value, (tuple, list)) else
                    value.values() if isinstance(value, dict) else (value,)):
            if isinstance(arr, np.ndarray):
                total += arr.nbytes
    return total


class ReferenceCache:
    """Analysed references of a sequence, most recently used first, under a byte budget.

    Parameters
    ----------
    reader : callable
        ``reader(frame) -> (H, W, 3)`` RGB array (uint8, uint16 or float in [0, 1]).
    budget_bytes : int
        Bytes the cached references (pixels and computed features) may hold together.
        The newest reference is always kept, even alone over budget.

    Notes
    -----
    References are built directly, not through :meth:`Reference.from_array`'s own small
    content cache, so the budget here is the only thing holding them.  Features are
    computed lazily, so a reference grows after it was cached; sizes are re-measured on
    every :meth:`get` and the oldest references are evicted until the total fits.
    """

    def __init__(self, reader: Callable[[int], np.ndarray], budget_bytes: int = 512 * 2**20):
        if not callable(reader):
            raise ValueError("reader must be a callable frame -> RGB array.")
        if int(budget_bytes) <= 0:
            raise ValueError(f"budget_bytes must be positive, got {budget_bytes}.")
        self.reader = reader
        self.budget_bytes = int(budget_bytes)
        self._refs: "OrderedDict[int, Reference]" = OrderedDict()
        self._last: tuple | None = None                # (pixels, reference) read last
        self._lock = threading.Lock()
        self.reads = 0                                  # frames read from the reader

    def get(self, frame: int) -> Reference:
        """The reference of ``frame``, read and cached on first use."""
        frame = int(frame)
        with self._lock:
            ref = self._refs.get(frame)
            if ref is not None:
                self._refs.move_to_end(frame)
        if ref is None:
            pixels = self.reader(frame)
            self.reads += 1
            last = self._last
            # a reader that hands back the very same array (a still image for every
            # frame) gets the same analysed reference, not one more per frame
            ref = last[1] if last is not None and last[0] is pixels else \
                reference_from_pixels(pixels)
            self._last = (pixels, ref)
            with self._lock:
                self._refs[frame] = ref
                self._refs.move_to_end(frame)
        self._evict()
        return ref

    def __call__(self, frame: int) -> Reference:
        return self.get(frame)

    @property
    def nbytes(self) -> int:
        with self._lock:
            return sum(reference_bytes(r) for r in self._refs.values())

    def __contains__(self, frame: int) -> bool:
        with self._lock:
            return int(frame) in self._refs

    def __len__(self) -> int:
        with self._lock:
            return len(self._refs)

    def _evict(self) -> None:
        with self._lock:
            sizes = {f: reference_bytes(r) for f, r in self._refs.items()}
            total = sum(sizes.values())
            while total > self.budget_bytes and len(self._refs) > 1:
                old, _ = self._refs.popitem(last=False)
                total -= sizes[old]


def reference_from_pixels(rgb: np.ndarray) -> Reference:
    """A :class:`Reference` of an RGB frame, without the global content cache.

    Parameters
    ----------
    rgb : (H, W, 3) array, uint8, uint16, or float in [0, 1]
    """
    arr = np.asarray(rgb)
    if arr.ndim != 3 or arr.shape[2] != 3 or arr.shape[0] < 1 or arr.shape[1] < 1:
        raise ValueError(f"A sequence frame must be an (H, W, 3) RGB array, got shape "
                         f"{arr.shape}.")
    if arr.dtype == np.uint8:
        data = arr.astype(np.float32) / 255.0          # as Reference.from_array scales
    elif arr.dtype == np.uint16:
        data = arr.astype(np.float32) / 65535.0
    elif np.issubdtype(arr.dtype, np.floating):
        if not np.all(np.isfinite(arr)):
            raise ValueError("A sequence frame contains NaN or infinite values.")
        data = np.clip(arr.astype(np.float32), 0.0, 1.0)
    else:
        raise ValueError(f"Sequence frames must be uint8, uint16 or float in [0, 1]; got "
                         f"{arr.dtype}.")
    return Reference(np.ascontiguousarray(data))
