"""`GatherRolloutBuffer`: SB3's PPO rollout buffer, its minibatches gathered by PyTorch.

SB3's `RolloutBuffer` yields each minibatch by indexing its NumPy arrays with the minibatch's
indices and copying each of the six results into a new tensor (`RolloutBuffer._get_samples`,
`to_torch`): a NumPy gather and a copy per array, 160 times a rollout for the presets' 10
epochs of 16 minibatches. On the 2-core VM this project is measured on, that took about 8 %
of PPO's update (1.0 of 12.0 s of `PPO.train` in a 330k-step default-preset run,
experiments/train_speed.md). This subclass views the six flattened arrays as tensors once per
rollout (`torch.from_numpy`, no copy) and gathers each minibatch with `index_select`, one
pass into a new tensor.

Everything else is SB3's: the rollout, the advantages, the flattening and the permutation of
the indices (`RolloutBuffer.get`, NumPy's global generator as before), so the minibatches hold
the same numbers in the same order and training is the same to the bit
(tests/training/test_buffers.py). Passed to PPO as its `rollout_buffer_class`, the hook SB3
provides for this.
"""

from __future__ import annotations

import numpy as np
import torch
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.type_aliases import RolloutBufferSamples

__all__ = ["GatherRolloutBuffer"]

_FIELDS = ("observations", "actions", "values", "log_probs", "advantages", "returns")
"""`RolloutBufferSamples`' fields, in its order."""


class GatherRolloutBuffer(RolloutBuffer):
    """`RolloutBuffer` whose `_get_samples` gathers from tensors made once per rollout."""

    def reset(self) -> None:
        super().reset()
        self._tensors: tuple[torch.Tensor, ...] | None = None

    def _get_samples(self, batch_inds: np.ndarray, env=None) -> RolloutBufferSamples:
        if self._tensors is None:  # `get` has flattened the arrays to (N, ...) by now
            obs, act, *columns = (self.__dict__[name] for name in _FIELDS)
            arrays = [obs, act.astype(np.float32, copy=False)]  # SB3 casts the actions so
            arrays += [c.reshape(-1) for c in columns]  # (N, 1) -> (N,), as SB3's .flatten()
            self._tensors = tuple(torch.from_numpy(a).to(self.device) for a in arrays)
        idx = torch.from_numpy(np.ascontiguousarray(batch_inds, dtype=np.int64)).to(self.device)
        return RolloutBufferSamples(*(t.index_select(0, idx) for t in self._tensors))
