"""Copy the trained seeds of one experiment into agents/, choosing the shipped seed on the
validation episodes (seeds 5000 + i; never on the evaluation seeds 1000 + i).

    python experiments/ship.py --name lrlin --version v0 [--lambdas 0.9 0.5 0.1]
        [--label lambda{L}] [--log experiments/log.jsonl] [--root .] [--agents agents]

For each lambda_r: every seed's policy goes to agents/<version>/<label>/seeds/seed<k>/ (with
its run's config.toml as train_config.toml, which `auv3d reproduce --train` retrains from);
the seed with the highest mean validation success over the four levels (ties: lower
collision rate, then lower tracking error) is copied to agents/<version>/<label>/ as the
shipped agent; agents/<version>/<label>/selection.json records the choice and every seed's
validation numbers. A seed fine-tuned from runs that are not shipped brings them along:
each ancestor's policy and config go to agents/<version>/<label>/parents/<run>/seed<k>/, and
every init_policy points at its copy (`ship_lineage`), so that each step retrains from the
repository.
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
from pathlib import Path

from summarize import LEVELS, load


def _init_policy(config: Path) -> str:
    m = re.search(r'^init_policy = "(.*)"$', config.read_text(), flags=re.M)
    return m.group(1) if m else ""


def ship_lineage(seed_dir: Path, parents: Path, repo: Path) -> None:
    """Make a fine-tuned seed retrainable from the repository alone: follow its
    train_config.toml's init_policy back through the runs it started from (each a run
    folder's policy/, beside that run's config.toml), copying each ancestor's policy and
    config to parents/<run name>/seed<k>/ and pointing every init_policy at the copy, until
    one lies in the repository (a shipped agent: the path is made relative to it)."""
    config = seed_dir / "train_config.toml"
    while src := _init_policy(config):
        path = (Path(src) if Path(src).is_absolute() else repo / src).resolve()
        if (path / "train_config.toml").is_file():  # a shipped agent: kept, repo-relative
            if not path.is_relative_to(repo):
                raise SystemExit(f"{config}: init_policy {src} is an agent outside {repo}")
            config.write_text(config.read_text().replace(src, str(path.relative_to(repo))))
            return
        run = path.parent  # RUN/policy -> RUN (experiments/run.py's layout)
        if not (run / "config.toml").is_file():
            raise SystemExit(f"{config}: init_policy {src} is neither a shipped agent nor a "
                             f"run's policy/ (no {run / 'config.toml'})")  # fmt: skip
        copy = parents / run.parent.name / f"seed{run.name.rsplit('seed', 1)[1]}"
        copy.mkdir(parents=True, exist_ok=True)
        for f in ("policy.json", "policy.npz"):
            shutil.copy2(path / f, copy / f)
        shutil.copy2(run / "config.toml", copy / "train_config.toml")
        config.write_text(config.read_text().replace(src, str(copy.relative_to(repo))))
        config = copy / "train_config.toml"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--name", required=True)
    ap.add_argument(
        "--version",
        required=True,
        choices=("v0", "v1", "robust", "traffic", "seabed"),
        help="the agents/ folder: the task version, robust (v1 on noisy sensing), traffic "
        "(v1 fine-tuned among moving obstacles) or seabed (and over terrain, with seabed "
        "removal)",
    )
    ap.add_argument("--levels", nargs="+", default=list(LEVELS),
                    help="validation levels the shipped seed is chosen on (default: the four)")
    ap.add_argument("--lambdas", type=float, nargs="+", default=[0.9, 0.5, 0.1])
    ap.add_argument("--label", default="lambda{L}")
    ap.add_argument("--log", default=str(Path(__file__).parent / "log.jsonl"))
    ap.add_argument("--root", default=".", help="folder the logged run_dir paths start from")
    ap.add_argument("--agents", default="agents")
    a = ap.parse_args()
    rows = [r for r in load(a.log) if r["name"] == a.name]
    for lam in a.lambdas:
        runs = sorted((r for r in rows if r["lambda_r"] == lam), key=lambda r: r["seed"])
        if not runs:
            raise SystemExit(f"no runs of {a.name} with lambda_r {lam} in {a.log}")
        dest = Path(a.agents) / a.version / a.label.format(L=f"{lam:g}")
        if dest.exists():
            shutil.rmtree(dest)
        for r in runs:
            run = Path(a.root) / r["run_dir"]
            seed_dir = dest / "seeds" / f"seed{r['seed']}"
            seed_dir.mkdir(parents=True)
            for f in ("policy.json", "policy.npz"):
                shutil.copy2(run / "policy" / f, seed_dir / f)
            shutil.copy2(run / "config.toml", seed_dir / "train_config.toml")
            ship_lineage(seed_dir, (dest / "parents").resolve(), Path.cwd().resolve())
        for r in runs:  # the means over the levels chosen on
            v = [r["validation"][s] for s in a.levels]
            r["mean_success"] = sum(x["success_rate"] for x in v) / len(v)
            r["mean_collision"] = sum(x["collision_rate"] for x in v) / len(v)
            r["mean_error_m"] = sum(x["mean_tracking_error_m"] for x in v) / len(v)
        # compared at 1e-9: means of the same episode counts over the levels are ties, not the
        # last bit of a float sum (0.97 and 0.9700000000000001 were one seed's and another's)
        best = max(runs, key=lambda r: (round(r["mean_success"], 9),
                                        -round(r["mean_collision"], 9),
                                        -r["mean_error_m"]))  # fmt: skip
        for f in ("policy.json", "policy.npz", "train_config.toml"):
            shutil.copy2(dest / "seeds" / f"seed{best['seed']}" / f, dest / f)
        selection = {
            "experiment": a.name,
            "lambda_r": lam,
            "shipped_seed": best["seed"],
            "rule": f"highest mean validation success (levels {', '.join(a.levels)}, 100 "
            "episodes each, seeds 5000 + i); ties: lower collision, lower error",
            "seeds": {
                str(r["seed"]): {
                    "mean_success": r["mean_success"],
                    "mean_collision": r["mean_collision"],
                    "mean_error_m": r["mean_error_m"],
                    "command": r["command"],
                    "train_wall_s": r["train_wall_s"],
                }
                for r in runs
            },
        }
        (dest / "selection.json").write_text(json.dumps(selection, indent=2) + "\n")
        print(f"{dest}: seeds {[r['seed'] for r in runs]}, shipped seed {best['seed']} "
              f"(validation success {best['mean_success']:.2f})")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
