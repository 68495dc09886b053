"""The study's fixed sets (levels, tests, lambda_r values, noise levels) and the paper's
published numbers, which every table and figure stands beside."""

from __future__ import annotations

__all__ = ["FRONT_LAMBDAS", "LEVEL_SCENARIOS", "METRICS", "PAPER", "PATH_TESTS", "ROBUST_SETTINGS",
           "QUALITATIVE", "ROBUST_LAMBDA", "ROBUST_SCENARIO", "SEABED_LEVELS",
           "SEABED_TESTS"]  # fmt: skip

LEVEL_SCENARIOS = ("intermediate", "proficient", "advanced", "expert")
PATH_TESTS = ("test_path", "test_path_current")
QUALITATIVE = ("horizontal", "vertical", "deadend")
FRONT_LAMBDAS = (0.1, 0.3, 0.5, 0.7, 0.9)
# The robustness study: these named sensor settings (sensors.navigation.SETTINGS: 0 exact, 1
# realistic, 2 twice as bad, stress30 one 1 m fix every 30 s) on this level, for the autopilot
# and every fixed-lambda agent at ROBUST_LAMBDA (the shipped policy of each)
ROBUST_SETTINGS = ("0", "1", "2", "stress30")
ROBUST_SCENARIO = "expert"
ROBUST_LAMBDA = 0.5
# The seabed and traffic study (issue 25): levels (episodes each) and fixed tests (one episode)
SEABED_LEVELS = ("terrain", "traffic", "traffic_encounters")
SEABED_TESTS = (
    "terrain_following",
    "canyon",
    "seamount",
    "crossing_traffic",
    "head_on",
    "turning_traffic",
)
METRICS = (("success_rate", "success"), ("collision_rate", "collision"),
           ("mean_tracking_error_m", "error"))  # fmt: skip

# Havenstrøm et al. (2020), Table 3 (rates in %) and Table 4 (tracking error in m).
PAPER = {
    "quantitative": {
        0.9: {"success": (68, 66, 62, 52), "collision": (16, 28, 34, 38),
              "error": (1.67, 2.91, 3.14, 3.09)},
        0.5: {"success": (100, 100, 86, 59), "collision": (0, 0, 8, 36),
              "error": (1.97, 3.76, 4.44, 4.33)},
        0.1: {"success": (65, 68, 45, 54), "collision": (0, 0, 0, 3),
              "error": (3.98, 6.15, 7.91, 7.33)},
    },
    # ideal, perturbed [m], disturbance sensitivity as published [%] (for 0.5 the published 81 %
    # does not follow from 0.54 and 0.81 m, which give 50 %; we print what the paper prints)
    "path_following": {0.9: (0.45, 0.52, 15), 0.5: (0.54, 0.81, 81), 0.1: (1.64, 3.95, 141)},
}  # fmt: skip
