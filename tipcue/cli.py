"""The ``tipcue`` command line."""

from __future__ import annotations

import argparse
import sys

from . import __version__


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {value}")
    return value


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {value}")
    return value


def _cmd_demo(args: argparse.Namespace) -> int:
    from .demo import run_demo

    run_demo(args.constellation, args.sats, args.orbits, as_json=args.json)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="tipcue",
        description="tipcue: a MuJoCo testbed for autonomous tip-and-cue Earth-observing constellations.",
    )
    parser.add_argument("--version", action="version", version=f"tipcue {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    demo = sub.add_parser(
        "demo",
        help="the main job: propagate a constellation (J2) and print its ground-track facts",
        description="Propagate a ring or string constellation with J2 and print, per satellite, the "
        "sub-satellite point, nodal period, ground-track shift per orbit and node regression "
        "(each beside its analytic value).",
    )
    demo.add_argument("--constellation", choices=["ring", "string"], default="ring", help="geometry (default ring)")
    demo.add_argument("--sats", type=_positive_int, default=6, help="number of satellites (default 6)")
    demo.add_argument("--orbits", type=_positive_float, default=3.0, help="orbits to propagate (default 3)")
    demo.add_argument("--json", action="store_true", help="print the facts as one JSON line")
    demo.set_defaults(func=_cmd_demo)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    try:
        return args.func(args)
    except ValueError as exc:
        parser.exit(2, f"tipcue {args.command}: error: {exc}\n")


if __name__ == "__main__":
    sys.exit(main())
