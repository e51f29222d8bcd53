"""``omms animate``: a finished run as a GIF or MP4, the top view or the MuJoCo twin
(omms.figures.animate)."""
from __future__ import annotations

import sys

from .progress import Line


def add_parser(sub) -> None:
    p = sub.add_parser("animate", help="animate a finished run (GIF or MP4)")
    p.add_argument("run_dir", help="a folder written by omms run")
    p.add_argument("--view", default="top", choices=("top", "twin"),
                    help="top: 2D, from the time series; twin: the MuJoCo model posed from it "
                    "(needs mujoco; without a screen omms sets MUJOCO_GL=egl, or osmesa, if "
                    "MUJOCO_GL is unset) (default: %(default)s)")
    p.add_argument("--speedup", type=float, default=20.0, metavar="S",
                    help="simulated s per s of video, > 0 (default: %(default)g)")
    p.add_argument("--fps", type=float, default=10.0, metavar="F",
                    help="frames per s of video, > 0; at most 10,000 frames in all "
                    "(default: %(default)g)")
    p.add_argument("--format", default="gif", choices=("gif", "mp4"),
                    help="gif (held in memory, at most 1 GiB of frames) or mp4 (needs "
                    "imageio-ffmpeg) (default: %(default)s)")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.set_defaults(func=command)


def command(args) -> int:
    from ..figures.animate import animate_run

    def warn(msg: str) -> None:
        print(f"omms: warning: {msg}", file=sys.stderr)

    line = None if args.quiet else Line(sys.stderr)
    show = None if line is None else (
        lambda i, n: line.show(f"rendering frame {i}/{n}", i / n, final=i == n))
    try:
        out = animate_run(args.run_dir, view=args.view, speedup=args.speedup, fps=args.fps,
                          fmt=args.format, progress=show, warn=warn)
    finally:
        if line is not None:
            line.end()
    print(out)
    return 0
