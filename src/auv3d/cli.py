"""Command-line interface: `auv3d <command> --help`."""

from __future__ import annotations

import argparse
import sys

from auv3d import __version__


def _demo(args: argparse.Namespace) -> int:
    from auv3d.demo import run_demo

    results = run_demo(args.out)
    return 0 if all(r["success"] for r in results.values()) else 1


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="auv3d", description="AUV 3D path following and collision avoidance."
    )
    parser.add_argument("--version", action="version", version=f"auv3d {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser(
        "demo",
        help="fly the LOS+PID autopilot on the test path (with and without current)",
        description="Fly the classical autopilot on test_path and test_path_current; write "
        "rollouts, plots and demo.json. Exit code 1 if a run does not reach the end.",
    )
    demo.add_argument("--out", default="results", help="output folder (default: results)")
    demo.set_defaults(func=_demo)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, FileNotFoundError, OSError) as exc:
        print(f"auv3d {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"auv3d {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
