"""Frame stacking: the last observations side by side, a v1 observation option (issue 23).

With ``[observation] frame_stack = k`` and ``frame_stride = s`` a policy sees the environment's
observation at the decisions t - (k-1) s, ..., t - s, t, oldest first, newest last (SB3's
`VecFrameStack` order, with a stride): past sonar images and states, a short memory of where
walls were. The environment itself is unchanged (`obs_names` is one frame); the stacking is
done by `envs.vec_env.StackedVecEnv` in training and by the policy runtime
(`policies.policy.Policy`) in evaluation, both with `FrameStack`, so they cannot disagree
(NumPy only: the runtime imports it). At the start of an episode every slot holds its first
observation (not zeros: no frame the policy never saw in training).
"""

from __future__ import annotations

import numpy as np

__all__ = ["FrameStack", "stacked_names"]


def stacked_names(names, frames: int, stride: int) -> tuple[str, ...]:
    """Names of a stacked observation: ``name@-L`` for the frame L decisions back, the newest
    frame under the plain names, last."""
    out: list[str] = []
    for k in range(frames - 1, -1, -1):
        lag = k * stride
        out += [n if lag == 0 else f"{n}@-{lag}" for n in names]
    return tuple(out)


class FrameStack:
    """History of N observation streams of D values; `stacked()` gives (N, frames x D)."""

    def __init__(self, num: int, dim: int, frames: int, stride: int = 1) -> None:
        if frames < 1 or stride < 1:
            raise ValueError(f"frames and stride must be >= 1, got {frames}, {stride}")
        self.frames, self.stride, self.dim = frames, stride, dim
        depth = (frames - 1) * stride + 1
        self.hist = np.zeros((num, depth, dim), dtype=np.float32)
        self._idx = depth - 1 - stride * np.arange(frames - 1, -1, -1)

    def reset(self, rows, obs) -> None:
        """Start rows (an index or mask) anew: every slot holds their first observation."""
        self.hist[rows] = np.asarray(obs, dtype=np.float32)[..., None, :]

    def push(self, obs) -> None:
        """Append one observation per stream (N, D)."""
        self.hist[:, :-1] = self.hist[:, 1:]
        self.hist[:, -1] = obs

    def stacked(self, rows=slice(None)) -> np.ndarray:
        h = self.hist[rows][..., self._idx, :]
        return h.reshape(*h.shape[:-2], self.frames * self.dim)
