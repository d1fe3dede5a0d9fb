"""Autostroke's core: stroke synthesis and inference in pure numpy, scipy and OpenCV.

Nothing here imports bpy, so pipelines and tests use it without Blender.  Coordinates are
reference-image pixels: x to the right, y down, origin at the top-left corner.

Public names
------------
Stroke, stroke_summaries, transform_stroke
    A drawn stroke: points and per-point attributes; centroid and dominant direction;
    those of many strokes at once; a stroke turned about a point.
Reference, load_label_image
    The reference image and its cached features; a label image of one's own.
synthesize, synthesize_detailed, SynthesisResult
    Fill a region with strokes in the style of an exemplar.
Autocompleter, Suggestion, FillParams
    The autocomplete session: add strokes, get suggestions, accept, reject, edit.
auto_colour, OnnxSegmenter
    Colour strokes from the reference; a user's segmentation model.

Other modules are imported by name (``core.region``, ``core.animation``, ...); shots'
modules (``animation``, ``sequence``, ``shotfiles``) load only when used.
"""

import os

# OpenCV reads OpenEXR only when this is set before its first EXR read (it is off by
# default for files from untrusted sources; a reference is a file the artist chose), and
# the add-on and the farm read references as files: EXR is one of the formats they take
os.environ.setdefault("OPENCV_IO_ENABLE_OPENEXR", "1")

from .analysis import OnnxSegmenter, load_label_image  # noqa: E402
from .inference import FillParams  # noqa: E402
from .reference import Reference  # noqa: E402
from .session import Autocompleter, Suggestion, auto_colour  # noqa: E402
from .stroke import Stroke, stroke_summaries, transform_stroke  # noqa: E402
from .synthesis import SynthesisResult, synthesize, synthesize_detailed  # noqa: E402

__all__ = [
    "Autocompleter",
    "FillParams",
    "OnnxSegmenter",
    "Reference",
    "Stroke",
    "Suggestion",
    "SynthesisResult",
    "auto_colour",
    "load_label_image",
    "stroke_summaries",
    "synthesize",
    "synthesize_detailed",
    "transform_stroke",
]
