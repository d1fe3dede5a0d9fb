"""Files of a shot computed elsewhere: the style that drives it, one result per frame.

Formats (both are zip archives of ``.npy`` arrays, what :func:`numpy.load` reads, so
Blender's bundled numpy is all an importer needs):

Frame result, ``frame_<NNNNNN>.npz`` (the frame number with six digits, a minus sign
before negative ones), written by :func:`write_frame`:

=================  ============  ===========================================================
array              shape, type   meaning
=================  ============  ===========================================================
``format``         () str        ``"autostroke-frame/1"``
``frame``          () int64      the frame number
``offsets``        (M+1,) int64  stroke k's points are ``points[offsets[k]:offsets[k+1]]``
``points``         (P, 2) f8     every stroke's points, reference pixels (x right, y down)
``ids``            (M,) int64    track id: the same id on two frames is one stroke carried
``sources``        (M,) int64    index of the exemplar stroke each copies
``times``          (P,) f8       per-point attributes, present when every stroke has them
``radius``         (P,) f8
``opacity``        (P,) f8
``color``          (P, 4) f8     linear RGBA
``extra.<name>``   (P, ...)      any other per-point attribute the strokes carry
``meta``           () str        JSON list of each stroke's per-stroke attributes
``params``         () str        JSON of the frame's FillParams
``region``         (H, W/8) u8   the frame's region, ``numpy.packbits`` along rows
``region_shape``   (2,) int64    H, W
``redrawn``        () bool       the frame started a new drawing
=================  ============  ===========================================================

Files are written to a temporary name in the same folder and renamed into place
(``os.replace``, atomic on one file system), so a reader never sees half a file, and a
retried chunk that writes a frame again replaces it with the same bytes: the archive's
entries carry a fixed date, so equal results make equal files.

Style, written by :func:`save_style`: the same kind of archive with the exemplar and the
fill as strokes (``exemplar.*`` and ``strokes.*`` arrays as above), ``sources``,
``region``, ``params``, ``orientation`` (a scalar, a map, or absent for None), ``frame``
and ``seed``.
"""

from __future__ import annotations

import io
import json
from contextlib import contextmanager
from dataclasses import replace
import os
import uuid
import zipfile
from pathlib import Path
from typing import Iterable

import numpy as np

from .animation import FrameResult, Style, iter_carry
from .carry_style import parse_boil
from .inference import FillParams
from .stroke import Stroke

__all__ = ["FRAME_FORMAT", "frame_path", "write_frame", "read_frame", "save_style",
           "load_style", "write_chunk", "frames_in", "missing_frames", "remove_partial_files",
           "TEMP_MARK", "STYLE_MARK"]

FRAME_FORMAT = "autostroke-frame/1"
STYLE_FORMAT = "autostroke-style/1"
STYLE_MARK = "style.sha256"
"""File in a shot's folder: the fingerprint of the style its frames were made with."""
TEMP_MARK = ".partial-"
"""Part of the name of a file being written (``.frame_000012.npz.partial-<id>``)."""

_FIXED_DATE = (1980, 1, 1, 0, 0, 0)
_ATTRIBUTES = ("times", "radius", "opacity", "color")


def frame_path(folder, frame: int) -> Path:
    """The result file of ``frame`` in ``folder``: ``frame_NNNNNN.npz`` (six digits, a
    minus sign before them for a negative frame).

    Examples
    --------
    >>> frame_path("shot", 12).as_posix(), frame_path("shot", -3).name
    ('shot/frame_000012.npz', 'frame_-000003.npz')
    """
    frame = int(frame)
    sign = "-" if frame < 0 else ""
    return Path(folder) / f"frame_{sign}{abs(frame):06d}.npz"


def missing_frames(folder) -> list[int]:
    """Frame numbers between the first and the last result file in ``folder`` that have
    none: a chunk that failed, or one still running."""
    have = frames_in(folder)
    return sorted(set(range(have[0], have[-1] + 1)) - set(have)) if have else []


def frames_in(folder) -> list[int]:
    """Frame numbers that have a complete result file in ``folder``, ascending.

    Files being written (hidden, with :data:`TEMP_MARK` in the name) are not counted, so
    a folder a farm is still filling lists only what is finished.
    """
    out = []
    for p in Path(folder).glob("frame_*.npz"):
        try:
            out.append(int(p.stem[len("frame_"):]))
        except ValueError:
            continue
    return sorted(out)


def _pack_strokes(prefix: str, strokes: list[Stroke]) -> dict:
    sizes = np.array([len(s.points) for s in strokes], np.int64)
    arrays = {f"{prefix}offsets": np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64),
              f"{prefix}points": (np.concatenate([s.points for s in strokes])
                                  if strokes else np.zeros((0, 2)))}
    for name in _ATTRIBUTES:
        values = [getattr(s, name) for s in strokes]
        if strokes and all(v is not None for v in values):
            arrays[f"{prefix}{name}"] = np.concatenate(values)
    if strokes:
        names = set(strokes[0].extra)
        if all(set(s.extra) == names for s in strokes):
            for name in sorted(names):
                arrays[f"{prefix}extra.{name}"] = np.concatenate(
                    [np.asarray(s.extra[name]) for s in strokes])
    arrays[f"{prefix}meta"] = np.array(json.dumps([dict(s.meta) for s in strokes],
                                                  sort_keys=True, default=_json_scalar))
    return arrays


def _json_scalar(value):
    if isinstance(value, np.generic):
        return value.item()
    raise ValueError(f"Per-stroke attribute {value!r} cannot be stored; keep meta values "
                     "to numbers, strings and booleans.")


def _unpack_strokes(prefix: str, data) -> list[Stroke]:
    offsets = np.asarray(data[f"{prefix}offsets"], np.int64)
    points = np.asarray(data[f"{prefix}points"], np.float64)
    attrs = {name: np.asarray(data[f"{prefix}{name}"], np.float64) for name in _ATTRIBUTES
             if f"{prefix}{name}" in data}
    extra = {key[len(prefix) + 6:]: data[key] for key in data
             if key.startswith(f"{prefix}extra.")}
    meta = json.loads(str(data[f"{prefix}meta"]))
    # the whole file is checked once, then strokes are views into it, without each
    # Stroke checking its own arrays again
    n_points = len(points)
    if (points.ndim != 2 or points.shape[1:] != (2,) or len(offsets) != len(meta) + 1
            or offsets[0] != 0 or offsets[-1] != n_points or np.any(np.diff(offsets) < 1)):
        raise ValueError("The stroke arrays of this file do not fit together; the file is "
                         "damaged or not an Autostroke file.")
    for name, values in list(attrs.items()) + list(extra.items()):
        if len(values) != n_points:
            raise ValueError(f"Per-point attribute {name!r} has {len(values)} values for "
                             f"{n_points} points; the file is damaged.")
    for name, values in [("points", points)] + list(attrs.items()):
        if not np.all(np.isfinite(values)):
            raise ValueError(f"The file's {name} contain NaN or infinite values.")
    if "color" in attrs and attrs["color"].shape[1:] != (4,):
        raise ValueError("Per-point colours must be RGBA (4 values a point).")
    out = []
    for k in range(len(offsets) - 1):
        a, b = int(offsets[k]), int(offsets[k + 1])
        get = {n: v[a:b] for n, v in attrs.items()}
        out.append(Stroke._trusted(points[a:b], get.get("times"), get.get("radius"),
                                   get.get("opacity"), get.get("color"),
                                   {n: v[a:b] for n, v in extra.items()}, dict(meta[k])))
    return out


def _pack_region(region: np.ndarray) -> dict:
    region = np.asarray(region, bool)
    return {"region": np.packbits(region, axis=1),
            "region_shape": np.array(region.shape, np.int64)}


def _unpack_region(data) -> np.ndarray:
    h, w = (int(v) for v in data["region_shape"])
    return np.unpackbits(data["region"], axis=1, count=w).astype(bool)[:h]


def _params_json(params: FillParams) -> str:
    return json.dumps({"spacing": float(params.spacing),
                       "lightness_coeff": float(params.lightness_coeff),
                       "gradient_coeff": float(params.gradient_coeff),
                       "follow_flow": bool(params.follow_flow)}, sort_keys=True)


def _archive_bytes(arrays: dict) -> bytes:
    """A zip of .npy entries with fixed dates: equal arrays give equal bytes."""
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name in sorted(arrays):
            info = zipfile.ZipInfo(f"{name}.npy", date_time=_FIXED_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            entry = io.BytesIO()
            np.lib.format.write_array(entry, np.asanyarray(arrays[name]), allow_pickle=False)
            zf.writestr(info, entry.getvalue())
    return buffer.getvalue()


def _write_atomically(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    temp = path.with_name(f".{path.name}{TEMP_MARK}{os.getpid()}-{uuid.uuid4().hex[:8]}")
    try:
        with open(temp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(temp, path)
    finally:
        if temp.exists():
            temp.unlink()


def write_frame(folder, result: FrameResult) -> Path:
    """Write one frame's result atomically (a temporary file renamed into place).

    Parameters
    ----------
    folder : str or Path
        The shot's folder (it must exist).
    result : FrameResult
        The frame's strokes (reference pixels), track ids, sources, region and params.

    Returns
    -------
    Path
        ``frame_path(folder, result.frame)``.

    Raises
    ------
    ValueError
        If the result has not one id per stroke.

    Examples
    --------
    >>> import tempfile
    >>> import numpy as np
    >>> from core import FillParams, Stroke
    >>> from core.carry_style import FrameResult
    >>> folder = tempfile.mkdtemp()
    >>> result = FrameResult(12, [Stroke([[1.0, 2.0], [3.0, 4.0]])], np.array([7]),
    ...                      np.array([0]), np.ones((8, 8), bool), FillParams(5.0))
    >>> path = write_frame(folder, result)
    >>> frames_in(folder), read_frame(path).ids.tolist(), read_frame(path).params.spacing
    ([12], [7], 5.0)
    """
    arrays = _pack_strokes("", list(result.strokes))
    arrays.update(_pack_region(result.region))
    arrays.update({"format": np.array(FRAME_FORMAT), "frame": np.int64(result.frame),
                   "ids": np.asarray(result.ids, np.int64),
                   "sources": np.asarray(result.sources, np.int64),
                   "params": np.array(_params_json(result.params)),
                   "redrawn": np.bool_(result.redrawn)})
    if result.source_frame is not None:
        arrays["source_frame"] = np.int64(result.source_frame)
    if len(arrays["ids"]) != len(result.strokes):
        raise ValueError("A frame result needs one id per stroke.")
    path = frame_path(folder, result.frame)
    _write_atomically(path, _archive_bytes(arrays))
    return path


def read_frame(path) -> FrameResult:
    """A :class:`FrameResult` read back from :func:`write_frame`'s file.

    Parameters
    ----------
    path : str or Path
        A frame file (:func:`frame_path`).

    Returns
    -------
    FrameResult
        Equal to what was written, timings aside.

    Raises
    ------
    ValueError
        If the file is not an Autostroke frame result of this format.
    """
    data = _archive(path, "frame result", FRAME_FORMAT)
    source = data.get("source_frame")
    with _complete(path, "frame result"):
        return FrameResult(int(data["frame"]), _unpack_strokes("", data), data["ids"],
                           data["sources"], _unpack_region(data),
                           FillParams(**json.loads(str(data["params"]))),
                           redrawn=bool(data["redrawn"]),
                           source_frame=None if source is None else int(source))


@contextmanager
def _complete(path, what: str):
    """An archive that names our format but lacks an array (damaged where the names are)
    is a sentence too, as every other damage is (:func:`_archive`)."""
    try:
        yield
    except KeyError as exc:
        raise ValueError(f"{str(path)!r} is not a complete Autostroke {what} file (no "
                         f"{exc} array); write it again.") from exc


def _archive(path, what: str, fmt: str) -> dict:
    """The arrays of an Autostroke ``what`` file of format ``fmt``; ValueError, in a
    sentence, for anything else (a truncated file, another program's .npz, a text file)."""
    try:
        # the file opened here, so it is closed whatever numpy's reader fails on
        with open(Path(path), "rb") as handle:
            loaded = np.load(handle, allow_pickle=False)
            if not isinstance(loaded, np.lib.npyio.NpzFile):  # a bare .npy array
                raise ValueError("one array, not an archive")
            with loaded:
                data = dict(loaded)
    except Exception as exc:      # noqa: BLE001 - a damaged archive fails in zlib, the
        # npy header parser or zipfile, each with its own exception: all of them mean the
        # file is not readable as ours, said in one sentence (the cause stays chained)
        raise ValueError(f"{str(path)!r} is not an Autostroke {what} file ("
                         f"{type(exc).__name__}: {exc}); write it again.") from exc
    if str(data.get("format")) != fmt:
        raise ValueError(f"{str(path)!r} is not an Autostroke {what} file ({fmt}); write it "
                         "again.")
    return data


def save_style(style: Style, path) -> Path:
    """Write a :class:`Style` for workers to load (atomically).

    Parameters
    ----------
    style : Style
        The source frame's exemplar, properties, region, fill and seed.
    path : str or Path
        Where to write it (``.npz``).

    Returns
    -------
    Path
        ``path``; :func:`load_style` reads it back.
    """
    path = Path(path)
    _write_atomically(path, _style_bytes(style))
    return path


def _style_bytes(style: Style) -> bytes:
    """The style file's bytes: equal styles give equal bytes."""
    return _archive_bytes(_style_arrays(style))


def _style_arrays(style: Style) -> dict:
    arrays = _pack_strokes("exemplar.", style.exemplar)
    arrays.update(_pack_strokes("strokes.", style.strokes))
    arrays.update(_pack_region(style.region))
    arrays.update({"format": np.array(STYLE_FORMAT), "frame": np.int64(style.frame),
                   "seed": np.int64(style.seed), "sources": style.sources.astype(np.int64),
                   "params": np.array(_params_json(style.params))})
    if style.orientation is not None:
        arrays["orientation"] = np.asarray(style.orientation, np.float64)
    if style.plates is not None:
        arrays["plates"] = np.asarray(style.plates, np.int64)
    return arrays


def load_style(path) -> Style:
    """The :class:`Style` that :func:`save_style` wrote to ``path``.

    Raises
    ------
    ValueError
        If the file does not exist or is not an Autostroke style of this format.
    """
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{str(path)!r} is a folder; give the style file itself (the .npz "
                         "Export Style or core.shotfiles.save_style wrote).")
    if not path.is_file():
        raise ValueError(f"Style file {str(path)!r} does not exist; write it with "
                         "core.shotfiles.save_style.")
    data = _archive(path, "style", STYLE_FORMAT)
    orientation = data.get("orientation")
    if orientation is not None and orientation.ndim == 0:
        orientation = float(orientation)
    plates = data.get("plates")
    with _complete(path, "style"):
        return Style(int(data["frame"]), _unpack_strokes("exemplar.", data),
                     FillParams(**json.loads(str(data["params"]))), _unpack_region(data),
                     _unpack_strokes("strokes.", data), data["sources"], orientation,
                     int(data["seed"]), None if plates is None else tuple(plates.tolist()))


def write_chunk(style: Style, reader, first: int, last: int, folder, *, boil="hold",
                settings=None, cancel=None, progress=None) -> list[Path]:
    """Compute frames ``first``..``last`` from the source alone and write each file.

    Idempotent: a frame whose file is already there is not written again, and when the
    whole chunk is there nothing is computed.  The carry is deterministic, so a chunk run
    twice (a retry after a lost worker) writes the very same bytes either way.

    Parameters
    ----------
    style : Style
        What to carry (:func:`load_style` on a worker).
    reader : callable
        ``reader(frame)`` gives that frame's reference (:class:`core.sequence.ReferenceCache`
        over :func:`core.sequence.open_sequence`).
    first, last : int
        The chunk's frames, inclusive.
    folder : str or Path
        Where the frame files go.
    boil, settings, cancel, progress
        As for :func:`core.animation.iter_carry`.

    Returns
    -------
    list of Path
        The chunk's frame files, in frame order.
    """
    first, last = int(first), int(last)
    if last < first:
        raise ValueError(f"A chunk's last frame ({last}) comes before its first ({first}).")
    _claim_folder(Path(folder), style,
                  settings.boil if settings is not None else parse_boil(boil))
    frames = range(first, last + 1)
    paths = [frame_path(folder, f) for f in frames]
    missing = [f for f, p in zip(frames, paths) if not p.exists()]
    if missing:
        for result in iter_carry(style, reader, frames, boil=boil, settings=settings,
                                 cancel=cancel, progress=progress):
            if result.frame in missing:
                write_frame(folder, replace(result, source_frame=style.frame))
    return paths


def _claim_folder(folder: Path, style: Style, boil: int = 0) -> None:
    """Mark ``folder`` as holding frames of ``style`` carried with ``boil`` (a
    :func:`core.carry_style.parse_boil` count), or refuse one that holds another's.

    Frames already there are kept (a retried chunk skips them), so a chunk run again
    with a changed style or boil would silently keep the old frames; the folder's
    fingerprint (:data:`STYLE_MARK`, every chunk writes the same bytes) says they differ.
    """
    import hashlib

    # over the arrays themselves, not the compressed archive: zlib builds differ
    digest = hashlib.sha256()
    for name, array in sorted(_style_arrays(style).items()):
        array = np.ascontiguousarray(array)
        digest.update(f"{name}:{array.dtype.str}:{array.shape};".encode())
        digest.update(array.tobytes())
    if boil:
        # holding (0) adds nothing: a folder marked before the boil was part of the mark
        # keeps its mark
        digest.update(f"boil:{int(boil)};".encode())
    digest = digest.hexdigest()
    mark = folder / STYLE_MARK
    # frames first, then the mark: every writer makes the mark before its first frame,
    # so frames found with no mark after them are from before shots kept one
    unnamed = not mark.is_file() and frames_in(folder)
    if not mark.is_file():
        if unnamed:
            raise ValueError(f"The folder {str(folder)!r} holds frames of a style it does "
                             "not name (written before shots kept one); write to a new "
                             "folder, or empty that one first.")
        _create_once(mark, (digest + "\n").encode())
    held = mark.read_text().strip()
    if held != digest:
        raise ValueError(f"The folder {str(folder)!r} holds frames made with another "
                         "style or boil; write these frames to a new folder, or empty "
                         "that one first.")


def _create_once(path: Path, data: bytes) -> None:
    """Write ``path`` whole unless it exists: of two writers starting together, one
    wins and the other reads the winner's (a hard link of a complete file never
    replaces one; where links are not supported, the last rename wins)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    temp = path.with_name(f".{path.name}{TEMP_MARK}{os.getpid()}-{uuid.uuid4().hex[:8]}")
    try:
        temp.write_bytes(data)
        try:
            os.link(temp, path)
        except FileExistsError:
            pass
        except OSError:                   # a file system without hard links
            os.replace(temp, path)
    finally:
        if temp.exists():
            temp.unlink()


def remove_partial_files(folder) -> list[Path]:
    """Delete temporary files left by writers that died (call when none is running)."""
    gone = []
    for p in Path(folder).glob(f".frame_*{TEMP_MARK}*"):
        p.unlink()
        gone.append(p)
    return gone


def frame_files(folder, frames: Iterable[int]) -> list[Path]:
    """The result files of ``frames`` in ``folder`` (whether written yet or not)."""
    return [frame_path(folder, f) for f in frames]
