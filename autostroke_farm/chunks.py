"""Chunks of a shot and the work of one chunk (no Dask here)."""

from __future__ import annotations

from pathlib import Path

from core.sequence import MOVIE_SUFFIXES, PlateNumbers, open_sequence
from core.shotfiles import load_style, write_chunk


def parse_frames(text: str) -> tuple[int, int]:
    """``"1-96"`` -> (1, 96); ``"12"`` -> (12, 12)."""
    parts = str(text).replace(":", "-").split("-")
    try:
        if len(parts) == 1:
            first = last = int(parts[0])
        elif len(parts) == 2:
            first, last = int(parts[0]), int(parts[1])
        else:
            raise ValueError
    except ValueError:
        raise ValueError(f"Frames must be FIRST-LAST (e.g. 1-96), got {text!r}.") from None
    if last < first:
        raise ValueError(f"The last frame ({last}) comes before the first ({first}).")
    return first, last


def plan_chunks(first: int, last: int, size: int) -> list[tuple[int, int]]:
    """Frames ``first``..``last`` cut into chunks of ``size`` (the last may be shorter)."""
    if int(size) < 1:
        raise ValueError(f"The chunk size must be at least one frame, got {size}.")
    return [(a, min(a + int(size) - 1, int(last))) for a in range(int(first), int(last) + 1,
                                                                 int(size))]


def run_chunk(style_file, sequence: str, first: int, last: int, out, *, boil: str = "hold",
              movie_first: int | None = None, opencv_threads: int | None = None
              ) -> list[str]:
    """Load the style and the sequence, compute frames ``first``..``last``, write them.

    Frames are scene frames: each reads the plate Blender showed there, by the numbering
    the style was exported with (its ``plates``: a sequence's frame offset, a movie's
    start); ``movie_first``, given, numbers a movie's first frame instead, and a style
    without numbering reads the plate whose number is the frame.

    Returns the frame files' paths (as strings, so a Dask result pickles small).
    """
    if opencv_threads is not None:
        import cv2

        cv2.setNumThreads(int(opencv_threads))
    style = load_style(style_file)
    reader = plate_reader(style, sequence, movie_first)
    check_plates(reader, style, first, last)
    paths = write_chunk(style, reader, first, last, Path(out), boil=boil)
    return [str(p) for p in paths]


def plate_reader(style, sequence: str, movie_first: int | None = None):
    """The reader of ``sequence``'s plates by scene frame for ``style`` (see
    :func:`run_chunk`)."""
    movie = Path(sequence).suffix.lower() in MOVIE_SUFFIXES
    if movie_first is not None and not movie:
        raise ValueError(f"--movie-first numbers a movie's frames, and {sequence!r} is not a "
                         "movie (its files' numbers say which plate is which); leave it "
                         "out.")
    if style.plates is not None and not (movie and movie_first is not None):
        return PlateNumbers(open_sequence(sequence), style.plates)
    return open_sequence(sequence, first=1 if movie_first is None else movie_first)


def check_plates(reader, style, first: int, last: int) -> None:
    """Refuse, in a sentence, a range whose plates are not all there: before any frame is
    computed, and before a farm retries a chunk that cannot succeed.  The plates checked
    are every one the carry reads (:func:`core.animation.frames_read`): the style's own
    frame and every frame between it and the range too (the chain's anchors), which every
    chunk after a missing one would fail on."""
    from core.animation import frames_read

    first, last = int(first), int(last)
    for frame in frames_read(style.frame, range(first, last + 1)):
        if not reader.has(frame):
            plate = reader.plate(frame) if hasattr(reader, "plate") else frame
            on_the_way = "" if first <= frame <= last else (
                f", which the carry from frame {style.frame} reads on its way to frames "
                f"{first}-{last}")
            raise ValueError(f"The sequence has no plate {plate} for frame {frame}"
                             f"{on_the_way}; render or copy it, or run a range the sequence "
                             "covers.")
