"""`SweepProgress`: the progress line of `auv3d sweep`, a Ray Tune callback.

Ray runs with ``verbose=0`` (its status tables repeat every trial's config); this callback
shows instead one bar on a terminal, or one line at least every 20 s in a log
(`auv3d.common.progress`): the steps the trials have reported (at their checkpoints, every
`checkpoint_every` steps) out of all trials' budgets, the rate, the ETA and how many trials
have finished. Importing it imports Ray (the ``cluster`` extra).
"""

from __future__ import annotations

from ray.tune import Callback

from auv3d.common.progress import progress_bar

__all__ = ["SweepProgress"]


class SweepProgress(Callback):
    """Progress of `trials` trials of `budget` env-steps each."""

    def __init__(self, trials: int, budget: int, stream=None) -> None:
        self.trials, self.total, self.stream = trials, trials * budget, stream
        self.steps: dict[str, int] = {}
        self.finished: set[str] = set()
        self._bar = None

    def __getstate__(self) -> dict:  # Ray saves its callbacks with the experiment
        return {**self.__dict__, "_bar": None, "stream": None}

    def _show(self) -> None:
        if self._bar is None:
            self._bar = progress_bar(total=self.total, desc="sweep", unit="step",
                                     stream=self.stream)  # fmt: skip
        self._bar.n = min(sum(self.steps.values()), self.total)
        self._bar.set_postfix_str(f"{len(self.finished)}/{self.trials} trials finished",
                                  refresh=False)  # fmt: skip
        self._bar.refresh()

    def on_step(self, iteration: int, trials: list, **info) -> None:
        self._show()

    def on_trial_result(self, iteration: int, trials: list, trial, result: dict, **info) -> None:
        self.steps[trial.trial_id] = int(result.get("num_timesteps", 0))
        if result.get("done"):
            self.finished.add(trial.trial_id)
        self._show()

    def on_trial_complete(self, iteration: int, trials: list, trial, **info) -> None:
        self.finished.add(trial.trial_id)
        self._show()

    def on_experiment_end(self, trials: list, **info) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
