"""The ogtool command line."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from ogtool.errors import OgToolError


def _cmd_plot(args: argparse.Namespace) -> int:
    from ogtool.plot import plot_log

    for path in plot_log(Path(args.log), Path(args.output)):
        print(path)
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand."""
    parser = argparse.ArgumentParser(prog="ogtool", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    plot = sub.add_parser("plot", help="plot a closed-loop log (og-sim, og-firmware) as PNGs")
    plot.add_argument("log", help="the CSV log")
    plot.add_argument("-o", "--output", required=True, help="folder for the PNGs")
    plot.set_defaults(func=_cmd_plot)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ogtool console script; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except OgToolError as e:
        print(f"ogtool: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
