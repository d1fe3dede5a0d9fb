"""Texture a shot on a farm: Autostroke's frame-range carry in chunks, on real engines.

Pipeline side only (never bundled in the Blender extension; ``build.py`` packs
``autostroke_addon`` and ``core`` alone).  The per-chunk work is pure ``core``
(:func:`core.shotfiles.write_chunk`); this package gives it a command line
(``python -m autostroke_farm chunk``, what Open Job Description and Flamenco tasks call)
and a Dask driver (``python -m autostroke_farm run``) that submits one task per chunk.
Dask is an optional extra: ``pip install .[farm]``.
"""

from .chunks import parse_frames, plan_chunks, run_chunk

__all__ = ["parse_frames", "plan_chunks", "run_chunk"]
