"""The ``fov`` command of the Python package (the ``fov`` console script and ``python -m fov``).

Every subcommand of the Rust ``fov`` command is the same Rust code, run by the extension
(:func:`fov._fov.cli_main`): the same output, exit status and signal handling as the binary.
Two subcommands are the package's own, in Python: ``figures`` and ``animate`` (matplotlib).
"""

from __future__ import annotations

import argparse
import os
import sys

from . import FovError, Scenario, _fov, builtin_scenarios, simulate

#: The subcommands of the Python package (every other name goes to the Rust command).
PYTHON_COMMANDS = ("figures", "animate")

#: What ``fov --help`` says after the Rust command's subcommands.
AFTER_HELP = """Commands of the Python package (`fov figures --help`; matplotlib: pip install 'fov[figures]'):
  figures          Write the paper's figures of a run as PNG, or a campaign's preservation rates per cell
  animate          Animate a run (robots, FOV triangles, edges, estimates, clock) as GIF or MP4"""


def _campaign_figure(args: argparse.Namespace) -> int:
    from .figures import campaign_figure

    print(campaign_figure(args.scenario, args.out, panel=args.panel, x=args.x, y=args.y))
    return 0


def _figures(args: argparse.Namespace) -> int:
    from .figures import write_figures

    if args.scenario.endswith(".json"):
        return _campaign_figure(args)
    for flag, value in (("--panel", args.panel), ("--x", args.x), ("--y", args.y)):
        if value is not None:
            raise FovError(f"figures: {flag} is for a campaign's summary.json, not a scenario")
    sc = Scenario.builtin(args.scenario) if args.scenario in builtin_scenarios() else Scenario.from_toml(args.scenario)
    run = simulate(sc, log_every=args.log_every, raise_on_stop=False)
    for path in write_figures(run, sc, args.out):
        print(path)
    stopped = run.summary.get("stopped")
    if stopped:
        # As `fov run`: what was computed is drawn, and the exit status says it is partial.
        print(
            f"error: the run stopped at t = {stopped['t_s']} s: {stopped['reason']} (figures up to then were written)",
            file=sys.stderr,
        )
        return 3
    return 0


def _animate(args: argparse.Namespace) -> int:
    from .animate import animate

    frames = animate(args.source, args.out, every=args.every, fps=args.fps, dpi=args.dpi)
    print(f"{args.out}: {frames} frames")
    return 0


def main(argv: list[str] | None = None, prog: str = "python -m fov") -> int:
    """The ``fov`` command with the arguments ``argv`` (default: ``sys.argv[1:]``); returns the
    exit status. ``figures`` and ``animate`` run here; any other argument list goes to the Rust
    command (``fov --help`` lists both kinds). ``prog`` is the name in usage lines."""
    args = sys.argv[1:] if argv is None else list(argv)
    if args[:1] == ["help"] and args[1:2] and args[1] in PYTHON_COMMANDS:
        args = [args[1], "--help"]
    if args[:1] and args[0] in PYTHON_COMMANDS:
        return _python_main(args, prog)
    # Python's buffered output first, then the command's (Rust writes to the file descriptors
    # and flushes its own stdout before it returns).
    sys.stdout.flush()
    sys.stderr.flush()
    return _fov.cli_main([prog, *args], AFTER_HELP)


def console_main() -> None:
    """The ``fov`` console script: :func:`main` with ``sys.argv``, exiting with its status."""
    sys.exit(main(sys.argv[1:], prog=os.path.basename(sys.argv[0]) or "fov"))


def _python_main(argv: list[str], prog: str) -> int:
    """``figures`` and ``animate``."""
    parser = argparse.ArgumentParser(prog=prog)
    sub = parser.add_subparsers(dest="command", required=True)
    fig = sub.add_parser(
        "figures",
        help="write the paper's figures of a run as PNG, or a campaign's preservation rates per cell",
    )
    fig.add_argument(
        "scenario",
        nargs="?",
        default="paper",
        help="built-in name or .toml path (default: paper), or a campaign's summary.json",
    )
    fig.add_argument("--out", required=True, help="output directory (for a summary.json: the PNG file)")
    fig.add_argument("--log-every", type=int, default=10, help="record every N-th step (default 10)")
    fig.add_argument(
        "--panel",
        metavar="FACTOR",
        default=None,
        help="summary.json: one panel per level of this grid factor (default: the factor with the most levels)",
    )
    fig.add_argument("--x", metavar="FACTOR", default=None, help="summary.json: the factor along x (default: the first other)")
    fig.add_argument("--y", metavar="FACTOR", default=None, help="summary.json: the factor along y (default: the next other)")
    fig.set_defaults(run=_figures)
    ani = sub.add_parser(
        "animate",
        help="animate a run (robots, FOV triangles, acting and lost edges, estimates, clock) as GIF or MP4",
    )
    ani.add_argument("source", help="built-in scenario name, .toml path, or an .mcap log of fov run / fov.simulate")
    ani.add_argument("--out", required=True, help="output file: .gif, or .mp4 with ffmpeg on the PATH")
    ani.add_argument("--every", type=int, default=None, help="draw every K-th step or log row (default: about 150 frames)")
    ani.add_argument("--fps", type=int, default=20, help="frames per second (default 20)")
    ani.add_argument("--dpi", type=int, default=80, help="resolution (default 80)")
    ani.set_defaults(run=_animate)
    args = parser.parse_args(argv)
    try:
        status: int = args.run(args)
    except FovError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    return status
