"""A hostile run: hundreds of bad inputs against the library and the CLI, each classified.

    NUMBA_NUM_THREADS=1 python experiments/hostile.py [--out DIR] [--only GROUP] [-v]

Groups: scenario files, API misuse, CLI subcommands, tampered policies, training faults and
extreme numbers. Every case is one call; its outcome is one of

* ``ok``: accepted and sane (finite observations and rewards, the values asked for kept), or
  refused with a one-line `ValueError` (or `FileNotFoundError`) / CLI exit 2 with one stderr
  line naming the problem;
* ``traceback``: any other exception, a multi-line error, a warning leaking to the user, or a
  hang (a case gets `CASE_SECONDS`);
* ``silent_wrong``: accepted, but a value was changed without a word, or NaN / inf came out,
  or a result contradicts the input (e.g. an episode through an obstacle);
* ``data_loss``: a file the case did not name was changed or deleted (every case runs beside
  a sentinel policy folder and a user file, hashed before and after);
* ``unbounded_memory``: the process grew by more than `MEMORY_MB` during the case.

The counts per outcome and group are printed and written to OUT/hostile.json with every
case's detail; the exit code is 1 if any case is not ``ok``. Cheap: a few minutes on 2 cores
once numba's cache is warm (episodes of 20-60 steps, one env each).
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import io
import json
import math
import resource
import shutil
import signal
import sys
import tempfile
import time
import warnings
from collections import Counter
from pathlib import Path

import numpy as np
from gymnasium.error import Error as GymError

ROOT = Path(__file__).resolve().parents[1]
AGENT = ROOT / "agents" / "v0" / "lambda0.5"
AGENT_V1 = ROOT / "agents" / "v1" / "lambda0.5"
CASE_SECONDS = 120
MEMORY_MB = 1024
STRAIGHT = "waypoints = [[0, 0, 0], [50, 0, 0], [100, 0, 0]]\n"
SHORT = ["--set", "episode.max_steps=40", "--no-progress"]


class Hang(Exception):
    pass


class SilentWrong(Exception):
    """Raised by a check: the input was accepted but the result is wrong."""


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _tree_hash(folder: Path) -> dict:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}  # fmt: skip


class Runner:
    def __init__(self, work: Path, verbose: bool) -> None:
        self.work = work
        self.verbose = verbose
        self.results: list[dict] = []
        self.sentinel = work / "sentinel"  # never named by any case
        shutil.copytree(AGENT, self.sentinel / "policy", ignore=shutil.ignore_patterns("seeds"))
        (self.sentinel / "notes.txt").write_text("a user's file\n")
        self.policy = work / "P"  # a policy folder that cases name (and must not change)
        shutil.copytree(AGENT, self.policy, ignore=shutil.ignore_patterns("seeds"))
        self.protected = [self.sentinel, self.policy]

    # -- one case ----------------------------------------------------------------------------
    def case(self, group: str, name: str, fn, *, cli: bool = False) -> None:
        before = [_tree_hash(p) for p in self.protected]
        rss0 = _rss_mb()
        err = io.StringIO()
        outcome, detail = "ok", ""
        t0 = time.perf_counter()

        def alarm(signum, frame):
            raise Hang(f"no answer within {CASE_SECONDS} s")

        old = signal.signal(signal.SIGALRM, alarm)
        signal.alarm(CASE_SECONDS)
        try:
            with warnings.catch_warnings(record=True) as caught, contextlib.redirect_stderr(err):
                warnings.simplefilter("always")  # NumPy's own error settings: its defaults
                result = fn()
            leaked = [w for w in caught if not _harmless(w)]
            if cli:
                text = err.getvalue().strip()
                lines = [ln for ln in text.splitlines() if ln and not ln.startswith("note: ")]
                if result == 2 and (len(lines) != 1 or "error:" not in lines[0]):
                    outcome, detail = "traceback", f"exit 2 without one error line: {text!r}"
                elif result not in (0, 1, 2):
                    outcome, detail = "traceback", f"exit code {result}: {text[-300:]!r}"
                else:
                    detail = lines[-1] if lines else f"exit {result}"
            if leaked and outcome == "ok":
                outcome = "traceback"
                detail = f"warning leaked: {leaked[0].category.__name__}: {leaked[0].message}"
        except SilentWrong as exc:
            outcome, detail = "silent_wrong", str(exc)
        except Hang as exc:
            outcome, detail = "traceback", f"hang: {exc}"
        except (ValueError, FileNotFoundError) as exc:
            msg = str(exc)
            if "\n" in msg or not msg:
                outcome, detail = "traceback", f"{type(exc).__name__} not one line: {msg!r}"
            else:
                detail = f"{type(exc).__name__}: {msg}"
        except SystemExit as exc:  # argparse: usage error, exit 2, its own message
            detail = f"argparse exit {exc.code}"
        except GymError as exc:  # Gymnasium's documented errors (seeds, ResetNeeded)
            msg = str(exc)
            if "\n" in msg or not msg:
                outcome, detail = "traceback", f"{type(exc).__name__} not one line: {msg!r}"
            else:
                detail = f"gymnasium {type(exc).__name__}: {msg}"
        except BaseException as exc:  # noqa: BLE001 - the point is to catch everything
            outcome, detail = "traceback", f"{type(exc).__name__}: {exc}"
        finally:
            signal.alarm(0)
            signal.signal(signal.SIGALRM, old)
        lost = [
            f
            for b, p in zip(before, self.protected, strict=True)
            for f, h in b.items()
            if _tree_hash(p).get(f) != h
        ]  # changed or deleted
        if lost and outcome == "ok":
            outcome, detail = "data_loss", f"changed or deleted: {lost[:3]}; " + detail
        grown = _rss_mb() - rss0
        if grown > MEMORY_MB and outcome == "ok":
            outcome, detail = "unbounded_memory", f"grew {grown:.0f} MB: {detail}"
        row = {"group": group, "case": name, "outcome": outcome, "detail": detail[:400],
               "seconds": round(time.perf_counter() - t0, 2)}  # fmt: skip
        self.results.append(row)
        if self.verbose or outcome != "ok":
            print(f"[{outcome:>16}] {group}: {name} -> {detail[:160]}", flush=True)


def _harmless(w) -> bool:
    """Warnings that are not the user's problem: Gymnasium's version notes, library
    deprecations triggered by the harness itself."""
    text = str(w.message)
    return ("is out of date" in text or issubclass(w.category, DeprecationWarning)
            or "TensorFlow" in text)  # fmt: skip


# --------------------------------------------------------------------------------------------
# Checks of an accepted result
# --------------------------------------------------------------------------------------------


def fly(spec, steps: int = 30, config=None, actions=None) -> dict:
    """Reset one env of `spec` and step it; NaN / inf anywhere is a SilentWrong."""
    from auv3d.envs.core import AUVBatch

    core = AUVBatch(1, spec, config=config)
    core.seed_env(0, 0)
    core.reset_env(0)
    last = core.info(0)
    for k in range(steps):
        a = np.zeros((1, 2)) if actions is None else actions(k)
        obs, rew, term, trunc = core.step(a)
        if not (np.isfinite(obs).all() and np.isfinite(rew).all()):
            raise SilentWrong(f"non-finite observation or reward at step {k}")
        last = core.info(0, bool(term[0] or trunc[0]))
        if term[0] or trunc[0]:
            break
    if not math.isfinite(last["min_clearance"]) and core.obstacles.n_spheres[0] + \
            core.obstacles.n_cylinders[0] > 0:  # fmt: skip
        raise SilentWrong(f"min clearance {last['min_clearance']} with obstacles present")
    return last


def scenario_file(run: Runner, text: str, name: str = "s.toml") -> Path:
    f = run.work / "scenarios" / name
    f.parent.mkdir(parents=True, exist_ok=True)
    f.write_text(text)
    return f


def load_and_fly(run: Runner, text: str, expect=None):
    """Load a scenario file; if accepted, check what was asked is what is stored (`expect`)
    and fly it briefly."""
    from auv3d.world.scenarios import load_scenario_file

    f = scenario_file(run, text)
    sc = load_scenario_file(f)
    if expect is not None:
        expect(sc)
    if sc.cylinders.count and not np.allclose(np.linalg.norm(sc.cylinders.axis, axis=1), 1.0):
        raise SilentWrong(f"cylinder axes not unit: {sc.cylinders.axis.tolist()}")
    return fly(f)


# --------------------------------------------------------------------------------------------
# Groups
# --------------------------------------------------------------------------------------------


def scenario_cases(run: Runner) -> None:
    g = "scenario files"
    bad_numbers = ["nan", "inf", "-inf", "1e300", "-1e300", "1e-320", "-1", "0", "1e9", "2e5",
                   '"x"', "true", "[1, 2]"]  # fmt: skip
    # every scalar key of a sphere, a cylinder and the current, every bad number
    tables = {
        "sphere.radius": "[[obstacles]]\ncenter = [50, 20, 0]\nradius = {v}\n",
        "sphere.center.y": "[[obstacles]]\ncenter = [50, {v}, 0]\nradius = 3\n",
        "cylinder.length": "[[obstacles]]\nkind = 'cylinder'\ncenter = [50, 20, 0]\n"
                           "radius = 1\nlength = {v}\n",
        "cylinder.axis.y": "[[obstacles]]\nkind = 'cylinder'\ncenter = [50, 20, 0]\n"
                           "radius = 1\nlength = 4\naxis = [0, {v}, {v}]\n",
        "current.speed": "[current]\nspeed = {v}\n",
        "current.vmax": "[current]\nvmin = 0.5\nvmax = {v}\n",
        "current.speed0": "[current]\nvmin = 0.5\nvmax = 1\nspeed0 = {v}\n",
        "current.mu": "[current]\nvmin = 0.5\nvmax = 1\nmu = {v}\n",
        "current.sigma": "[current]\nvmin = 0.5\nvmax = 1\nsigma = {v}\n",
        "current.alpha_deg": "[current]\nspeed = 0.5\nalpha_deg = {v}\n",
        "start.position.y": "[start]\nposition = [0, {v}, 0]\n",
        "start.attitude.psi": "[start]\nattitude_deg = [0, 0, {v}]\n",
        "start.velocity.u": "[start]\nvelocity = [{v}, 0, 0, 0, 0, 0]\n",
        "start.velocity.r": "[start]\nvelocity = [0, 0, 0, 0, 0, {v}]\n",
    }  # fmt: skip
    for key, template in tables.items():
        for v in bad_numbers:
            text = STRAIGHT + template.format(v=v)

            def expect(sc, key=key, v=v):
                if key.startswith("current") and v not in ('"x"', "true", "[1, 2]"):
                    V = sc.current[0]
                    if key == "current.speed0" and not math.isclose(V, float(v)):
                        raise SilentWrong(f"speed0 {v} stored as {V}")
                    if key == "current.speed" and not math.isclose(V, float(v)):
                        raise SilentWrong(f"speed {v} stored as {V}")

            run.case(g, f"{key} = {v}", lambda t=text, e=expect: load_and_fly(run, t, e))
    # waypoints
    for wp in [
        "[[0,0,0],[1e300,0,0],[2e300,0,0]]",
        "[[0,0,0],[0,0,0],[1,0,0]]",
        "[[0,0,0]]",
        "[[0,0,0],[50,0,0]]",
        "[[0,0,0],[50,nan,0],[100,0,0]]",
        "[]",
        "[[0,0],[1,1]]",
        "[[0,0,0],[1e-9,0,0],[2e-9,0,0]]",
        "[[0,0,0],[2e5,0,0],[3e5,0,0]]",
        '"abc"',
        "[[0,0,0],[50,0,0],[0.2,0.2,0]]",
        "[[0,0,0],[50,0,0],[50,0,1e-7]]",
    ]:
        run.case(g, f"waypoints = {wp}", lambda wp=wp: load_and_fly(run, f"waypoints = {wp}\n"))
    # goals and starts in obstacles, the fast current through a sphere
    for text, label in [
        ("[[obstacles]]\ncenter = [100, 0, 0]\nradius = 5\n", "sphere at the goal"),
        ("[[obstacles]]\nkind = 'cylinder'\ncenter = [100, 0, 0]\nradius = 5\nlength = 10\n",
         "cylinder at the goal"),
        ("[[obstacles]]\ncenter = [100, 5.5, 0]\nradius = 5\n", "goal 0.5 m from a sphere"),
        ("[[obstacles]]\ncenter = [0, 0, 0]\nradius = 5\n", "start inside a sphere"),
        ("[[obstacles]]\ncenter = [1e300, 2e300, 0]\nradius = 1e300\n", "huge sphere"),
        ("[[obstacles]]\ncenter = [50, 2e300, 0]\nradius = 1e300\n", "the issue's 1e300 sphere"),
        ("[start]\nposition = [0, 1000, 0]\n", "start far from the path"),
        ("[start]\nvelocity = [2, 2, 2, 0, 0, 0]\n", "start at 3.5 m/s"),
        ("[start]\nvelocity = [1e6, 0, 0, 0, 0, 1e6]\n", "start at 1e6 m/s"),
        ("[current]\nvmin = 1\nvmax = 0.5\n", "vmin > vmax"),
        ("[current]\nspeed = 1\nvmin = 0.5\nvmax = 1\n", "speed with vmin"),
        ("[current]\n", "empty current"),
        ("[[obstacles]]\nkind = 'cone'\ncenter = [1, 2, 3]\nradius = 1\n", "unknown kind"),
        ("[[obstacles]]\ncenter = [1, 2, 3]\n", "missing radius"),
        ("bogus = 1\n", "unknown top-level key"),
        ('name = ""\n', "empty name"),
        ('name = "../../escape"\n', "a name with path separators"),
        ("obstacles = 3\n", "obstacles not a list"),
        ("[[obstacles]]\ncenter = [1, 2, 3]\nradius = 1\nlength = 2\n", "sphere with length"),
        ("[[obstacles]]\nkind = 'cylinder'\ncenter = [50, 20, 0]\nradius = 1\nlength = 4\n"
         "axis = [0, 0, 0]\n", "zero axis"),
    ]:  # fmt: skip
        run.case(g, label, lambda t=text: load_and_fly(run, STRAIGHT + t))

    def through_sphere():
        """Case 6 at the largest accepted speeds: the sphere must be hit, not crossed."""
        text = (STRAIGHT + "[start]\nvelocity = [3, 0, 0, 0, 0, 0]\n[current]\nspeed = 3\n"
                "[[obstacles]]\ncenter = [30, 0, 0]\nradius = 0.05\n")  # fmt: skip
        info = fly(scenario_file(run, text), steps=200)
        if not info["collision"]:
            raise SilentWrong(f"passed a sphere on the path: clearance {info['min_clearance']}")

    run.case(g, "fastest accepted speeds into a thin sphere", through_sphere)
    for raw, label in [(bytes(range(256)), "binary file"), (b"waypoints = [[", "broken TOML"),
                       (("\ufeff" + STRAIGHT).encode(), "BOM")]:  # fmt: skip

        def binary(raw=raw):
            f = run.work / "scenarios" / "bin.toml"
            f.write_bytes(raw)
            return fly(f)

        run.case(g, label, binary)
    for spec, label in [(run.work, "a folder"), (run.work / "nope.toml", "missing file"),
                        ("nowhere", "unknown name"), ("", "empty name"),
                        (run.policy / "policy.json", "a policy file as scenario")]:  # fmt: skip
        run.case(g, f"scenario spec: {label}", lambda s=spec: fly(s))


def api_cases(run: Runner) -> None:
    import auv3d
    from auv3d.analysis.evaluate import AutopilotPolicy
    from auv3d.envs.gym_env import PathColav3dEnv

    g = "API misuse"
    for n in [True, False, 0, -1, 2.5, "4", None, 2**40, 10**9, np.int64(2), [2], 1 << 18]:
        run.case(g, f"make_vec({n!r})", lambda n=n: auv3d.make_vec(n).reset())
    for kw in (
        [{"lambda_r": v} for v in (-0.1, 1.5, math.nan, math.inf, "0.5", True, None)]
        + [{"version": v} for v in ("v2", "", None, 0)]
        + [{"noise": v} for v in (-1, math.nan, math.inf, 1e300, 1e9, 11, "1", True, 10)]
        + [
            {"config": v}
            for v in (
                {"bogus": 1},
                {"h": 0},
                {"h": 1e300},
                {"h": math.nan},
                "nope.toml",
                {"episode": {"max_steps": 0}},
                {"episode": {"max_steps": 2**70}},
                {"sonar": {"range_m": -1}},
                3,
                [1],
                {"version": "v1"},
            )
        ]
        + [{"scenario": v} for v in (3, None, "", "../etc/passwd", "deadend", Path("x.toml"))]
    ):

        def make(kw=kw):
            env = auv3d.make(**kw)
            obs, _ = env.reset(seed=0)
            for _ in range(5):
                obs, r, *_ = env.step(env.action_space.sample())
                if not (np.isfinite(obs).all() and math.isfinite(r)):
                    raise SilentWrong("non-finite step")

        run.case(g, f"make(**{kw!r})", make)
    actions = [
        np.array([1 + 1j, 0]),
        np.array(["1", "0"]),
        np.array([True, False]),
        np.array([0.1, None]),
        np.array([math.nan, 0]),
        np.array([math.inf, 0]),
        np.zeros(3),
        np.zeros((1, 2)),
        np.zeros(0),
        1.0,
        None,
        "x",
        [1e300, -1e300],
        np.array([2**70, 0], dtype=object),
        [0.5, 0.5],
        np.float16([0.5, 0.5]),
    ]
    for a in actions:

        def step(a=a):
            env = PathColav3dEnv("beginner")
            env.reset(seed=0)
            obs, r, *_ = env.step(a)
            if not (np.isfinite(obs).all() and math.isfinite(r)):
                raise SilentWrong("non-finite step")

        run.case(g, f"step({a!r})", step)

        def vstep(a=a):
            vec = auv3d.make_vec(2, "beginner", seed=0)
            vec.reset()
            b = np.asarray(a, dtype=object if isinstance(a, np.ndarray) and a.dtype == object
                           else None)  # fmt: skip
            vec.step(np.stack([b, b]) if b.ndim else b)

        run.case(g, f"vec.step({a!r} x2)", vstep)
    for seed in [-1, 1.5, "7", 2**70, True, np.uint64(3), None]:
        run.case(g, f"make_vec seed {seed!r}", lambda s=seed: auv3d.make_vec(2, seed=s).reset())
        run.case(g, f"env.reset(seed={seed!r})", lambda s=seed: PathColav3dEnv().reset(seed=s))
    run.case(g, "step before reset", lambda: PathColav3dEnv().step(np.zeros(2)))
    run.case(g, "reset(options={'x': 1})", lambda: PathColav3dEnv().reset(options={"x": 1}))
    run.case(g, "render before reset",
             lambda: PathColav3dEnv(render_mode="rgb_array").render())  # fmt: skip
    run.case(g, "render_mode bogus", lambda: PathColav3dEnv(render_mode="human"))
    pol = auv3d.load_policy(AGENT)
    run.case(g, "autopilot predict(complex)",
             lambda: AutopilotPolicy().predict(np.zeros(14, dtype=complex)))  # fmt: skip
    for obs in [
        np.zeros(77),
        np.zeros((2, 2, 78)),
        np.full(78, math.nan),
        "x",
        np.full(78, 1e300),
        np.zeros(78, dtype=complex),
        np.zeros((0, 78)),
    ]:

        def predict(o=obs):
            a, _ = pol.predict(o)
            if not np.isfinite(a).all() or np.abs(a).max(initial=0) > 1:
                raise SilentWrong(f"actions {a}")

        run.case(g, f"predict({np.asarray(obs).shape})", predict)
    for lam in [-1, 2, math.nan]:
        run.case(g, f"predict(lambda_r={lam})",
                 lambda lam=lam: pol.predict(np.zeros(78), lambda_r=lam))  # fmt: skip
    from auv3d import QPMIPath
    from auv3d.world.obstacles import check_cylinders, check_spheres

    for wp in [[[0, 0, 0]] * 3, [[0, 0, 0], [1, 0, 0]], [[0, 0, 0], [1e300, 0, 0], [2e300, 0, 0]],
               [[0, 0, 0], [1, 0, 0], [2, 0, math.nan]], "abc", [[0, 0, 0], [1, 1], [2, 2, 2]],
               np.zeros((10**5 + 1, 3)) + np.arange(10**5 + 1)[:, None]]:  # fmt: skip
        run.case(g, f"QPMIPath({str(wp)[:40]})", lambda wp=wp: QPMIPath(wp).closest([1, 1, 1]))
    for c, r in [([[0, 0, 0]], [-1]), ([[0, 0, 1e300]], [1]), ([[0, 0, 0]], [1e300]),
                 ([[0, 0]], [1]), ([[0, 0, math.nan]], [1])]:  # fmt: skip
        run.case(g, f"check_spheres({c}, {r})", lambda c=c, r=r: check_spheres(c, r))

    def huge_axis():
        cyl = check_cylinders([[0, 0, 0]], [[0, 1e300, 1e300]], [1.0], [2.0])
        if not np.allclose(np.linalg.norm(cyl.axis, axis=1), 1.0):
            raise SilentWrong(f"axis {cyl.axis.tolist()}")

    run.case(g, "check_cylinders huge axis", huge_axis)
    run.case(g, "check_cylinders zero axis",
             lambda: check_cylinders([[0, 0, 0]], [[0, 0, 0]], [1.0], [2.0]))  # fmt: skip
    from auv3d.analysis.evaluate import evaluate

    short = auv3d.EnvConfig().replace(episode={"max_steps": 20})
    for kw in [{"episodes": 0}, {"episodes": True}, {"episodes": 10**9}, {"episodes": 2.0},
               {"record": -1}, {"record": "3"}, {"record": 5000, "episodes": 5000},
               {"seed": -1}, {"noise": 1e300}, {"episodes": 3, "seed": 2**62}]:  # fmt: skip
        args = {"episodes": 2, **kw}
        run.case(g, f"evaluate({kw})", lambda a=args: evaluate(AutopilotPolicy(), "beginner",
                                                               config=short, **a))  # fmt: skip
    from auv3d.analysis.rollout import Rollout

    junk = run.work / "junk.npz"
    junk.write_bytes(b"PK\x03\x04" + bytes(100))
    run.case(g, "Rollout.load(junk)", lambda: Rollout.load(junk))
    run.case(g, "Rollout.load(missing)", lambda: Rollout.load(run.work / "none.npz"))
    run.case(g, "load_policy(a folder of junk)", lambda: auv3d.load_policy(run.work / "scenarios"))


def cli_cases(run: Runner) -> None:
    from auv3d.cli import main

    g = "CLI subcommands"
    P, w = str(run.policy), run.work
    ro_dir = w / "ev_ok"
    cases = [
        ["--version"],
        ["evaluate", "autopilot", "--scenario", "test_path", "--episodes", "2", *SHORT],
        ["evaluate", "autopilot", "--scenario", "test_path", "--episodes", "2", "--out",
         str(ro_dir), *SHORT],
        ["evaluate", "autopilot", "--scenario", "horizontal", "--episodes", "1", "--out",
         str(ro_dir), *SHORT],
        ["evaluate", P, "--scenario", "test_path", "--episodes", "1", *SHORT],
        ["evaluate", "autopilot", "--episodes", "1000000000"],
        ["evaluate", "autopilot", "--episodes", "0"],
        ["evaluate", "autopilot", "--episodes", "-5"],
        ["evaluate", "autopilot", "--episodes", "1e3"],
        ["evaluate", "autopilot", "--save-rollouts", "100000", "--out", str(w / "e2")],
        ["evaluate", "autopilot", "--save-rollouts", "-1"],
        ["evaluate", "autopilot", "--seed", "-1"],
        ["evaluate", "autopilot", "--seed", str(2**70), "--episodes", "1", *SHORT],
        ["evaluate", "autopilot", "--noise", "1e300"],
        ["evaluate", "autopilot", "--noise", "1e9"],
        ["evaluate", "autopilot", "--noise", "nan"],
        ["evaluate", "autopilot", "--noise", "-1"],
        ["evaluate", "autopilot", "--scenario", "test_path", "test_path"],
        ["evaluate", "autopilot", "--scenario", str(w)],
        ["evaluate", "autopilot", "--scenario", "nowhere"],
        ["evaluate", "autopilot", "--out", P],
        ["evaluate", "autopilot", "--out", P + "/sub"],
        ["evaluate", P + "/policy.json", "--scenario", "test_path", "--episodes", "1", *SHORT],
        ["evaluate", str(w / "missing_policy")],
        ["evaluate", "autopilot", "--set", "bogus=1"],
        ["evaluate", "autopilot", "--set", "h=1e300"],
        ["evaluate", "autopilot", "--set", "episode.safety_radius=0.1"],
        ["evaluate", "autopilot", "--set", "current.V_max=100"],
        ["evaluate", "autopilot", "--set", "noequals"],
        ["evaluate", "autopilot", "--config", str(w / "nope.toml")],
        ["evaluate", P, "--set", "sonar.pool=1", "--episodes", "1"],
        ["render", P, "--scenario", "test_path", "--out", P + "/policy.gif", "--every", "50"],
        ["render", P, "--scenario", "test_path", "--out", P + "/x.gif"],
        ["render", "autopilot", "--scenario", "test_path", "--out", str(w / "a.gif"),
         "--every", "400", *SHORT],
        ["render", "autopilot", "--scenario", "test_path", "--out", str(w / "a.gif"),
         "--every", "400", *SHORT],  # again: its own rollout is replaced
        ["render", "autopilot", "--out", str(w / "sentinel_like.gif")],  # beside a user file
        ["render", "autopilot", "--out", str(w / "x.mp4")],
        ["render", "autopilot", "--every", "0"],
        ["render", "autopilot", "--fps", "1000000000"],
        ["render", "autopilot", "--fps", "-1"],
        ["plot", str(w / "junk.npz"), "--out", str(w / "fig")],
        ["plot", str(w / "none.npz"), "--out", str(w / "fig")],
        ["plot", str(ro_dir / "rollouts" / "horizontal_000.npz"), "--out", str(w / "fig")],
        ["plot", str(ro_dir / "rollouts" / "horizontal_000.npz"), "--out", P],
        ["train", "--preset", "smoke", "--total-steps", "0", "--out", str(w / "t0")],
        ["train", "--preset", "smoke", "--total-steps", "-5", "--out", str(w / "t1")],
        ["train", "--preset", "nope", "--out", str(w / "t2")],
        ["train", "--preset", "smoke", "--lambda-r", "2", "--out", str(w / "t3")],
        ["train", "--preset", "smoke", "--set", "num_envs=1000000000", "--out", str(w / "t4")],
        ["train", "--preset", "smoke", "--set", "num_envs=0", "--out", str(w / "t5")],
        ["train", "--preset", "smoke", "--set", "ppo.learning_rate=nan", "--out", str(w / "t6")],
        ["train", "--preset", "smoke", "--out", P],
        ["train", "--preset", "smoke", "--out", str(run.sentinel)],
        ["train", "--resume", str(w / "norun")],
        ["train", "--resume", P],
        ["bench", "--num-envs", "1000000000"],
        ["bench", "--num-envs", "0"],
        ["bench", "--seconds", "1e300"],
        ["bench", "--seconds", "nan"],
        ["bench", "--json", P + "/policy.json"],
        ["bench", "--train", "--train-steps", "0"],
        ["reproduce", "--episodes", "1000000000"],
        ["reproduce", "--episodes", "0"],
        ["reproduce", "--out", P],
        ["reproduce", "--train-steps", "5"],
        ["reproduce", "--agents", str(w / "noagents"), "--out", str(w / "rep")],
        ["export", P, "--onnx", P + "/policy.onnx"],
        ["export", P, "--onnx", str(w / "x.bin")],
        ["export", str(w / "nope"), "--onnx", str(w / "x.onnx")],
        ["sweep", "--num-envs", "1000000000"],
        ["sweep", "--total-steps", "0"],
        ["sweep", "--episodes", "0"],
        ["demo", "--out", P],
        ["demo", "--out", str(run.sentinel / "notes.txt")],
        ["nonsense"],
        [],
    ]  # fmt: skip
    (w / "sentinel_like.npz").write_bytes(b"a user's data")
    run.protected.append(w / "sentinel_like_dir")
    (w / "sentinel_like_dir").mkdir()
    shutil.copy(w / "sentinel_like.npz", w / "sentinel_like_dir" / "sentinel_like.npz")
    for args in cases:

        def go(args=args):
            rc = main(list(args))
            if args[:2] == ["render", "autopilot"] and "sentinel_like.gif" in " ".join(args):
                if (w / "sentinel_like.npz").read_bytes() != b"a user's data":
                    raise SilentWrong("render overwrote a file beside its GIF")
            return rc

        run.case(g, " ".join(args)[:120], go, cli=True)

    def stale():
        names = sorted(p.name for p in (ro_dir / "rollouts").iterdir())
        if names != ["horizontal_000.npz"]:
            raise SilentWrong(f"rollouts/ holds {names} beside metrics of horizontal only")

    run.case(g, "evaluate --out replaces an earlier evaluation's rollouts", stale)


def tamper_cases(run: Runner) -> None:
    from auv3d.policies.policy import load_policy, policy_digest

    g = "tampered policies"
    obs = np.zeros(78, dtype=np.float32)
    reference = load_policy(AGENT).predict(obs)[0]
    base = json.loads((AGENT / "policy.json").read_text())
    changes = []
    for key in base:
        if key == "policy_sha256":
            continue
        for bad in (None, "x", -1, 1e300, [], {}, [1.0, 1.0], math.nan):
            changes.append((key, bad))
    changes += [("action_low", [1.0, 1.0]), ("action_high", [-1.0, -1.0]),
                ("env_id", "CartPole-v1"), ("env_id", "auv3d/PathColav3d-v1"),
                ("obs_normalization", {"clip": 1e300, "epsilon": 1e-8}),
                ("obs_normalization", {"clip": 10.0, "epsilon": math.nan}),
                ("training", {"total_steps": -1}), ("spec", "other")]  # fmt: skip
    cosmetic = {"training", "spec", "algorithm"}
    for key, bad in changes:

        def tamper(key=key, bad=bad):
            p = run.work / "tampered"
            if p.exists():
                shutil.rmtree(p)
            shutil.copytree(AGENT, p, ignore=shutil.ignore_patterns("seeds"))
            meta = json.loads((p / "policy.json").read_text())
            meta[key] = bad
            meta["policy_sha256"] = policy_digest(p / "policy.npz", meta)  # resealed
            (p / "policy.json").write_text(json.dumps(meta))
            pol = load_policy(p)
            a = pol.predict(obs)[0]
            if not np.isfinite(a).all():
                raise SilentWrong(f"{key} = {bad!r} loaded and predicts {a}")
            if key not in cosmetic and not np.array_equal(a, reference):
                raise SilentWrong(f"{key} = {bad!r} loaded and changed the actions")
            if pol.meta.get("env_id") != (pol.env_config.env_id if pol.env_config else
                                          "auv3d/PathColav3d-v0"):  # fmt: skip
                raise SilentWrong(f"{key} = {bad!r}: env_id {pol.meta.get('env_id')!r} loaded")

        run.case(g, f"{key} = {str(bad)[:40]}", tamper)
    for arr, fill in [("W0", math.nan), ("W1", 1e30), ("b0", math.inf), ("log_std", 1e30),
                      ("W0", 1e38)]:  # fmt: skip

        def weights(arr=arr, fill=fill):
            import hashlib as h

            p = run.work / "tampered_w"
            if p.exists():
                shutil.rmtree(p)
            shutil.copytree(AGENT, p, ignore=shutil.ignore_patterns("seeds"))
            with np.load(p / "policy.npz") as f:
                data = {k: f[k].copy() for k in f.files}
            data[arr][...] = fill
            np.savez(p / "policy.npz", **data)
            meta = json.loads((p / "policy.json").read_text())
            meta["weights_sha256"] = h.sha256((p / "policy.npz").read_bytes()).hexdigest()
            meta["policy_sha256"] = policy_digest(p / "policy.npz", meta)
            (p / "policy.json").write_text(json.dumps(meta))
            a = load_policy(p).predict(np.full(78, 0.5, dtype=np.float32),
                                       deterministic=arr != "log_std")[0]  # fmt: skip
            if not np.isfinite(a).all():
                raise SilentWrong(f"{arr} = {fill} loaded and predicts {a}")

        run.case(g, f"{arr} filled with {fill}", weights)


def training_cases(run: Runner) -> None:
    """Run folders in bad states; refused before any training (no PPO is built)."""
    import dataclasses

    from auv3d.common.config import dump_toml
    from auv3d.training.train import resolve_config, train

    g = "training faults"
    cfg = resolve_config("smoke")

    def folder(state=None, episodes: int = 0, ckpt: bool = False, extra=None) -> Path:
        out = run.work / "runs" / f"r{len(run.results)}"
        (out / "checkpoints").mkdir(parents=True)
        (out / "config.toml").write_text(dump_toml(dataclasses.asdict(cfg)))
        if state is not None:
            (out / "state.json").write_text(state if isinstance(state, str) else json.dumps(state))
        if episodes:
            rows = ["stage,timesteps,success"] + [f"1,{100 * i},False" for i in range(episodes)]
            (out / "episodes.csv").write_text("\n".join(rows) + "\n")
        if ckpt:
            (out / "checkpoints" / "last.zip").write_bytes(b"not a zip")
        for name, text in (extra or {}).items():
            (out / name).write_text(text)
        return out

    def resume(out: Path, expect_unchanged: bool = True):
        before = _tree_hash(out)
        try:
            train(cfg, out, resume=True, echo=lambda *_: None, progress=False)
        finally:
            after = {k: v for k, v in _tree_hash(out).items() if k != ".lock"}
            if expect_unchanged and after != {k: v for k, v in before.items() if k != ".lock"}:
                raise SilentWrong(f"{out.name}: the refused resume changed the run folder")

    st = {"stage": 1, "stage_start": 0, "num_timesteps": 15872, "finished": False,
          "stages": [], "stage_numbers_from": 1}  # fmt: skip
    for label, kw in [
        ("checkpoints deleted, 80 episodes logged", {"state": st, "episodes": 80}),
        ("checkpoints deleted, steps in state only", {"state": st}),
        ("checkpoints deleted, episodes only", {"state": {**st, "num_timesteps": 0},
                                                "episodes": 5}),
        ("corrupt state.json", {"state": "{not json"}),
        ("state.json a list", {"state": "[1, 2]"}),
        ("stage 99", {"state": {**st, "stage": 99}}),
        ("negative stage_start", {"state": {**st, "stage_start": -4}}),
        ("corrupt checkpoint", {"state": st, "episodes": 3, "ckpt": True}),
    ]:  # fmt: skip
        run.case(g, f"resume: {label}", lambda kw=kw: resume(folder(**kw)))
    run.case(g, "new run into a non-run folder",
             lambda: train(cfg, folder(extra={"thesis.tex": "x"}), echo=lambda *_: None,
                           progress=False))  # fmt: skip
    for ov in [
        "total_steps=-1",
        "num_envs=1000000000",
        "num_envs=0",
        "ppo.n_steps=0",
        "curriculum.stages=['nowhere']",
        "env.h=0.5",
        "seed=-1",
        "threads=-1",
        "env.episode.safety_radius=0.01",
        "env.current.V_max=100",
        "init_policy='/nope'",
    ]:
        run.case(g, f"resolve_config --set {ov}",
                 lambda ov=ov: resolve_config("smoke", None, [ov]))  # fmt: skip


def extreme_cases(run: Runner) -> None:
    """Every numeric leaf of EnvConfig set to extreme values: refused or sane."""
    import dataclasses

    from auv3d.envs.config import EnvConfig, default_env_config

    g = "extreme numbers"

    def leaves(d, prefix=""):
        for k, v in d.items():
            if isinstance(v, dict):
                yield from leaves(v, f"{prefix}{k}.")
            elif isinstance(v, (int, float)) and not isinstance(v, bool):
                yield f"{prefix}{k}", v

    base = dataclasses.asdict(EnvConfig())
    keys = [k for k, _ in leaves(base)]
    values = [1e300, -1e300, 0, 1e-300]
    for key, value in [(k, v) for k in keys for v in values]:

        def extreme(key=key, value=value):
            parts = key.split(".")
            change: dict = {}
            node = change
            for p in parts[:-1]:
                node = node.setdefault(p, {})
            orig = base
            for p in parts:
                orig = orig[p]
            node[parts[-1]] = int(value) if isinstance(orig, int) and abs(value) < 2**63 \
                else value  # fmt: skip
            cfg = default_env_config("v0").replace(**change)
            fly("intermediate", steps=30, config=cfg,
                actions=lambda step: np.full((1, 2), 0.3 * (-1) ** step))  # fmt: skip

        run.case(g, f"{key} = {value:g}", extreme)


GROUPS = {
    "scenario": scenario_cases,
    "api": api_cases,
    "cli": cli_cases,
    "tamper": tamper_cases,
    "training": training_cases,
    "extreme": extreme_cases,
}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default=None, help="write hostile.json here (default: none)")
    parser.add_argument("--only", choices=list(GROUPS), action="append",
                        help="run only this group (repeatable)")  # fmt: skip
    parser.add_argument("-v", "--verbose", action="store_true", help="print every case")
    args = parser.parse_args()
    out = Path(args.out).resolve() if args.out else None
    with tempfile.TemporaryDirectory(prefix="auv3d-hostile-") as tmp:
        work = Path(tmp)
        import os

        os.chdir(work)  # relative default outputs (results/, report/, ...) land here
        run = Runner(work, args.verbose)
        for name in args.only or list(GROUPS):
            t0 = time.perf_counter()
            GROUPS[name](run)
            print(f"-- {name}: {sum(r['group'] == run.results[-1]['group'] for r in run.results)}"
                  f" cases, {time.perf_counter() - t0:.0f} s", flush=True)  # fmt: skip
        counts = Counter(r["outcome"] for r in run.results)
        by_group = {}
        for r in run.results:
            by_group.setdefault(r["group"], Counter())[r["outcome"]] += 1
    print(f"\n{len(run.results)} cases")
    for grp, c in by_group.items():
        print(f"  {grp:<18} {sum(c.values()):>4}  " + ", ".join(f"{k} {v}" for k, v in
                                                             sorted(c.items())))  # fmt: skip
    for outcome in ("traceback", "silent_wrong", "data_loss", "unbounded_memory"):
        print(f"{outcome}: {counts.get(outcome, 0)}")
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        (out / "hostile.json").write_text(json.dumps(
            {"cases": len(run.results), "counts": dict(counts),
             "by_group": {k: dict(v) for k, v in by_group.items()}, "results": run.results},
            indent=1) + "\n")  # fmt: skip
    return 0 if set(counts) <= {"ok"} else 1


if __name__ == "__main__":
    sys.exit(main())
