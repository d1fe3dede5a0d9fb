"""``python -m autostroke_farm chunk ...`` (one chunk) or ``run ...`` (a whole shot)."""

from __future__ import annotations

import argparse
import sys

from pathlib import Path

from core.shotfiles import load_style

from .chunks import check_plates, parse_frames, plate_reader, run_chunk


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m autostroke_farm",
                                     description="Texture a shot with Autostroke in chunks.")
    sub = parser.add_subparsers(dest="command", required=True)

    def common(p):
        p.add_argument("--style", required=True, help="style file (core.shotfiles.save_style)")
        p.add_argument("--sequence", required=True,
                       help="reference sequence: frame_####.png pattern, folder or movie")
        p.add_argument("--out", required=True, help="folder for the per-frame result files")
        p.add_argument("--boil", default="hold",
                       help="hold (default), 'every frame', 'every N' or 'on twos'")
        p.add_argument("--movie-first", type=int, default=None,
                       help="frame number of a movie's first frame (default: the plate "
                       "numbering the style was exported with, else 1)")

    chunk = sub.add_parser("chunk", help="compute and write one chunk of frames")
    common(chunk)
    chunk.add_argument("--first", type=int, required=True)
    chunk.add_argument("--last", type=int, required=True,
                       help="last frame of the chunk, or of the shot with --count")
    chunk.add_argument("--count", type=int, help="chunk size: the chunk ends at "
                       "min(first + count - 1, last)")
    run = sub.add_parser("run", help="submit every chunk of a shot to Dask and wait")
    common(run)
    run.add_argument("--frames", required=True, help="FIRST-LAST, e.g. 1-96")
    run.add_argument("--chunk-size", type=int, default=24)
    run.add_argument("--scheduler", help="tcp://HOST:8786; default: a local cluster")
    run.add_argument("--workers", type=int, default=2, help="local cluster processes")
    run.add_argument("--retries", type=int, default=3)
    args = parser.parse_args(argv)
    # paths as the reader typed them, relative to here: a worker elsewhere (a scheduler's)
    # runs in its own folder, so they go out absolute (on storage every machine mounts)
    args.style, args.out = str(Path(args.style).absolute()), str(Path(args.out).absolute())
    if not args.sequence.startswith(("http://", "https://")):
        args.sequence = str(Path(args.sequence).absolute())
    try:
        if args.command == "chunk" or not args.scheduler:
            # here, once, not in every chunk's retries; with a scheduler elsewhere the
            # paths may exist only on the farm's storage, and its workers say so
            style = load_style(args.style)
            _check_out(Path(args.out))
            if args.command == "run":
                # every plate first: a chunk that cannot succeed is not retried on workers
                first, last = parse_frames(args.frames)
                check_plates(plate_reader(style, args.sequence, args.movie_first), style,
                             first, last)
        if args.command == "run" and not args.scheduler and args.workers < 1:
            raise ValueError(f"A local cluster needs at least one worker, got "
                             f"--workers {args.workers}.")
        if args.command == "chunk":
            if args.count is not None and args.count < 1:
                raise ValueError(f"--count is the chunk's size in frames and must be at "
                                 f"least 1, got {args.count}.")
            last = args.last if args.count is None else min(args.first + args.count - 1,
                                                            args.last)
            files = run_chunk(args.style, args.sequence, args.first, last, args.out,
                              boil=args.boil, movie_first=args.movie_first)
            print(f"autostroke_farm: frames {args.first}-{last}: {len(files)} files in "
                  f"{args.out}")
        else:
            from .dask_job import run_job

            first, last = parse_frames(args.frames)
            done = run_job(args.style, args.sequence, first, last, args.out,
                           chunk_size=args.chunk_size, scheduler=args.scheduler,
                           workers=args.workers, retries=args.retries, boil=args.boil,
                           movie_first=args.movie_first)
            print(f"autostroke_farm: {len(done['files'])} frames in {len(done['chunks'])} "
                  f"chunks, {done['seconds']:.1f} s")
    except (ValueError, RuntimeError) as exc:
        print(f"autostroke_farm: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:               # an unreachable scheduler, a disk full
        where = f" (Dask scheduler {args.scheduler})" if getattr(args, "scheduler", None) \
            else ""
        print(f"autostroke_farm: {exc}{where}; check the path or the scheduler and run "
              "again.", file=sys.stderr)
        return 2
    return 0


def _check_out(out: Path) -> None:
    """The output folder exists, or can be made: a ValueError sentence otherwise."""
    blocker = next((p for p in (out, *out.parents) if p.exists()), None)
    if blocker is not None and not blocker.is_dir():
        raise ValueError(f"{str(blocker)!r} is a file, not a folder; give --out a folder.")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ValueError(f"The output folder {str(out)!r} cannot be made ({exc.strerror}); "
                         "give --out a folder you can write to.") from exc


if __name__ == "__main__":
    raise SystemExit(main())
