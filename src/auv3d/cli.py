"""Command-line interface: `auv3d <command> --help`."""

from __future__ import annotations

import argparse
import os
import re
import shutil
import sys
from pathlib import Path

from auv3d import __version__


def _positive(**values: int) -> None:
    for name, v in values.items():
        if v < 1:
            raise ValueError(f"--{name.replace('_', '-')} must be positive, got {v}")


def _non_negative(**values: int) -> None:
    for name, v in values.items():
        if v < 0:
            raise ValueError(f"--{name.replace('_', '-')} must be >= 0, got {v}")


def _at_most(limit: int, **values: int) -> None:
    """Counts that size what is held in memory at once are bounded (issue 21: --episodes 1e9
    grew to 16 GB); the line says what the bound protects."""
    for name, v in values.items():
        if v > limit:
            raise ValueError(f"--{name.replace('_', '-')} must be at most {limit:,} (each is held "
                             f"in memory), got {v:,}")  # fmt: skip


def _demo(args: argparse.Namespace) -> int:
    from auv3d.studies.demo import run_demo

    results = run_demo(args.out)
    return 0 if all(r["success"] for r in results.values()) else 1


def _progress(args: argparse.Namespace) -> bool:
    """Progress unless --no-progress: a bar on a terminal, else a line at least every 20 s
    (`auv3d.common.progress`), so that a log shows the work going on."""
    return not getattr(args, "no_progress", False)


def _bench(args: argparse.Namespace) -> int:
    from auv3d.studies.bench import check_seconds, run_env_bench

    check_seconds(args.seconds)
    from auv3d.envs.config import MAX_NUM_ENVS

    sizes = tuple(args.num_envs)
    if any(n < 1 for n in sizes):
        raise ValueError(f"--num-envs must be positive, got {sizes}")
    _at_most(MAX_NUM_ENVS, num_envs=max(sizes))
    if args.train:
        from auv3d.studies.bench import run_train_bench

        if args.train_steps < 1:
            raise ValueError(f"--train-steps must be positive, got {args.train_steps}")
        run_train_bench(tuple(args.preset), args.train_steps, json_path=args.json,
                        threads=args.threads)  # fmt: skip
    else:
        run_env_bench(tuple(args.scenario), sizes, args.seconds, args.json, noise=args.noise,
                      version=args.version)  # fmt: skip
    return 0


def _train(args: argparse.Namespace) -> int:
    from pathlib import Path

    from auv3d.envs.config import load_toml
    from auv3d.training.train import TrainConfig, resolve_config, train

    if args.resume:
        out = Path(args.resume)
        if not (out / "config.toml").is_file():
            raise ValueError(f"{out}: not a run folder (no config.toml)")
        options = ("lambda_r", "config", "total_steps", "threads", "seed", "preset", "out")
        given = [a for a in options if getattr(args, a) is not None]
        if given or args.set:
            flags = ", ".join("--" + g.replace("_", "-") for g in given) or "--set"
            raise ValueError(f"--resume continues a run with its own config.toml; drop {flags}")
        cfg = load_toml(TrainConfig, out / "config.toml")
    else:
        if args.total_steps == 0:  # in the config 0 means "the preset's budgets": not asked
            raise ValueError("--total-steps must be positive, got 0")  # (< 0: the config says)
        cfg = resolve_config(
            args.preset or "default",
            args.config,
            args.set,
            lambda_r=args.lambda_r,
            seed=args.seed,
            total_steps=args.total_steps,
            threads=args.threads,
        )
        out = (
            Path(args.out)
            if args.out
            else Path("runs") / (f"{cfg.preset}_lambda{cfg.env.reward.lambda_r:g}_seed{cfg.seed}")
        )
    train(cfg, out, resume=bool(args.resume), command=sys.argv, progress=_progress(args))
    return 0


def _env_options(parser: argparse.ArgumentParser) -> None:
    """--config / --set: changes to the environment a policy flies in (see `_env_override`)."""
    parser.add_argument("--config", metavar="FILE",
                        help="EnvConfig TOML changes on top of the policy's training "
                             "environment (default: none, that environment as it was)")  # fmt: skip
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="an EnvConfig change, e.g. sonar.range_m=30 (repeatable)")  # fmt: skip


def _env_override(args: argparse.Namespace, policy):
    """The environment `--config FILE` / `--set KEY=VALUE` ask for, on top of the one the
    policy was trained in (or the v0 defaults); None without either. Says so on stderr."""
    import dataclasses

    from auv3d.common.config import merge_dicts, parse_override, read_toml, set_nested
    from auv3d.envs.config import EnvConfig, default_env_config, env_dict, from_dict

    if not (args.config or args.set):
        return None
    base = getattr(policy, "env_config", None)
    data = dataclasses.asdict(base if base is not None else default_env_config("v0"))
    if args.config:
        data = merge_dicts(data, env_dict(read_toml(args.config), data["version"]))
    for item in args.set:
        keys, value = parse_override(item)
        set_nested(data, keys, value, item)
    config = from_dict(EnvConfig, data)
    what = " ".join(([f"--config {args.config}"] if args.config else [])
                    + [f"--set {s}" for s in args.set])  # fmt: skip
    origin = "its training environment" if base is not None else "the v0 defaults"
    print(f"note: the environment is {origin} changed by {what}", file=sys.stderr)
    return config


def _evaluate(args: argparse.Namespace) -> int:
    from pathlib import Path

    from auv3d.analysis.evaluate import (
        MAX_EPISODES,
        MAX_RECORDED,
        evaluate,
        load_controller,
        markdown_table,
        write_tables,
    )
    from auv3d.common.files import safe_filename

    _positive(episodes=args.episodes)
    _non_negative(seed=args.seed, save_rollouts=args.save_rollouts)
    _at_most(MAX_EPISODES, episodes=args.episodes)
    _at_most(MAX_RECORDED, save_rollouts=args.save_rollouts)
    twice = sorted({s for s in args.scenario if args.scenario.count(s) > 1})
    if twice:  # refused, not merged: one row per scenario name
        raise ValueError(f"--scenario {', '.join(twice)} given more than once")
    out = Path(args.out) if args.out else None
    stale = _earlier_rollouts(out) if out is not None else []  # refused here if not ours
    policy = load_controller(args.policy, replan=args.replan, terminal=args.terminal or False)
    config = _env_override(args, policy)
    results = {}
    keep = args.save_rollouts if out is not None else 0  # record only what is saved
    staging = out / f".rollouts.partial-{os.getpid()}" if out is not None else None
    try:
        for sc in args.scenario:
            metrics, rollouts = evaluate(policy, sc, args.episodes, args.seed, config=config,
                                         record=keep, progress=_progress(args),
                                         noise=args.noise)  # fmt: skip
            if metrics["scenario"] in results:
                name = metrics["scenario"]
                raise ValueError(f"two scenarios are named {name!r} ({sc} and an earlier one): "
                                 "their rows and rollout files would collide")  # fmt: skip
            results[metrics["scenario"]] = metrics
            if staging is not None:
                stem = safe_filename(metrics["scenario"])
                for ro in rollouts[: args.save_rollouts]:
                    ro.save(staging / f"{stem}_{ro.meta['episode']:03d}.npz")
        if out is not None:
            # The new evaluation replaces the earlier one whole: its rollouts go, so that
            # rollouts/ holds exactly the episodes metrics.* describe.
            for f in stale:
                f.unlink()
            (out / "rollouts").mkdir(parents=True, exist_ok=True)
            if staging.is_dir():
                for f in sorted(staging.iterdir()):
                    f.replace(out / "rollouts" / f.name)
    finally:
        if staging is not None and staging.is_dir():
            shutil.rmtree(staging)
    print(markdown_table(results), end="")
    if out is not None:
        write_tables(results, out)
        print(f"wrote {out}/metrics.json, metrics.csv, metrics.md and rollouts/")
    return 0


_ROLLOUT_NAME = re.compile(r"^.+_\d{3,}\.npz$")  # what `auv3d evaluate` names its rollouts


def _earlier_rollouts(out: Path) -> list:
    """The rollout files an earlier `evaluate --out OUT` left in OUT/rollouts (replaced by
    this evaluation's); anything else there is refused, before any work, not deleted."""
    folder = out / "rollouts"
    if not folder.exists():
        return []
    if not folder.is_dir():
        raise ValueError(f"{folder} is a file, not a folder")
    entries = sorted(folder.iterdir())
    foreign = [p.name for p in entries if not (p.is_file() and _ROLLOUT_NAME.match(p.name))]
    if foreign:
        more = ", ..." if len(foreign) > 3 else ""
        raise ValueError(f"{folder} holds files evaluate did not write ("
                         f"{', '.join(foreign[:3])}{more}); choose another --out")  # fmt: skip
    return entries


def _plot(args: argparse.Namespace) -> int:
    from pathlib import Path

    from auv3d.analysis import plotting as pl
    from auv3d.analysis.rollout import Rollout
    from auv3d.common.files import unique_stems

    # Figures are named after their rollout files; rollouts of the same name from different
    # folders (two evaluations' ep_000.npz) get their folders in the name, not one figure
    stems = unique_stems(args.rollout)
    rollouts = [Rollout.load(p) for p in args.rollout]
    out = Path(args.out)
    groups = pl.group_by_scene(rollouts)  # one trajectory figure per path and obstacle set
    if len(groups) > 1:
        print(f"the rollouts fly {len(groups)} different scenes: one trajectory figure each")
    written = []
    for g in groups:
        name = "trajectory_3d.png" if len(groups) == 1 else f"{stems[g[0]]}_3d.png"
        written.append(pl.plot_trajectory_3d([rollouts[i] for i in g], out / name))
    for stem, ro in zip(stems, rollouts, strict=True):
        written.append(pl.plot_timeseries(ro, out / f"{stem}_timeseries.png"))
        if len(ro.sonar):  # the sonar view, from the scans the rollout saved
            written.append(pl.plot_sonar(ro, out / f"{stem}_sonar.png"))
        if len(ro.meas):  # recorded with sensor noise on: the navigation errors over time
            written.append(pl.plot_estimation_errors(ro, out / f"{stem}_nav.png"))
    print("wrote " + ", ".join(str(w) for w in written))
    return 0


def _view(args: argparse.Namespace) -> int:
    from auv3d.analysis.rollout import Rollout
    from auv3d.analysis.viewer import write_viewer

    rollouts = [Rollout.load(p) for p in args.rollout]
    out = write_viewer(rollouts, args.out, title=args.title or "", max_frames=args.frames,
                       ray_stride=args.ray_stride)  # fmt: skip
    print(f"wrote {out} ({out.stat().st_size / 1e6:.1f} MB, self-contained: open it in a browser)")
    return 0


def _reproduce(args: argparse.Namespace) -> int:
    from auv3d.analysis.evaluate import MAX_EPISODES
    from auv3d.studies.reproduce import reproduce

    if args.episodes < 1:
        raise ValueError(f"--episodes must be positive, got {args.episodes}")
    _at_most(MAX_EPISODES, episodes=args.episodes)
    if args.train_steps is not None and not args.train:
        raise ValueError("--train-steps needs --train")
    if args.train_steps is not None and args.train_steps < 1:
        raise ValueError(f"--train-steps must be positive, got {args.train_steps}")
    reproduce(args.agents, args.out, args.episodes, args.seed, progress=_progress(args),
              heldout=args.heldout, train=args.train, train_steps=args.train_steps,
              readme=args.readme, viewers=not args.no_viewers)  # fmt: skip
    return 0


def _render(args: argparse.Namespace) -> int:
    from pathlib import Path

    from auv3d.analysis.evaluate import evaluate, load_controller
    from auv3d.analysis.rollout import Rollout
    from auv3d.envs.config import EnvConfig
    from auv3d.envs.render import render_rollout
    from auv3d.world.scenarios import ScenarioSource

    out = Path(args.out)
    if out.suffix.lower() != ".gif":
        raise ValueError(f"{out}: only .gif output is supported")
    _positive(every=args.every, fps=args.fps)
    _non_negative(seed=args.seed)
    if args.fps > 100:
        raise ValueError(f"--fps must be at most 100 (GIF frames last >= 10 ms), got {args.fps}")
    # The rollout is saved beside OUT, a file the user did not name: only over one that an
    # earlier render of this OUT wrote, never over anything else.
    beside = out.with_suffix(".npz")
    if beside.exists() and not _rendered_as(beside, out.name):
        raise ValueError(
            f"{out}: render saves the episode's rollout as {beside}, which exists "
            "and is not an earlier render's; move it or choose another --out"
        )
    ScenarioSource(args.scenario, EnvConfig().scenario)  # an unknown scenario fails before flying
    policy = load_controller(args.policy)
    config = _env_override(args, policy)
    _, rollouts = evaluate(policy, args.scenario, 1, args.seed, config=config, record=True,
                           progress=_progress(args))  # fmt: skip
    rollouts[0].meta["rendered_as"] = out.name
    saved = rollouts[0].save(beside)
    ro = Rollout.load(saved)  # animate from the saved file, like every figure
    render_rollout(ro, out, fps=args.fps, every=args.every)
    print(f"wrote {out} ({ro.meta['end_reason']}, {ro.t[-1]:.0f} s) and {saved}")
    return 0


def _rendered_as(path, gif_name: str) -> bool:
    """Whether `path` is the rollout an earlier ``render --out .../gif_name`` saved."""
    from auv3d.analysis.rollout import Rollout

    try:
        return Rollout.load(path).meta.get("rendered_as") == gif_name
    except (ValueError, OSError):
        return False


def _export(args: argparse.Namespace) -> int:
    from auv3d.policies.export import export_onnx

    out = export_onnx(args.policy, args.onnx)
    print(f"wrote {out}")
    return 0


def _sweep(args: argparse.Namespace) -> int:
    from auv3d.analysis.evaluate import MAX_EPISODES
    from auv3d.envs.config import MAX_NUM_ENVS
    from auv3d.training.sweep import run_sweep

    if args.total_steps == 0:  # in the config 0 means "the preset's budgets": not asked for
        raise ValueError("--total-steps must be positive, got 0")
    _positive(episodes=args.episodes, num_envs=args.num_envs, cpus_per_trial=args.cpus_per_trial)
    _at_most(MAX_EPISODES, episodes=args.episodes)
    _at_most(MAX_NUM_ENVS, num_envs=args.num_envs)

    rows = run_sweep(args.lambda_r, args.seeds, args.preset, args.set, args.address,
                     args.cpus_per_trial, args.num_envs, args.total_steps or 0, args.storage,
                     args.name, args.episodes, threads=args.threads)  # fmt: skip
    return 0 if all(r["status"] == "finished" for r in rows) else 1


TERMINAL_RULES = ("default", "persistent")  # auv3d.analysis.terminal.RULES, not imported here
# to keep `auv3d --help` light (tests/test_cli.py checks they agree)

THREADS_HELP = (
    "numba threads (torch and BLAS keep one); 0: the CPUs this process may use "
    "(default: %(default)s)"
)


def _add_threads(p: argparse.ArgumentParser, default: int | None = 0, text: str = THREADS_HELP):
    p.add_argument("--threads", type=int, default=default, metavar="N", help=text)


def _add_no_progress(p: argparse.ArgumentParser) -> None:
    p.add_argument("--no-progress", action="store_true",
                   help="no progress output (a bar on a terminal; elsewhere, as in a "
                   "log, a line with steps, rate and ETA every 20 s)")  # fmt: skip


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
    demo.add_argument("--out", default="results", help="output folder (default: %(default)s)")
    demo.set_defaults(func=_demo, out_kind="folder")

    tr = sub.add_parser(
        "train",
        help="curriculum training with PPO (Stable-Baselines3)",
        description="Train PPO over the curriculum beginner -> expert on the batched env. "
        "Writes a run folder (config, TensorBoard logs, episodes.csv, checkpoints, the final "
        "policy); one run at a time per folder. Ctrl-C or SIGTERM saves a checkpoint; "
        "--resume continues it (with the run's own settings: no other option goes with it).",
    )
    tr.add_argument("--lambda-r", type=float,
                    help="reward trade-off lambda_r in [0, 1] (default: the preset's)")  # fmt: skip
    tr.add_argument("--seed", type=int, default=None, help="random seed (default: preset's, 0)")
    from auv3d.training.train import PRESET_HELP

    tr.add_argument("--preset", default=None, metavar="NAME",
                    help=f"{PRESET_HELP} (default: default)")  # fmt: skip
    tr.add_argument("--config", help="TOML file overriding the preset (TrainConfig keys)")
    tr.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override any key, e.g. --set ppo.learning_rate=1e-4 (repeatable)",
    )
    tr.add_argument("--total-steps", type=int,
                    help="scale all stage budgets to add up to this, rounded to whole "
                    "rollouts (default: the preset's budgets)")  # fmt: skip
    _add_threads(tr, None, "numba threads; 1: reproducible weights (default: the "
                 "config's threads, 0: from the machine)")  # fmt: skip
    tr.add_argument("--out", help="run folder (default: runs/<preset>_lambda<l>_seed<s>)")
    tr.add_argument("--resume", metavar="RUN", help="continue the run in this folder")
    _add_no_progress(tr)
    tr.set_defaults(func=_train, out_kind="folder")

    ev = sub.add_parser(
        "evaluate",
        help="evaluate a policy (or the autopilot, or the replanner) over many episodes",
        description="Run EPISODES episodes per scenario at once (deterministic policy, episode i "
        "seeded SEED + i) and print success/collision rates with 95% Wilson intervals, tracking "
        "errors, clearance, effort and how episodes ended.",
    )
    ev.add_argument("policy", help="policy folder or file, 'autopilot' (LOS + PID) or "
                    "'replanner' (sonar map + A* + LOS + PID)")  # fmt: skip
    ev.add_argument("--replan", action="store_true",
                    help="fly the policy under the replanner (sonar map + A*): it follows each "
                    "new plan around what the sonar has mapped")  # fmt: skip
    ev.add_argument("--terminal", nargs="?", const="default", default=None,
                    choices=list(TERMINAL_RULES), metavar="RULE",
                    help="the autopilot flies the policy's last 40 m to the goal while the "
                    "sonar shows nothing within 5 m and nothing approaching (time to contact "
                    ">= 10 s; terminal guidance). RULE 'persistent' counts a close return only "
                    "where it shows in two scans in a row (ignores clutter; costs collisions "
                    "among crossing traffic). Default rule: %(const)s")  # fmt: skip
    ev.add_argument("--scenario", nargs="+", default=["advanced"],
                    help="names or TOML files (default: advanced)")  # fmt: skip
    ev.add_argument("--episodes", type=int, default=100,
                    help="episodes per scenario (default: %(default)s)")  # fmt: skip
    _env_options(ev)
    ev.add_argument("--noise", type=float, default=None,
                    help="sensor noise level: 0 exact, 1 realistic, 2 twice as bad "
                    "(default: the policy's environment)")  # fmt: skip
    ev.add_argument("--seed", type=int, default=1000,
                    help="seed of episode 0 (default: %(default)s)")  # fmt: skip
    ev.add_argument("--out", help="write metrics.json/.csv/.md and rollouts here (default: none)")
    ev.add_argument(
        "--save-rollouts",
        type=int,
        default=10,
        help="rollout files per scenario with --out (default: %(default)s)",
    )
    _add_threads(ev)
    _add_no_progress(ev)
    ev.set_defaults(func=_evaluate, out_kind="folder")

    pl = sub.add_parser("plot", help="figures from saved rollout files (.npz)")
    pl.add_argument("rollout", nargs="+", help="rollout .npz files (same scenario for one 3D view)")
    pl.add_argument("--out", default="figures", help="output folder (default: %(default)s)")
    pl.set_defaults(func=_plot, out_kind="folder")

    vw = sub.add_parser(
        "view",
        help="an interactive 3D viewer of saved rollouts (.npz) as one HTML page",
        description="Path, obstacles, every rollout's trajectory and, under a time slider, "
        "each vehicle's pose and sonar rays; rotatable; plotly's JavaScript inlined, so the "
        "page works offline. The rollouts must share one scene (path and obstacles).",
    )
    vw.add_argument("rollout", nargs="+", help="rollout .npz files of one scene")
    vw.add_argument("--out", default="episode.html", help="output .html (default: %(default)s)")
    vw.add_argument("--title", default=None, help="page title (default: the scenario)")
    vw.add_argument("--frames", type=int, default=150,
                    help="slider positions, evenly spaced in time (default: 150)")  # fmt: skip
    vw.add_argument("--ray-stride", type=int, default=1,
                    help="draw every N-th sonar row and column (default: 1, all)")  # fmt: skip
    vw.set_defaults(func=_view, out_kind="file")

    rp = sub.add_parser(
        "reproduce",
        help="the paper's whole evaluation into a Markdown report",
        description="Quantitative table (agents x levels x episodes), pure path following, "
        "qualitative tests and all figures, with the paper's numbers beside ours.",
    )
    rp.add_argument("--agents", default="agents",
                    help="agents folder: <version>/<name>/ with seeds/ below, or the old flat "
                    "<name>/ (default: agents)")  # fmt: skip
    rp.add_argument("--out", default="report", help="output folder (default: %(default)s)")
    rp.add_argument("--episodes", type=int, default=100,
                    help="episodes per agent and level (default: %(default)s)")  # fmt: skip
    rp.add_argument("--seed", type=int, default=1000,
                    help="seed of episode 0 (default: %(default)s)")  # fmt: skip
    rp.add_argument("--heldout", default="scenarios/heldout",
                    help="folder of held-out scenario files, one episode per controller each; "
                    "skipped if absent (default: scenarios/heldout)")  # fmt: skip
    rp.add_argument("--train", action="store_true",
                    help="first retrain every seed from its train_config.toml into "
                    "OUT/retrained/ and evaluate the retrained policies")  # fmt: skip
    rp.add_argument("--train-steps", type=int, default=None, metavar="N",
                    help="with --train: total_steps of each retraining run "
                    "(default: as stored)")  # fmt: skip
    rp.add_argument("--readme", default=None, metavar="FILE",
                    help="also rewrite the results section of FILE (between its results "
                    "markers) from this report, e.g. README.md")  # fmt: skip
    rp.add_argument("--no-viewers", action="store_true",
                    help="leave the interactive 3D viewers out of report.html (and viewers/): "
                    "a page of about 3 MB instead of 15 MB")  # fmt: skip
    _add_threads(rp, text="worker processes the evaluations run in, one numba thread each (the "
                 "results do not depend on it); 0: the CPUs this process may use "
                 "(default: %(default)s)")  # fmt: skip
    _add_no_progress(rp)
    rp.set_defaults(func=_reproduce, out_kind="folder")

    rd = sub.add_parser(
        "render",
        help="animate one episode (3D view with the sonar cone) to a GIF",
        description="Fly one episode deterministically, save its rollout next to OUT and "
        "animate it.",
    )
    rd.add_argument("policy", help="policy folder or file, or 'autopilot'")
    rd.add_argument("--scenario", default="deadend",
                    help="name or TOML file (default: %(default)s)")  # fmt: skip
    _env_options(rd)
    rd.add_argument("--seed", type=int, default=1000,
                    help="seed of the episode (default: %(default)s)")  # fmt: skip
    rd.add_argument("--out", default="episode.gif", help="output .gif (default: %(default)s)")
    rd.add_argument("--every", type=int, default=10,
                    help="simulation steps of 0.1 s per frame, in v0 and v1 alike (v1 holds "
                    "each action 5 steps) (default: %(default)s, one frame a second)")  # fmt: skip
    rd.add_argument("--fps", type=int, default=10,
                    help="frames per second of the GIF (default: %(default)s)")  # fmt: skip
    _add_threads(rd)
    _add_no_progress(rd)
    rd.set_defaults(func=_render, out_kind="file")

    sw = sub.add_parser(
        "sweep",
        help="train lambda_r x seeds on Ray Tune (local or a cluster), evaluate, tabulate",
        description="Each trial is one `auv3d train` run with Ray checkpoints, evaluated at the "
        "end; running the same command again resumes unfinished trials. Needs auv3d[cluster].",
    )
    sw.add_argument("--lambda-r", type=float, nargs="+", default=[0.9, 0.5, 0.1],
                    help="reward trade-offs (default: %(default)s)")  # fmt: skip
    sw.add_argument("--seeds", type=int, nargs="+", default=[0],
                    help="seeds (default: %(default)s)")  # fmt: skip
    sw.add_argument("--preset", default="default", help="training preset (default: %(default)s)")
    sw.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="override a TrainConfig key in every trial")  # fmt: skip
    sw.add_argument("--total-steps", type=int,
                    help="scale every trial's stage budgets (default: the preset's)")  # fmt: skip
    sw.add_argument("--address", help="Ray cluster address (auto or HOST:PORT); none: local Ray")
    sw.add_argument("--cpus-per-trial", type=int, default=2,
                    help="CPUs Ray gives each trial (default: %(default)s)")  # fmt: skip
    _add_threads(sw, None, "numba threads per trial (default: --cpus-per-trial)")
    sw.add_argument("--num-envs", type=int, default=64,
                    help="environments per trial (default: %(default)s)")  # fmt: skip
    sw.add_argument("--episodes", type=int, default=100,
                    help="evaluation episodes per level (default: %(default)s)")  # fmt: skip
    sw.add_argument("--storage", default="sweeps",
                    help="where Ray keeps the experiment (default: %(default)s)")  # fmt: skip
    sw.add_argument("--name", help="experiment name (default: <preset>_sweep)")
    sw.set_defaults(func=_sweep)

    ex = sub.add_parser("export", help="export a policy's deterministic actor to ONNX")
    ex.add_argument("policy", help="policy folder or file")
    ex.add_argument("--onnx", required=True, help="output .onnx file")
    ex.set_defaults(func=_export)

    from auv3d.studies.bench import BATCH_SIZES, BENCH_SCENARIOS

    bench = sub.add_parser(
        "bench",
        help="environment throughput (env-steps/s), single and batched",
        description="Env-steps/s with random actions for the single Gymnasium env and the "
        "batched VecEnv, per scenario, with the numba thread count and the load average "
        "(a busy machine is warned about).",
    )
    bench.add_argument(
        "--scenario",
        nargs="+",
        default=list(BENCH_SCENARIOS),
        help="scenarios (default: %(default)s)",
    )
    bench.add_argument(
        "--num-envs",
        nargs="+",
        type=int,
        default=list(BATCH_SIZES),
        help="batch sizes (default: %(default)s)",
    )
    bench.add_argument("--seconds", type=float, default=2.0,
                       help="time per measurement, <= 3600 (default: %(default)s)")  # fmt: skip
    bench.add_argument("--noise", type=float, default=None, help="also measure the batched env "
                       "with every sensor model on at this level; report the ratio "
                       "(default: exact sensing only)")  # fmt: skip
    bench.add_argument("--version", default="v0", help="task: v0 (the paper's) or v1; figures "
                       "are simulation steps of h either way (default: %(default)s)")  # fmt: skip
    bench.add_argument("--json", help="write the records to this JSON file (default: none)")
    bench.add_argument(
        "--train",
        action="store_true",
        help="measure end-to-end training throughput (PPO updates included)",
    )
    bench.add_argument(
        "--preset",
        nargs="+",
        default=["default", "paper"],
        help="with --train: presets (default: %(default)s)",
    )
    bench.add_argument(
        "--train-steps",
        type=int,
        default=200_000,
        help="with --train: steps per preset (default: %(default)s)",
    )
    _add_threads(bench)
    bench.set_defaults(func=_bench)
    return parser


def _check_outputs(args: argparse.Namespace) -> None:
    """Output paths fail here, before any work, when a file stands where a folder must be, or
    when they would land in a policy folder (every command's outputs, and what it writes
    beside them, stay out of policy folders)."""
    from auv3d.common.files import check_output_path, check_outside_policies

    kind = getattr(args, "out_kind", None)
    if kind and getattr(args, "out", None):
        check_output_path(args.out, folder=kind == "folder")
        check_outside_policies(args.out, folder=kind == "folder")
    for name in ("json", "onnx", "readme"):
        if getattr(args, name, None):
            check_output_path(getattr(args, name))
            check_outside_policies(getattr(args, name))
    if getattr(args, "resume", None):
        check_outside_policies(args.resume, folder=True)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        _check_outputs(args)
        if args.command not in ("train", "sweep") and hasattr(args, "threads"):
            from auv3d.common.threads import set_threads

            set_threads(args.threads)
        return args.func(args)
    except (ValueError, FileNotFoundError, OSError, ImportError) as exc:
        print(f"auv3d {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM during training (exit code 143)
        code = getattr(exc, "exit_code", 130)
        print(f"auv3d {args.command}: {'terminated' if code == 143 else 'interrupted'}",
              file=sys.stderr)  # fmt: skip
        return code


if __name__ == "__main__":
    sys.exit(main())
