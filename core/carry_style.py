"""What a carry takes and gives: the source frame's style, the settings, a frame's result.

Plain data shared by the tracking (:mod:`core.tracking`), the range driver
(:mod:`core.animation`), the shot files (:mod:`core.shotfiles`) and the add-on.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from .flow import FLOW_PRESET
from .inference import FillParams, orientation_field, radius_map
from .reference import Reference
from .stroke import Stroke
from .synthesis import synthesize_detailed

__all__ = ["CARRY_ITERATIONS", "ANCHOR", "ANCHOR_STRIDE", "CarryCancelled", "Style",
           "FrameResult", "CarrySettings", "parse_boil", "seed_for"]

CARRY_ITERATIONS = 3
"""EM iterations on a carried frame (a fresh fill runs 15): the tracks start relaxed, and
three keep every frame of the test shots within 7% of the exemplar's spacing and with no
hole over 1.3 times the exemplar's."""

ANCHOR = 1.0
"""Pull of a carried stroke towards its track: each EM update goes halfway back."""

ANCHOR_STRIDE = 4
"""Frames between anchors of the tracking chain (see :class:`Tracker`).  Eight drifted
less on slow motion but lost the cut-out moving 4.4 px a frame at 512 px (35 px between
anchors: IoU 0.79 on frame 48, 0.98 with four)."""


class CarryCancelled(Exception):
    """Raised inside the carry when ``cancel()`` returned True; results already yielded
    stay valid."""


@dataclass
class Style:
    """What one frame's fill carries to other frames.

    Attributes
    ----------
    frame : int
        The source frame's number.
    exemplar : list of Stroke
        The artist's exemplar strokes, reference pixels of the source frame.
    params : FillParams
    region : (H, W) bool array
        The whole region on the source frame (covered area included).
    strokes : list of Stroke
        The source frame's fill (what was accepted or is pending).
    sources : (M,) int array
        Index into ``exemplar`` of the stroke each of ``strokes`` copies.
    orientation : None, float or (H, W) float array, radians
        The source frame's orientation frame; None: the one ``params`` implies.
    seed : int
    plates : None or (start, offset, duration, cyclic)
        How the reference sequence the style was made over numbers its plates from scene
        frames (Blender's image user, :func:`core.sequence.sequence_frame`), so a farm
        reads the plate Blender showed at each frame; None: plate number = frame.
    """

    frame: int
    exemplar: list
    params: FillParams
    region: np.ndarray
    strokes: list
    sources: np.ndarray
    orientation: object = None
    seed: int = 0
    plates: tuple | None = None

    def __post_init__(self):
        self.frame = int(self.frame)
        self.exemplar = list(self.exemplar)
        self.strokes = list(self.strokes)
        if len(self.exemplar) == 0:
            raise ValueError("A style needs at least one exemplar stroke.")
        for name, group in (("exemplar", self.exemplar), ("strokes", self.strokes)):
            for i, s in enumerate(group):
                if not isinstance(s, Stroke):
                    raise ValueError(f"Style {name}[{i}] is a {type(s).__name__}, not a "
                                     "core.Stroke.")
        if not isinstance(self.params, FillParams):
            raise ValueError("Style params must be a core.FillParams.")
        self.region = np.asarray(self.region)
        if self.region.ndim != 2 or self.region.dtype != bool or not self.region.any():
            raise ValueError("The style's region must be a non-empty (H, W) bool mask.")
        self.sources = np.asarray(self.sources, dtype=np.int64).reshape(-1)
        if len(self.sources) != len(self.strokes):
            raise ValueError(f"The style has {len(self.strokes)} strokes but "
                             f"{len(self.sources)} sources; give one exemplar index per "
                             "stroke.")
        if self.plates is not None:
            if len(self.plates) != 4:
                raise ValueError("Style plates must be (start, offset, duration, cyclic).")
            start, offset, duration, cyclic = self.plates
            self.plates = (int(start), int(offset), int(duration), bool(cyclic))
        if len(self.sources) and (self.sources.min() < 0
                                  or self.sources.max() >= len(self.exemplar)):
            raise ValueError("Style sources must index the exemplar strokes.")

    @classmethod
    def from_fill(cls, frame: int, exemplar: Sequence[Stroke], reference: Reference,
                  region: np.ndarray, params: FillParams, *, seed: int = 0,
                  iterations: int = 15) -> "Style":
        """A style made by a batch fill of ``region`` on the source frame (no inference).

        Parameters
        ----------
        frame : int
            The source frame.
        exemplar : sequence of Stroke
            The strokes to repeat, reference pixels; they count as already drawn on the
            source frame (their area is not refilled).
        reference : Reference
            The source frame's image.
        region : (H, W) bool array
            Where to fill on the source frame.
        params : FillParams
            Spacing (pixels), density coefficients, follow-flow flag.
        seed : int, default 0
        iterations : int, default 15
            EM iterations of the source frame's fill.

        Returns
        -------
        Style
        """
        exemplar = list(exemplar)
        if not exemplar:
            raise ValueError("A style needs at least one exemplar stroke.")
        region = np.asarray(region, bool)
        orientation = orientation_field(exemplar, reference, params.follow_flow)
        res = synthesize_detailed(exemplar, reference, region, orientation=orientation,
                                  radius=radius_map(params, reference, region=region),
                                  existing=exemplar,
                                  iterations=iterations, seed=seed,
                                  axial=params.follow_flow)
        return cls(frame, exemplar, params, region, res.strokes, res.source, orientation,
                   seed)

    @classmethod
    def from_suggestion(cls, suggestion, history: Sequence[Stroke], frame: int,
                        seed: int = 0) -> "Style":
        """The style of an :class:`core.Suggestion` (pending or just accepted).

        Parameters
        ----------
        suggestion : Suggestion
            Its exemplar indices, params, region (the inferred one when there is one),
            strokes and orientation are taken as they are.
        history : sequence of Stroke
            The session's history (``Autocompleter.history``), whose strokes the
            suggestion's ``exemplar`` indices name.
        frame : int
            The frame the suggestion was made on: the carry's source.
        seed : int, default 0

        Returns
        -------
        Style
        """
        exemplar = [history[i] for i in suggestion.exemplar]
        region = suggestion.inferred_region if suggestion.inferred_region is not None \
            else suggestion.region
        sources = suggestion.sources if suggestion.sources is not None \
            else np.zeros(len(suggestion.strokes), np.int64)
        return cls(frame, exemplar, suggestion.params, np.asarray(region, bool),
                   list(suggestion.strokes), sources, suggestion.orientation, seed)


@dataclass
class FrameResult:
    """One frame's fill, as plain data.

    Attributes
    ----------
    frame : int
    strokes : list of Stroke
        Reference pixels of that frame.  The artist's exemplar is not among them on the
        source frame (it is already drawn there); on other frames its places are filled.
    ids : (M,) int64 array
        Per stroke, the id of the track it follows: the same id on two frames is the same
        stroke carried.  -1 for a stroke born on an in-between frame (it becomes a track,
        with an id, on the next anchor frame).
    sources : (M,) int64 array, index into the style's exemplar of the stroke copied
    region : (H, W) bool array, the region filled on this frame
    params : FillParams
    redrawn : bool
        True where this frame started a new drawing (the source frame, a boil frame).
    source_frame : int or None
        The style's own frame, as a shot's files record it (:func:`core.shotfiles.write_chunk`),
        so an import knows which frame already holds the fill.
    timings : dict of str to float, seconds
        ``read``, ``track`` (flow and track upkeep), ``region``, ``synthesis``, ``total``
        (wall clock) and ``cpu`` (process time, all threads).
    """

    frame: int
    strokes: list
    ids: np.ndarray
    sources: np.ndarray
    region: np.ndarray
    params: FillParams
    redrawn: bool = False
    timings: dict = field(default_factory=dict)
    source_frame: int | None = None


@dataclass(frozen=True)
class CarrySettings:
    """How a style is carried (everything that decides the strokes besides the inputs).

    Attributes
    ----------
    boil : int
        0 holds; N re-draws every N-th frame (1: every frame).  See :func:`parse_boil`.
    iterations : int
        EM iterations on a carried frame.
    redraw_iterations : int
        EM iterations of a re-drawn frame (a fresh fill).
    anchor : float
        Pull of carried strokes towards their tracks.
    refine : bool
        Refine the carried region with the region model on each frame.
    flow_preset : int
        ``cv2.DISOPTICAL_FLOW_PRESET_*``.
    stride : int
        Frames between anchors of the tracking chain.
    """

    boil: int = 0
    iterations: int = CARRY_ITERATIONS
    redraw_iterations: int = 15
    anchor: float = ANCHOR
    refine: bool = True
    flow_preset: int = FLOW_PRESET
    stride: int = ANCHOR_STRIDE

    def __post_init__(self):
        if int(self.boil) != self.boil or self.boil < 0:
            raise ValueError(f"boil must be 0 (hold) or a positive frame count, got "
                             f"{self.boil}.")
        if int(self.stride) != self.stride or self.stride < 1:
            raise ValueError(f"stride must be a positive frame count, got {self.stride}.")
        for name in ("iterations", "redraw_iterations"):
            v = getattr(self, name)
            if int(v) != v or v < 0:
                raise ValueError(f"{name} must be a non-negative integer, got {v}.")
        if not np.isfinite(self.anchor) or self.anchor < 0:
            raise ValueError(f"anchor must be zero or more, got {self.anchor}.")


def parse_boil(boil) -> int:
    """The boil setting as a frame count: 0 holds, N re-draws every N-th frame.

    Parameters
    ----------
    boil : str or int
        ``"hold"``, ``"every frame"``, ``"every N"`` / ``"every N frames"``, ``"on twos"`` /
        ``"on threes"`` / ``"on fours"``, or a count >= 0.

    Returns
    -------
    int

    References
    ----------
    Hand-drawn animation's "on twos" (a new drawing every second frame); the paper draws
    one frame only.

    Examples
    --------
    >>> parse_boil("hold"), parse_boil("on twos"), parse_boil("every 4 frames"), parse_boil(1)
    (0, 2, 4, 1)
    """
    if isinstance(boil, (int, np.integer)) and not isinstance(boil, bool):
        if boil < 0:
            raise ValueError(f"boil must be 'hold', 'every frame' or 'every N'; got {boil}.")
        return int(boil)
    text = str(boil).strip().lower()
    words = {"twos": 2, "threes": 3, "fours": 4}
    if text == "hold":
        return 0
    if text == "every frame":
        return 1
    m = re.fullmatch(r"every\s+(\d+)(\s+frames?)?", text)
    if m and int(m.group(1)) > 0:
        return int(m.group(1))
    m = re.fullmatch(r"on\s+(twos|threes|fours)", text)
    if m:
        return words[m.group(1)]
    raise ValueError(f"boil must be 'hold', 'every frame', 'every N' (N at least 1), "
                     f"'on twos', 'on threes' or 'on fours'; got {boil!r}.")


def seed_for(style_seed: int, frame: int) -> int:
    """A seed per (style, frame): the same in every process."""
    return int(np.random.SeedSequence([int(style_seed) & 0xFFFFFFFF,
                                       (int(frame) + 2**31) & 0xFFFFFFFF]).generate_state(1)[0])
