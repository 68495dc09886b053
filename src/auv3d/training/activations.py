"""Activations for the training policies: `Tanh`, tanh through the sigmoid.

PyTorch's CPU `torch.tanh` calls MKL's vector math (VML) where MKL is built in, as in the pip
wheels, and on an AMD CPU MKL takes its generic path: on the 2-core EPYC VM this project is
measured on, one `torch.tanh` over a 1024 x 64 minibatch costs 127 us against 13 us for
`torch.sigmoid` (PyTorch's own vectorised code) and 10 us for NumPy's tanh, and the four tanh
of the two 64-unit MLPs took 24 % of PPO's update (torch.profiler over `PPO.train`,
experiments/train_speed.md). tanh x = 2 sigmoid(2x) - 1 is the same function; in float32 it
differs from `torch.tanh` by at most 2e-7 (1.5 ulp of 1), and its gradient through autograd
is 1 - tanh^2 x, from the output as `torch.tanh`'s is. Per minibatch of 1024 through 64 units,
forward and backward: 149 us with `torch.tanh`, 57 us this way.

The class keeps `torch.nn.Tanh`'s name, so an exported actor records ``tanh`` and the
no-pickle runtime evaluates it with NumPy's tanh (`auv3d.policies.policy`).
"""

from __future__ import annotations

import torch

__all__ = ["Tanh"]


class _SigmoidTanh(torch.autograd.Function):
    """y = 2 sigmoid(2x) - 1, its gradient (1 - y^2) g by PyTorch's fused tanh backward: one
    autograd node, as `torch.tanh` has (the same expression in separate operations costs
    half again as much per minibatch)."""

    @staticmethod
    def forward(ctx, x):
        y = torch.sigmoid(x * 2.0).mul_(2.0).sub_(1.0)
        ctx.save_for_backward(y)
        return y

    @staticmethod
    def backward(ctx, grad):
        (y,) = ctx.saved_tensors
        return torch.ops.aten.tanh_backward(grad, y)


class Tanh(torch.nn.Tanh):
    """tanh x as 2 sigmoid(2x) - 1 (module docstring)."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return _SigmoidTanh.apply(x)
