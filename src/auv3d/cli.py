"""Command-line interface: `auv3d <command> --help`."""

from __future__ import annotations

import argparse
import sys

from auv3d import __version__


def _demo(args: argparse.Namespace) -> int:
    from auv3d.demo import run_demo

    results = run_demo(args.out)
    return 0 if all(r["success"] for r in results.values()) else 1


def _bench(args: argparse.Namespace) -> int:
    from auv3d.bench import run_env_bench

    if args.seconds <= 0:
        raise ValueError(f"--seconds must be > 0, got {args.seconds}")
    sizes = tuple(args.num_envs)
    if any(n < 1 for n in sizes):
        raise ValueError(f"--num-envs must be positive, got {sizes}")
    run_env_bench(tuple(args.scenario), sizes, args.seconds, args.json)
    return 0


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

    from auv3d.bench import BATCH_SIZES, BENCH_SCENARIOS

    bench = sub.add_parser(
        "bench",
        help="environment throughput (env-steps/s), single and batched",
        description="Env-steps/s with random actions for the single Gymnasium env and the "
        "batched VecEnv, per scenario, with the numba thread count.",
    )
    bench.add_argument("--scenario", nargs="+", default=list(BENCH_SCENARIOS),
                       help="scenarios (default: %(default)s)")  # fmt: skip
    bench.add_argument("--num-envs", nargs="+", type=int, default=list(BATCH_SIZES),
                       help="batch sizes (default: %(default)s)")  # fmt: skip
    bench.add_argument("--seconds", type=float, default=2.0, help="time per measurement")
    bench.add_argument("--json", help="write the records to this JSON file")
    bench.set_defaults(func=_bench)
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
