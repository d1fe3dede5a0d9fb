"""The autocomplete session: stroke history in, suggestions out, edits in between.

The Blender add-on and headless pipelines drive an :class:`Autocompleter` per layer and
frame: ``add_stroke`` after every finished stroke, then ``accept``, ``reject`` or one of the
edits, which all return the new :class:`Suggestion`.

The module is over the house's ~450 lines because the session is one state machine (the
history, the pending suggestion, the accept mark) whose methods are the artist's actions;
the maths each action needs lives in the modules it imports.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import Sequence

import cv2
import numpy as np
from scipy.spatial import cKDTree

from .anisotropy import Stretch, stroke_stretch
from .grouping import MAX_EXEMPLAR, group_exemplar
from .inference import (DensityChoice, FillParams, axial_difference, bend_field,
                        choose_density, crossing_strokes, infer_orientation, nearest_spacings,
                        orientation_field, radius_map)
from .limits import (MAX_ITERATIONS, MAX_STROKES, MIN_SPACING,
                     check_integer, check_reach, check_real, max_spacing)
from .reference import Reference, sample_nearest
from .region import (COVERED_FRACTION, bound_by_label, colour_region_parts, complete_object,
                     crosses_colours, enclosed_by, exemplar_spacing, label_region,
                     nearest_component, resize_mask, snapped_to_colour_edges)
from .region_edit import check_mask, combine_regions, expand_region, scissors_region
from .spatial import mask_box
from .stroke import Stroke, stroke_extents, stroke_summaries, transform_stroke
from .synthesis import NEIGHBOUR_REACH, synthesize_detailed

__all__ = ["Autocompleter", "Suggestion", "auto_colour", "srgb_to_linear"]

IN_REGION_SHARE = 0.5
"""Share of a stroke's points inside the inferred region for it to stay in the exemplar
(:meth:`Autocompleter._exemplar_in_region`)."""

OTHER_HATCH_LENGTH = 2.0
"""Strokes outside the exemplar up to this many times its typical length (bounding box
diagonal) count as hatching that bounds an inferred region
(:meth:`Autocompleter._without_hatching_elsewhere`); longer ones are line art."""

CROSSING_NOTE = "Drawn across earlier hatching"
"""How the note of a fill laid across earlier hatching begins (cross-hatching; not "layer",
which in Grease Pencil names something else: the hatching crossed is most often on the
same layer)."""

ACCEPT_REACH = 3.0
"""After an accept, a new stroke continues the earlier strokes' repetition only within
this many of their spacings (nearest-neighbour distance) of one of them."""


@dataclass
class Suggestion:
    """What the artist is offered.

    Attributes
    ----------
    exemplar : list of int
        Indices into the session's history of the exemplar strokes, oldest first: of the
        recent strokes that repeat, those inside the inferred region when two or more are.
    region : (H, W) bool array
        The region being filled, without the area existing strokes already cover.
    inferred_region : (H, W) bool array
        The whole region (what inference or the artist chose), covered area included;
        for a suggestion cut to the stroke limit, the part kept.
    strokes : list of Stroke
        The suggested strokes (never the artist's own).
    params : FillParams
        Spacing, lightness and gradient coefficients, follow-flow flag.
    orientation : float or (H, W) float array
        The frame the strokes were oriented in (radians).
    colour_shared, label_shared : bool
        How the region was found: GrabCut on colour, the label's region, or both.
    density_r2 : float
        R^2 of the density fit (the model is used from 0.5 on).
    timings : dict of str to float, seconds
    sources : (M,) int array or None
        For each suggested stroke, the position in ``exemplar`` of the stroke it copies
        (its per-point attributes are that stroke's).
    density : DensityChoice or None
        Which spacing model inference used and why (None for batch fills).
    notes : list of str
        Sentences saying where an automatic suggestion departed from what inference
        found, to stay within :mod:`core.limits` (a spacing raised to the smallest
        allowed, a density model that gave no usable spacing, a fill cut to the part
        nearest the strokes).  Empty when inference was used as it came.
    limited_from : float or None
        When the region would have taken more than :data:`core.limits.MAX_STROKES` strokes
        at the inferred spacing, about how many (``region`` is then the part nearest the
        exemplar that fits); None otherwise.
    stretch : Stretch
        How the fill spaced its strokes along their axis (:mod:`core.anisotropy`):
        ``stretch.along`` px between centres in line, ``stretch.factor`` times the spacing;
        a factor of 1 for strokes spaced alike every way.  Of a fill made in sectors of
        the flow's angle, the first sector's.
    sectors : list of Stretch
        The metric of each sector when the fill was made in sectors of the flow's angle
        (``core.synthesis.SynthesisResult.sectors``); empty for a fill made whole.
    """

    exemplar: list[int]
    region: np.ndarray
    strokes: list[Stroke]
    params: FillParams
    orientation: object
    inferred_region: np.ndarray | None = None
    colour_shared: bool = False
    label_shared: bool = False
    density_r2: float = 0.0
    timings: dict = field(default_factory=dict)
    sources: np.ndarray | None = None
    density: DensityChoice | None = None
    notes: list = field(default_factory=list)
    limited_from: float | None = None
    stretch: Stretch = field(default_factory=Stretch)
    sectors: list = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.strokes)


def _limit_note(estimate: float) -> str:
    """The sentence a suggestion cut to the stroke limit carries."""
    return (f"At the inferred spacing the region would take about {estimate:,.0f} strokes, "
            f"more than the limit of {MAX_STROKES:,} (core.limits.MAX_STROKES); the part "
            "nearest the strokes is filled: accept it and draw on to fill the rest.")


def srgb_to_linear(c: np.ndarray) -> np.ndarray:
    """sRGB in [0, 1] to linear light (Blender stores vertex colours linear)."""
    c = np.asarray(c, dtype=np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def auto_colour(strokes: Sequence[Stroke], reference: Reference) -> list[Stroke]:
    """Copies of ``strokes`` whose per-point colour is the reference's colour under it.

    Colours are linear RGB (what Blender's vertex colour holds); each point keeps its own
    alpha, or 1 where the stroke had no colour.  Points off the image take the border's.

    Parameters
    ----------
    strokes : sequence of Stroke
        Points in reference pixels.
    reference : Reference
        Its ``rgb`` (sRGB in [0, 1]) is sampled at each point's nearest pixel.

    Returns
    -------
    list of Stroke
        The same strokes with ``color`` an (N, 4) float array per stroke: linear RGB, alpha.

    References
    ----------
    The paper, "User Interface" > "Auxiliary Functions" (colouring strokes from the image).

    Examples
    --------
    >>> import numpy as np
    >>> from core import Reference, Stroke
    >>> ref = Reference(np.full((8, 8, 3), 0.5, np.float32))
    >>> [s] = auto_colour([Stroke([[1.0, 1.0], [5.0, 5.0]])], ref)
    >>> np.round(s.color[0], 3).tolist()          # mid-grey sRGB is 0.214 linear
    [0.214, 0.214, 0.214, 1.0]
    """
    out = []
    for s in strokes:
        rgb = srgb_to_linear(reference.rgb_at(s.points))
        alpha = s.color[:, 3:4] if s.color is not None else np.ones((len(s), 1))
        out.append(s.replace(color=np.hstack([rgb, alpha])))
    return out


class Autocompleter:
    """An autocomplete session over one reference (one layer and frame of a drawing).

    After each of the artist's strokes, :meth:`add_stroke` looks for a repetition among
    the recent strokes, infers the region, spacing and orientation they imply and fills
    the region in their style; the artist then accepts (all or some), rejects, keeps
    drawing, or edits the guess (:meth:`regenerate`, :meth:`edit_region`,
    :meth:`expand_region`, :meth:`set_region`, :meth:`bend_orientation`).

    Parameters
    ----------
    reference : Reference
        The image under the drawing; stroke points are in its pixels (x right, y down).
    iterations : int, default 15
        EM iterations of each synthesis, 0 to :data:`core.limits.MAX_ITERATIONS`.
    seed : int, default 0
        Base seed, >= 0; every suggestion is deterministic for the same history.
    auto_colour : bool, default False
        Colour suggested strokes from the reference under them (linear RGB per point).

    Attributes
    ----------
    history : list of Stroke
        Every stroke of the layer, in the order added: the artist's and accepted ones.
        Append to it, shorten it, or assign a new list; a stroke replaced in the middle
        of the same list is not seen (the session keeps what it derives from the list
        per position, so a layer of 50,000 strokes is not rescanned per suggestion).
    autocompleted : list of bool
        Per history stroke, True for accepted suggestions; edited like :attr:`history`.
    suggestion : Suggestion or None
        The pending suggestion.

    See Also
    --------
    core.synthesize : the fill alone, with every property given.

    References
    ----------
    The paper: "User Interface" > "Autocomplete" and "Interactive Editing" (the session and
    its edits); "Our Approach" > "Inference" (exemplar, region, density and orientation
    from the recent strokes); "Stroke Synthesis" (the fill).

    Examples
    --------
    Four short strokes, one spacing apart, over a flat grey image: the fourth finds the
    repetition and the rest of the image is offered in the same style.

    >>> import numpy as np
    >>> from core import Autocompleter, Reference, Stroke
    >>> ac = Autocompleter(Reference(np.full((96, 96, 3), 0.8, np.float32)))
    >>> for x in (20.0, 26.0, 32.0, 38.0):
    ...     sug = ac.add_stroke(Stroke([[x, 20.0], [x + 4, 30.0]]))
    >>> sug.params.spacing, sug.density.model
    (6.0, 'uniform')
    >>> len(sug.strokes) > 60           # 10.8 px long: 8.8 px apart along them
    True
    >>> accepted = ac.accept()          # or accept([indices]) / reject()
    >>> ac.suggestion is None, sum(ac.autocompleted) == len(accepted)
    (True, True)
    """

    def __init__(self, reference: Reference, *, iterations: int = 15, seed: int = 0,
                 auto_colour: bool = False):
        if not isinstance(reference, Reference):
            raise ValueError("An Autocompleter needs a core.Reference.")
        self.reference = reference
        self.iterations = check_integer(iterations, "iterations", low=0, high=MAX_ITERATIONS)
        self.seed = check_integer(seed, "seed", low=0)
        self.auto_colour = bool(auto_colour)
        self.history: list[Stroke] = []
        self.autocompleted: list[bool] = []
        self.suggestion: Suggestion | None = None
        # history length at the last accept: see _candidates
        self.accepted_upto = 0
        self._extents = _HistoryExtents()
        # (the flags list scanned, how many of its entries, the manual indices among them)
        self._manual_scan: tuple[list[bool] | None, int, list[int]] = (None, 0, [])

    # ---- the stroke stream -------------------------------------------------------------
    def add_stroke(self, stroke: Stroke) -> Suggestion | None:
        """Record a finished stroke of the artist's and look for a repetition.

        Parameters
        ----------
        stroke : Stroke
            The finished stroke, points in reference pixels; it must touch the reference.

        Returns
        -------
        Suggestion or None
            The new suggestion, or None when the recent strokes do not repeat (fewer than
            two similar strokes, a stroke whose centre is off the reference, or a region
            that comes out empty).  Any earlier suggestion is replaced either way.

        Raises
        ------
        ValueError
            If ``stroke`` is not a :class:`Stroke` or lies wholly off the reference.

        Atomic: if anything raises (a refused stroke, or an interruption), the history and
        the pending suggestion are exactly as before, so a caller may simply retry.
        Inferred properties never make it raise: they are clamped into :mod:`core.limits`
        (see :attr:`Suggestion.notes`).
        """
        size, before = len(self.history), self.suggestion
        try:
            self.add_existing(stroke)
            return self.suggest()
        except BaseException:
            # roll back and re-raise: nothing is swallowed
            del self.history[size:], self.autocompleted[size:]
            self.suggestion = before
            raise

    def add_existing(self, stroke: Stroke, autocompleted: bool = False) -> int:
        """Record a stroke without looking for a repetition.

        For strokes already on the layer when the session starts, or suggestions accepted
        elsewhere.

        Parameters
        ----------
        stroke : Stroke
            Points in reference pixels; it must touch the reference.
        autocompleted : bool, default False
            True for an accepted suggestion (it never becomes part of an exemplar).

        Returns
        -------
        int
            Its index in :attr:`history`.
        """
        if not isinstance(stroke, Stroke):
            raise ValueError(f"add_stroke takes a core.Stroke, not {type(stroke).__name__}.")
        check_reach(stroke.points, self.reference.shape, "The stroke")
        self.history.append(stroke)
        self.autocompleted.append(bool(autocompleted))
        return len(self.history) - 1

    def suggest(self) -> Suggestion | None:
        """Look for a repetition ending at the newest of the artist's strokes, now.

        What :meth:`add_stroke` does after recording the stroke; the pending suggestion is
        replaced (by None when nothing repeats), and left as it was if anything raises.

        Returns
        -------
        Suggestion or None

        References
        ----------
        The paper, "Our Approach" > "Inference": the exemplar is the recent strokes that
        repeat; region, density and orientation follow from them and the image.
        """
        suggestion = self._suggest()
        self.suggestion = suggestion
        return suggestion

    def _suggest(self) -> Suggestion | None:
        manual = self._candidates()
        if not manual:
            return None
        stroke = self.history[manual[-1]]
        if not self._on_image(stroke):
            return None
        t0 = time.perf_counter()
        # the grouping's newest stroke is the history's last; a copy of a long history
        # only when the artist's newest stroke is not the last
        history = self.history if manual[-1] == len(self.history) - 1 \
            else self.history[:manual[-1] + 1]
        grouping = group_exemplar(history, self.reference, manual)
        t_group = time.perf_counter() - t0
        if not grouping.valid:
            return None
        exemplar = [self.history[i] for i in grouping.indices]
        exemplar = [s for s in exemplar if self._on_image(s)]
        if len(exemplar) < 2:
            return None
        t1 = time.perf_counter()
        region = self._infer_region(exemplar, grouping)
        if region.any():
            region = self._without_hatching_elsewhere(region, grouping.indices)
        t_region = time.perf_counter() - t1
        if not region.any():
            return None
        indices = self._exemplar_in_region(grouping.indices, region)
        exemplar = [self.history[i] for i in indices]
        t2 = time.perf_counter()
        density = choose_density(exemplar, self.reference, region)
        params, notes, radius = self._automatic_params(
            exemplar, density.spacing, density.lightness_coeff, density.gradient_coeff,
            infer_orientation(exemplar, self.reference), region)
        orientation = orientation_field(exemplar, self.reference, params.follow_flow)
        t_infer = time.perf_counter() - t2
        suggestion = self._fill(indices, region, params, orientation, self.seed,
                                over_limit="nearest", radius=radius)
        if suggestion.limited_from is not None:
            notes.append(_limit_note(suggestion.limited_from))
        suggestion.colour_shared = grouping.colour_shared
        suggestion.label_shared = grouping.label_shared
        suggestion.density_r2 = density.r2
        suggestion.density = density
        suggestion.notes = notes + suggestion.notes     # the fill's own (another layer)
        suggestion.timings.update(grouping=t_group, region=t_region, inference=t_infer,
                                  total=time.perf_counter() - t0)
        return suggestion

    def accept(self, indices: Sequence[int] | None = None) -> list[int]:
        """Move all (or the given) suggested strokes into the history as autocompleted.

        Parameters
        ----------
        indices : sequence of int, optional
            Positions in the suggestion's ``strokes`` (a lasso'd part); all when omitted.

        Returns
        -------
        list of int
            The history indices of the accepted strokes.  The suggestion is cleared.
        """
        sug = self._need_suggestion("accept")
        chosen = range(len(sug.strokes)) if indices is None else self._check_indices(
            indices, len(sug.strokes), "suggested stroke")
        start = len(self.history)
        for i in chosen:
            self.history.append(sug.strokes[i])
            self.autocompleted.append(True)
        self.suggestion = None
        self.accepted_upto = len(self.history)
        return list(range(start, len(self.history)))

    def reject(self) -> None:
        """Drop the pending suggestion; the history and everything else stay."""
        self.suggestion = None

    def remove_strokes(self, indices: Sequence[int]) -> None:
        """Forget history strokes the artist erased or undid.

        A pending suggestion survives, with its exemplar indices renumbered, unless one of
        its exemplar strokes was removed; then it is cleared.

        Parameters
        ----------
        indices : sequence of int
            Indices into :attr:`history`; an empty sequence removes nothing.
        """
        gone = set(self._check_indices(indices, len(self.history), "history stroke"))
        if not gone:
            return
        keep = [i for i in range(len(self.history)) if i not in gone]
        renumber = {old: new for new, old in enumerate(keep)}
        self.accepted_upto = sum(1 for i in keep if i < self.accepted_upto)
        self.history = [self.history[i] for i in keep]
        self.autocompleted = [self.autocompleted[i] for i in keep]
        if self.suggestion is not None:
            if gone & set(self.suggestion.exemplar):
                self.suggestion = None
            else:
                self.suggestion.exemplar = [renumber[i] for i in self.suggestion.exemplar]

    # ---- edits of the pending suggestion ------------------------------------------------
    def regenerate(self, *, region: np.ndarray | None = None, seed: int | None = None,
                   **changes) -> Suggestion:
        """Synthesise again with changed properties or a new region.

        Changing ``follow_flow`` resets the frame to the flow or the global one; otherwise
        the current (possibly bent) frame is kept.

        Parameters
        ----------
        region : (H, W) bool array, optional
            A new region; the suggestion's inferred region when omitted.
        seed : int, optional
            A new base seed (>= 0) for this and later suggestions.
        **changes
            :class:`FillParams` fields: ``spacing`` (pixels), ``lightness_coeff`` (pixels
            per unit of L*), ``gradient_coeff`` (pixels per unit of L* per pixel),
            ``follow_flow`` (bool).

        Returns
        -------
        Suggestion
            The new pending suggestion; a refused request changes nothing.

        References
        ----------
        The paper, "User Interface" > "Interactive Editing" (density editing).
        """
        sug = self._need_suggestion("regenerate")
        params = sug.params.with_changes(**changes)
        if region is not None:
            region = _region_mask(region, self.reference.shape)
            if not region.any():
                raise ValueError("The new region is empty; draw a region with some area.")
        else:
            region = sug.inferred_region
        new_seed = self.seed if seed is None else check_integer(seed, "seed", low=0)
        orientation = sug.orientation
        if params.follow_flow != sug.params.follow_flow:
            orientation = orientation_field(self._exemplar_strokes(sug), self.reference,
                                            params.follow_flow)
        new = self._fill(sug.exemplar, region, params, orientation, new_seed)
        new.colour_shared, new.label_shared = sug.colour_shared, sug.label_shared
        new.density_r2, new.density = sug.density_r2, sug.density
        if region is sug.inferred_region:
            # the same region (for a suggestion cut to the stroke limit, the part kept):
            # what was said about it still holds
            new.notes = [n for n in sug.notes if not n.startswith(CROSSING_NOTE)] + new.notes
            new.limited_from = sug.limited_from
        # only once the fill succeeded: a refused request changes nothing
        self.seed = new_seed
        self.suggestion = new
        return new

    def edit_region(self, points, mode: str = "new") -> Suggestion:
        """A new region, or one added to or cut from the current, along a closed
        intelligent-scissors loop through ``points``, then fill again.

        Parameters
        ----------
        points : (N, 2) array of float
            The loop's anchors, reference pixels, N >= 3.
        mode : {"new", "add", "subtract"}

        Returns
        -------
        Suggestion

        References
        ----------
        The paper, "User Interface" > "Interactive Editing" (propagation region editing,
        with Mortensen and Barrett's intelligent scissors).
        """
        sug = self._need_suggestion("edit the region of")
        if mode not in ("new", "add", "subtract"):
            raise ValueError(f"Region mode must be 'new', 'add' or 'subtract', got {mode!r}.")
        anchors = _points(points, "The scissors anchors")
        check_reach(anchors, self.reference.shape, "The scissors path")
        cut = scissors_region(self.reference, anchors)
        return self.regenerate(region=combine_regions(sug.inferred_region, cut, mode))

    def expand_region(self, width: float) -> Suggestion:
        """Grow the region by ``width`` pixels (>= 0) and fill again; returns the new
        :class:`Suggestion`.  See "Interactive Editing" in the paper (expanding a region by
        a fixed width)."""
        sug = self._need_suggestion("expand the region of")
        width = check_real(width, "The expansion width", low=0.0)
        return self.regenerate(region=expand_region(sug.inferred_region, width))

    def set_region(self, mask: np.ndarray) -> Suggestion:
        """Replace the region with the artist's ``mask`` ((H, W) bool, the reference's
        shape) and fill again; returns the new :class:`Suggestion`."""
        self._need_suggestion("set the region of")
        if mask is None:
            raise ValueError("set_region needs an (H, W) mask; to keep the region, call "
                             "regenerate() instead.")
        return self.regenerate(region=mask)

    def bend_orientation(self, polyline, radius: float) -> Suggestion:
        """Bend the orientation frame along a drag; the suggestions it touches turn with it.

        Within ``radius`` pixels of the polyline the frame turns towards the drag direction
        (fully on the line, fading to nothing at the radius).  Suggested strokes whose
        centre lies within the radius rotate about their centre by how much the frame
        turned there; the rest, and the artist's strokes, do not move.  Later
        regenerations keep the bent frame.

        Parameters
        ----------
        polyline : (N, 2) array of float
            The drag, reference pixels, N >= 2.
        radius : float
            The brush radius, pixels, > 0.

        Returns
        -------
        Suggestion
            The same suggestion, its touched strokes turned and its frame bent.

        References
        ----------
        The paper, "User Interface" > "Interactive Editing" (orientation editing with the
        gesture brush); the field maths is :func:`core.inference.bend_field`.
        """
        sug = self._need_suggestion("bend the orientation of")
        line = _points(polyline, "The orientation gesture")
        if len(line) < 2:
            raise ValueError("An orientation gesture needs at least two points (a drag), "
                             f"got shape {line.shape}.")
        check_reach(line, self.reference.shape, "The orientation gesture")
        radius = check_real(radius, "The brush radius (pixels)", low=0.0, low_open=True)
        old = sug.orientation
        field, samples = bend_field(old, line, radius, self.reference.shape)
        # turn the touched suggestions by the frame's change at their centre
        strokes = list(sug.strokes)
        if strokes:
            cents = np.array([s.centroid for s in strokes])
            near, _ = cKDTree(samples).query(cents, k=1)
            touched = np.flatnonzero(near < radius)
            before = (np.full(len(touched), float(old)) if np.ndim(old) == 0
                      else sample_nearest(old, cents[touched]))
            after = sample_nearest(field, cents[touched])
            for i, turn in zip(touched, axial_difference(after, before)):
                strokes[i] = transform_stroke(strokes[i], float(turn), cents[i])
        # everything else (region, params, density choice, notes) is the suggestion's own
        new = replace(sug, exemplar=list(sug.exemplar), strokes=strokes, orientation=field,
                      notes=list(sug.notes), timings=dict(sug.timings))
        self.suggestion = new
        return new

    def batch_fill(self, exemplar: Sequence[int], region: np.ndarray,
                   params: FillParams) -> Suggestion:
        """Fill ``region`` with the given history strokes and properties; no inference.

        Parameters
        ----------
        exemplar : sequence of int
            Indices into :attr:`history` of the strokes to repeat (at least one).
        region : (H, W) bool array
            Where to fill.
        params : FillParams
            Spacing and density coefficients, follow-flow flag.

        Returns
        -------
        Suggestion
            Pending, like an inferred one (accept or reject it the same way).

        References
        ----------
        The paper, "Evaluation": the comparison mode, in which the artist picks exemplar,
        region and properties.
        """
        chosen = self._check_indices(exemplar, len(self.history), "history stroke")
        if not chosen:
            raise ValueError("Batch fill needs at least one exemplar stroke: select the "
                             "strokes to repeat first.")
        if not isinstance(params, FillParams):
            raise ValueError(f"params must be a core.FillParams, not {type(params).__name__}.")
        region = _region_mask(region, self.reference.shape)
        if not region.any():
            raise ValueError("The batch-fill region is empty: draw or pick a region first.")
        orientation = orientation_field([self.history[i] for i in chosen], self.reference,
                                        params.follow_flow)
        self.suggestion = self._fill(sorted(chosen), region, params, orientation, self.seed)
        return self.suggestion

    # ---- internals -----------------------------------------------------------------------
    def _fill(self, exemplar_idx: Sequence[int], region: np.ndarray, params: FillParams,
              orientation, seed: int, *, over_limit: str = "refuse",
              radius=None) -> Suggestion:
        """Synthesise a suggestion; ``radius`` is ``radius_map(params, ...)`` when the
        caller has it already."""
        t0 = time.perf_counter()
        exemplar = [self.history[i] for i in exemplar_idx]
        if radius is None:
            radius = radius_map(params, self.reference, region=region)
        existing, layered = self._own_layer(self._existing_near(region, radius, exemplar),
                                            exemplar, orientation, radius)
        res = synthesize_detailed(exemplar, self.reference, region, orientation=orientation,
                                  radius=radius, existing=existing,
                                  iterations=self.iterations, seed=seed,
                                  axial=np.ndim(orientation) > 0, over_limit=over_limit)
        strokes = auto_colour(res.strokes, self.reference) if self.auto_colour else res.strokes
        shown = res.free_region if res.free_region is not None else region
        if res.cut_off is not None:
            # cut to the stroke limit: the region is the part kept, so a regeneration or a
            # carry to other frames fills that part, not the whole
            region = region & ~res.cut_off
        timings = {f"synthesis_{k}": v for k, v in res.timings.items()}
        timings["synthesis"] = time.perf_counter() - t0
        return Suggestion(list(exemplar_idx), shown, strokes, params, orientation,
                          inferred_region=region, timings=timings, sources=res.source,
                          limited_from=res.limited_from, notes=layered,
                          stretch=res.stretch, sectors=list(res.sectors))

    def _own_layer(self, existing: list[Stroke], exemplar: Sequence[Stroke], orientation,
                   radius) -> tuple[list[Stroke], list[str]]:
        """``existing`` without the strokes of another layer of hatching the newest
        exemplar stroke is drawn over (cross-hatching), and the note saying so.

        Those strokes (:func:`core.inference.crossing_strokes`) neither cover the region for
        this layer nor belong in its neighbourhoods: kept, an accepted fill being
        cross-hatched left nothing to suggest.  Only when the newest stroke lies within R
        of one of them: a layer hatched beside the other keeps off it, as the paper's
        fill keeps off every existing stroke.
        """
        crossing = crossing_strokes(existing, exemplar, orientation)
        if not crossing.any():
            return existing, []
        newest = exemplar[-1]
        r = float(radius) if np.ndim(radius) == 0 else \
            float(sample_nearest(radius, newest.centroid[None])[0])
        others = [s for s, c in zip(existing, crossing) if c]
        low, high = stroke_extents(others)
        a, b = newest.points.min(axis=0) - r, newest.points.max(axis=0) + r
        near = np.flatnonzero(np.all((high >= a) & (low <= b), axis=1))
        if not len(near):
            return existing, []
        pts = np.concatenate([others[i].points for i in near])
        gaps = np.hypot(*(newest.points[:, None, :] - pts[None, :, :]).transpose(2, 0, 1))
        if float(gaps.min()) > COVERED_FRACTION * r:
            return existing, []
        own = {id(s) for s in exemplar}
        kept = [s for s, c in zip(existing, crossing) if not c or id(s) in own]
        return kept, [f"{CROSSING_NOTE}: its {len(existing) - len(kept):,} strokes are not "
                      "avoided (cross-hatching)."]

    def _automatic_params(self, exemplar: Sequence[Stroke], spacing: float,
                          lightness_coeff: float, gradient_coeff: float, follow_flow: bool,
                          region: np.ndarray | None = None
                          ) -> tuple[FillParams, list[str], object]:
        """Inferred properties made safe to fill with, sentences saying what changed, and
        the spacing field of a density model kept (None for a uniform spacing).

        An automatic step must never raise because of what inference found, so:

        - a density model that gives no usable spacing on this image (its median is not
          positive, it overflows) gives way to the exemplar's typical spacing, the median
          nearest-neighbour distance;
        - a uniform spacing is kept within [MIN_SPACING, max_spacing] (the same stroke drawn
          twice has a spacing near zero);
        - a fill of more than MAX_STROKES strokes is not spaced out here: the fill keeps
          the part of the region nearest the exemplar that fits (``over_limit="nearest"``
          of :func:`core.synthesis.synthesize_detailed`), at the spacing inferred.
        """
        shape = self.reference.shape
        largest = max_spacing(shape)
        notes: list[str] = []
        field = None
        if lightness_coeff != 0 or gradient_coeff != 0:
            try:
                params = FillParams(spacing, lightness_coeff, gradient_coeff, follow_flow)
                # raises: no usable spacing
                field = radius_map(params, self.reference, region=region)
            except ValueError as exc:
                notes.append(f"The density model fitted to the exemplar gives no usable "
                             f"spacing here ({exc}); its typical spacing is used instead.")
                spacing = float(np.median(nearest_spacings(exemplar)))
        if field is None:
            typical = spacing if np.isfinite(spacing) else MIN_SPACING
            spacing = min(max(typical, MIN_SPACING), largest)
            if spacing != typical:
                notes.append(f"The inferred spacing of {typical:.3g} px is outside "
                             f"[{MIN_SPACING:g}, {largest:g}] px (core.limits); "
                             f"{spacing:g} px is used.")
            params = FillParams(spacing, 0.0, 0.0, follow_flow)
        return params, notes, field

    def _infer_region(self, exemplar: Sequence[Stroke], grouping) -> np.ndarray:
        crosses = grouping.colour_shared and crosses_colours(self.reference, exemplar)
        if grouping.colour_shared and grouping.label_shared:
            # the label bounds the colour region between parts of the exemplar's colour
            # only (core.region.bound_by_label); a plain intersection cut objects of
            # several colours into their segments
            colour = colour_region_parts(self.reference, exemplar)
            bounded = bound_by_label(colour, label_region(self.reference, grouping.label),
                                     exemplar_spacing(exemplar), exemplar[-1].centroid)
            # what the label took off is a neighbour, as what the texture split took off
            region = complete_object(self.reference, exemplar, colour._replace(
                region=bounded, other_material=colour.other_material | (colour.region
                                                                        & ~bounded)),
                crosses)
        elif grouping.colour_shared:
            region = complete_object(self.reference, exemplar,
                                     colour_region_parts(self.reference, exemplar), crosses)
        elif grouping.label_shared:
            return nearest_component(label_region(self.reference, grouping.label),
                                     exemplar[-1].centroid)
        else:
            return np.zeros(self.reference.shape, bool)
        # found on a working copy of about four pixels a spacing: the edge of a material
        # is placed finer.  Not an object's of several colours: the band then holds
        # colours of both sides on both sides (the coffee cup pasted on the cat
        # photograph: IoU 0.99 unsnapped, 0.97 snapped)
        if not crosses:
            region = snapped_to_colour_edges(self.reference, region,
                                             exemplar_spacing(exemplar))
        return nearest_component(region, exemplar[-1].centroid)

    @property
    def manual_indices(self) -> list[int]:
        """History indices of the artist's own strokes (not autocompleted), oldest first.

        Kept as strokes are added, and rescanned only when :attr:`autocompleted` was
        replaced or shortened: scanning a layer of 50,000 accepted strokes took 8 ms of
        every suggestion.
        """
        flags, scanned, manual = self._manual_scan
        if flags is not self.autocompleted or scanned > len(flags):
            flags, scanned, manual = self.autocompleted, 0, []
        if scanned < len(flags):
            manual.extend(i for i in range(scanned, len(flags)) if not flags[i])
        self._manual_scan = (flags, len(flags), manual)
        return list(manual)

    def _candidates(self) -> list[int]:
        """History indices of the artist's strokes a repetition may be grouped from.

        An accepted suggestion used up its exemplar: a stroke drawn after an accept joins
        the strokes from before it only when it continues them, lying within
        :data:`ACCEPT_REACH` of their spacing; a stroke elsewhere starts afresh.
        """
        manual = self.manual_indices
        before = [i for i in manual if i < self.accepted_upto][-MAX_EXEMPLAR:]
        if not before or not manual or manual[-1] < self.accepted_upto:
            return manual
        cents = np.array([self.history[i].centroid for i in before])
        newest = self.history[manual[-1]].centroid
        if len(cents) > 1:
            spacing = float(np.median(cKDTree(cents).query(cents, k=2)[0][:, 1]))
        else:
            spacing = float(np.ptp(self.history[before[0]].points, axis=0).max())
        gaps = np.hypot(*(cents - newest).T)
        # a stroke across the nearest earlier ones starts another layer over them
        # (cross-hatching an accepted fill), not more of their repetition
        nearest = [self.history[before[k]] for k in np.argsort(gaps)[:3]]
        across = bool(crossing_strokes([self.history[manual[-1]]], nearest, 0.0)[0])
        if float(gaps.min()) <= ACCEPT_REACH * max(spacing, 1e-9) and not across:
            return manual
        return [i for i in manual if i >= self.accepted_upto]

    def _existing_near(self, region: np.ndarray, radius,
                       exemplar: Sequence[Stroke]) -> list[Stroke]:
        """The history strokes a fill of ``region`` with ``exemplar`` can see, oldest first.

        Synthesis uses an existing stroke only if its centre lies within its neighbour reach
        of the region's box, or its bounding box comes that close (it may cover part of the
        region); the reach runs as far along the strokes' axis as the fill's stretch
        (:func:`core.anisotropy.stroke_stretch` bounds it: turning only lowers it).  Both
        are inside the test here, so passing only these strokes gives the same fill; a
        layer of 50,000 strokes is then not summarised at every suggestion.
        """
        if not region.any():
            return self.history
        r_max = float(radius) if np.ndim(radius) == 0 else float(np.max(radius[region]))
        if not np.isfinite(r_max):
            return self.history                 # synthesis refuses it with its own sentence
        low, high = self._extents.of(self.history)
        factor = 1.0
        if exemplar:
            ex_p, ex_v = stroke_summaries(exemplar)
            ex_r = sample_nearest(radius, ex_p) if np.ndim(radius) else \
                np.full(len(ex_p), float(radius))
            factor = max(1.0, stroke_stretch(list(exemplar), ex_p, ex_v,
                                             np.asarray(ex_r, np.float64))[0])
        reach = np.ceil(NEIGHBOUR_REACH * r_max * factor) + 2
        rows, cols = mask_box(region)
        keep = ((high[:, 0] >= cols.start - reach) & (low[:, 0] < cols.stop + reach)
                & (high[:, 1] >= rows.start - reach) & (low[:, 1] < rows.stop + reach))
        history = self.history
        return [history[i] for i in np.flatnonzero(keep)]

    def _without_hatching_elsewhere(self, region: np.ndarray, indices: Sequence[int]
                                    ) -> np.ndarray:
        """(H, W) bool: ``region`` cut where strokes outside the exemplar (history indices
        ``indices``) already cover it, the part holding the newest exemplar stroke kept.

        The region is found from colour and texture, and a neighbour of one colour and
        texture with the strokes' material is part of it, however the artist has
        treated it.  Where the artist (or an accepted suggestion) has hatched a part of the
        region with strokes no longer than :data:`OTHER_HATCH_LENGTH` times the
        exemplar's (hatching, not line art), that part is done: the region stops there,
        and what lies beyond it only through it is left for strokes drawn there (grass
        either side of a hatched band of gravel of its colour were one region; the fill
        of one reached into the gaps of the other's hatching).  Covered parts wholly
        enclosed by what is kept stay in the region (the middle of a shape hatched before
        the exemplar's strokes).  Only strokes older than the exemplar's count, and
        nothing is cut when the newest stroke lies on covered pixels (it is drawn over
        earlier hatching).
        """
        # only strokes from before the repetition began: the artist's strokes the grouping
        # left out (over another colour of the same object) lie among the exemplar's
        first = int(min(indices))
        if first == 0:
            return region
        exemplar = [self.history[i] for i in indices]
        low, high = self._extents.of(self.history)
        spacing = exemplar_spacing(exemplar)
        rows, cols = mask_box(region)
        reach = np.ceil(COVERED_FRACTION * spacing) + 2
        before_low, before_high = low[:first], high[:first]
        near = np.flatnonzero(
            (before_high[:, 0] >= cols.start - reach) & (before_low[:, 0] < cols.stop + reach)
            & (before_high[:, 1] >= rows.start - reach) & (before_low[:, 1] < rows.stop + reach))
        if not len(near):
            return region
        ex = np.asarray(indices, np.intp)
        longest = OTHER_HATCH_LENGTH * max(float(np.median(np.hypot(*(high[ex] - low[ex]).T))),
                                           1.0)
        near = near[np.hypot(*(high[near] - low[near]).T) <= longest]
        if not len(near):
            return region
        return _cut_at_hatching(region, low[near], high[near], exemplar[-1].centroid, spacing)

    def _exemplar_strokes(self, sug: Suggestion) -> list[Stroke]:
        return [self.history[i] for i in sug.exemplar]

    def _exemplar_in_region(self, indices: Sequence[int], region: np.ndarray) -> list[int]:
        """The exemplar strokes (history indices, oldest first) that lie in ``region``
        (H, W) bool, when at least two do; else all of ``indices``.

        A stroke lies in the region when :data:`IN_REGION_SHARE` of its points do.  The
        grouping takes the recent strokes that repeat, and an artist who hatched one
        material and moved on to the next of the same colour brings the last material's
        strokes along; once the region has parted the two, those strokes would set the
        new fill's spacing and shapes (a gravel sliver hatched at 6 px gave the grass
        beside it, hatched at 7 px, a 5.7 px fill).
        """
        h, w = region.shape
        inside = []
        for i in indices:
            pts = self.history[i].points
            cols = np.clip(pts[:, 0].astype(np.int64), 0, w - 1)
            rows = np.clip(pts[:, 1].astype(np.int64), 0, h - 1)
            on = (pts[:, 0] >= 0) & (pts[:, 0] < w) & (pts[:, 1] >= 0) & (pts[:, 1] < h)
            if np.mean(on & region[rows, cols]) >= IN_REGION_SHARE:
                inside.append(i)
        return inside if len(inside) >= 2 else list(indices)

    def _on_image(self, stroke: Stroke) -> bool:
        h, w = self.reference.shape
        x, y = stroke.centroid
        return 0 <= x < w and 0 <= y < h

    def _need_suggestion(self, action: str) -> Suggestion:
        if self.suggestion is None:
            raise ValueError(f"There is no suggestion to {action}: draw a few similar "
                             "strokes first, or use batch fill.")
        return self.suggestion

    @staticmethod
    def _check_indices(indices, size: int, what: str) -> list[int]:
        if isinstance(indices, (str, bytes)) or not hasattr(indices, "__iter__"):
            raise ValueError(f"Give the {what} indices as a list of integers, got "
                             f"{indices!r}.")
        out = []
        for i in indices:
            try:
                index = check_integer(i, f"A {what} index", low=0, high=size - 1)
            except ValueError as exc:
                raise ValueError(f"{i!r} is not a valid {what} index (there are {size}): "
                                 f"{exc}") from exc
            out.append(index)
        return sorted(set(out))


class _HistoryExtents:
    """Bounding boxes of a history's strokes, extended as strokes are appended.

    The boxes are kept for the list seen last time and reused while the history is that
    same list, no shorter, with the same stroke at the last known position (a list
    replaced, cut, or edited in front of that position is summarised afresh).  Comparing
    the whole prefix instead, element by element, cost 2.4 ms of every suggestion on a
    history of 50,000 strokes.
    """

    def __init__(self):
        self.history: list[Stroke] | None = None
        self.known = 0
        self.last: Stroke | None = None
        self.low = np.zeros((0, 2))
        self.high = np.zeros((0, 2))

    def of(self, history: list[Stroke]) -> tuple[np.ndarray, np.ndarray]:
        """(K, 2) low and high corners of the K history strokes, pixels (x, y)."""
        known = self.known
        if (history is not self.history or known > len(history)
                or (known and history[known - 1] is not self.last)):
            known = 0
            self.low, self.high = np.zeros((0, 2)), np.zeros((0, 2))
        if known < len(history):
            low, high = stroke_extents(history[known:])
            self.low = np.concatenate([self.low, low])
            self.high = np.concatenate([self.high, high])
        self.history, self.known = history, len(history)
        self.last = history[-1] if history else None
        return self.low, self.high


CUT_PX_PER_SPACING = 4.0
"""The cut at earlier hatching (:func:`_cut_at_hatching`) is found at this many pixels per
spacing: the covered area is fuzzy by a spacing anyway, and at full size the 50,000
strokes of a filled layer took 0.3 s to draw over 2048 x 2048."""


def _cut_at_hatching(region: np.ndarray, low: np.ndarray, high: np.ndarray, newest,
                     spacing: float) -> np.ndarray:
    """(H, W) bool: ``region`` less the parts that short strokes cover and what lies beyond
    them, seen from the point ``newest`` (x, y).

    The strokes are given by their bounding boxes, ``low`` and ``high`` (K, 2) corners
    (x, y): a stroke up to twice the exemplar's length covers, within
    :data:`~core.region.COVERED_FRACTION` spacings, about what its box's corners and
    centre do, and the boxes are kept as strokes are added (drawing the points of the
    50,000 strokes of a filled layer took 0.1 s).  The covered parts the rest wholly
    encloses stay, and a spacing along the cut is given back (the cover reaches that far
    past the hatching's outer strokes).  ``region`` itself when ``newest`` is covered or
    nothing is."""
    h, w = region.shape
    rs, cs = mask_box(region)
    scale = min(1.0, CUT_PX_PER_SPACING / spacing)
    reach = COVERED_FRACTION * spacing * scale
    size = (max(1, int(np.ceil((cs.stop - cs.start) * scale))),
            max(1, int(np.ceil((rs.stop - rs.start) * scale))))
    inside = cv2.resize(region[rs, cs].view(np.uint8) * np.uint8(255), size,
                        interpolation=cv2.INTER_AREA) >= 128
    # the four corners and the centre: no two further apart along a stroke than 1.6
    # spacings, so the disks of a spacing round them leave no gap on it
    pts = np.concatenate([low, high, np.column_stack([low[:, 0], high[:, 1]]),
                          np.column_stack([high[:, 0], low[:, 1]]), 0.5 * (low + high)])
    pix = np.floor((pts - (cs.start, rs.start)) * scale).astype(np.int64)
    # a stroke just off the box still covers pixels inside it: the canvas reaches past it
    pad = int(np.ceil(reach)) + 1
    near = ((pix[:, 0] >= -pad) & (pix[:, 0] < size[0] + pad)
            & (pix[:, 1] >= -pad) & (pix[:, 1] < size[1] + pad))
    if not near.any():
        return region
    ink = np.ones((size[1] + 2 * pad, size[0] + 2 * pad), np.uint8)
    ink[pix[near, 1] + pad, pix[near, 0] + pad] = 0
    covered = (cv2.distanceTransform(ink, cv2.DIST_L2, 3) < reach)[pad:-pad, pad:-pad]
    covered &= inside
    col = int(np.clip((newest[0] - cs.start) * scale, 0, size[0] - 1))
    row = int(np.clip((newest[1] - rs.start) * scale, 0, size[1] - 1))
    if not covered.any() or covered[row, col]:
        return region
    kept = nearest_component(inside & ~covered, ((col + 0.5), (row + 0.5)))
    if not kept.any():
        return region
    gap = cv2.distanceTransform((~kept).view(np.uint8), cv2.DIST_L2, 3)
    kept |= (gap <= reach) & inside
    kept |= covered & enclosed_by(kept)
    out = np.zeros((h, w), bool)
    out[rs, cs] = resize_mask(kept, (rs.stop - rs.start, cs.stop - cs.start)) & region[rs, cs]
    return out if out.any() else region


def _region_mask(mask, shape) -> np.ndarray:
    """A boolean (H, W) region mask, or a ValueError: NaN does not mean "inside"."""
    if mask is None:
        raise ValueError("A region mask is required: an (H, W) boolean array.")
    arr = np.asarray(mask)
    if arr.dtype.kind in "fc" and not np.all(np.isfinite(arr)):
        raise ValueError("The region mask contains NaN or infinite values; pass a boolean "
                         "mask.")
    return check_mask(arr, shape)


def _points(value, what: str) -> np.ndarray:
    """(N, 2) finite float points, or a ValueError with a sentence."""
    if np.iscomplexobj(value):
        raise ValueError(f"{what} must be real (x, y) pixels, got complex values.")
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{what} must be (x, y) pixel pairs: {exc}.") from exc
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(f"{what} must be an (N, 2) array of (x, y) pixels, got shape "
                         f"{arr.shape}.")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{what} contains NaN or infinite coordinates.")
    return arr

