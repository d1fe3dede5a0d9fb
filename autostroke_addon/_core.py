"""Where the add-on finds ``core``: bundled inside the built extension, or the checkout's.

The extension build copies ``core/`` into this package, so the installed add-on imports it
relatively (it lives at ``bl_ext.<repo>.autostroke``).  In a development checkout the
top-level ``core`` package is used instead.
"""

try:
    from . import core  # noqa: F401  (the built extension)
except ImportError:
    import core  # noqa: F401  (a development checkout, with the repository on sys.path)
