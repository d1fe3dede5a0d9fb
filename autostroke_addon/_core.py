"""Where the add-on finds ``core``, and the names of it the add-on uses.

The extension build copies ``core/`` into this package, so the installed add-on imports it
relatively (it lives at ``bl_ext.<repo>.autostroke``).  In a development checkout the
top-level ``core`` package is used instead.  Every name the add-on takes from ``core`` is
listed here, so a reader's trail leads to the module that defines it.  ``animation`` and
``shotfiles`` are imported when first asked for: drawing a still never needs them.
"""

try:
    from . import core  # the built extension
except ImportError:
    import core  # a development checkout, with the repository on sys.path

from importlib import import_module  # noqa: E402

# imported by name, not reached through whatever ``core/__init__`` happens to import
(carry_style, inference, limits, reference, region_edit, sequence, session, stroke,
 worker) = (import_module(f"{core.__name__}.{name}") for name in
            ("carry_style", "inference", "limits", "reference", "region_edit", "sequence",
             "session", "stroke", "worker"))

_LAZY_MODULES = ("animation", "shotfiles")


def __getattr__(name: str):
    if name in _LAZY_MODULES:
        module = import_module(core.__name__ + "." + name)
        globals()[name] = module
        return module
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


Style = carry_style.Style
Autocompleter = session.Autocompleter
Suggestion = session.Suggestion
Stroke = stroke.Stroke
MIN_SPACING = limits.MIN_SPACING
MAX_REFERENCE_PIXELS = limits.MAX_REFERENCE_PIXELS
MAX_REFERENCE_SIDE = limits.MAX_REFERENCE_SIDE
FillParams = inference.FillParams
orientation_field = inference.orientation_field
Reference = reference.Reference
LiveWire = region_edit.LiveWire
scissors_region = region_edit.scissors_region
sequence_frame = sequence.sequence_frame
strokes_from_flat = stroke.strokes_from_flat
CancelToken = worker.CancelToken
Cancelled = worker.Cancelled
DaemonWorker = worker.DaemonWorker
check_cancelled = worker.check_cancelled

__all__ = ["animation", "shotfiles", "Autocompleter", "CancelToken", "Cancelled",
           "DaemonWorker", "FillParams", "MAX_REFERENCE_PIXELS",
           "MAX_REFERENCE_SIDE", "MIN_SPACING", "Reference", "Stroke", "Style",
           "Suggestion", "check_cancelled", "LiveWire", "orientation_field",
           "scissors_region", "sequence_frame", "strokes_from_flat"]
