"""PPO in a CleanRL-style loop (one file, plain PyTorch) on auv3d's Gymnasium vector env.

    python examples/cleanrl_ppo.py --num-envs 64 --total-steps 300000 --scenario beginner

The env is ``gymnasium.make_vec(ENV_ID, num_envs)``: all N vehicles step in one compiled call
(`auv3d.envs.vector_env.AUVVectorEnv`). The loop follows CleanRL's
``ppo_continuous_action.py`` (Huang et al. 2022): rollout buffer of ``num_steps x num_envs``,
GAE, clipped surrogate, value loss, minibatch epochs. Two things differ, both because of the
vector env's API:

* autoreset ``same_step``: the observation after an episode's end is the next episode's
  first, as CleanRL's buffer expects, and the last observation is in
  ``infos["final_obs"]``;
* truncation (time limit, reward floor) bootstraps from that last observation
  (reward += gamma V(final_obs)) instead of counting as a terminal state.

This is an example of the API, not auv3d's training: `auv3d train` (Stable-Baselines3, a
curriculum, checkpoints) is what the shipped agents were trained with.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import torch
from torch import nn

import auv3d  # registers the ids


@dataclass
class Args:
    env_id: str = auv3d.ENV_ID
    scenario: str = "beginner"
    num_envs: int = 64
    num_steps: int = 256  # rollout length per env
    total_steps: int = 300_000
    max_steps: int = 0  # episode time limit in simulation steps (0: the task's, 4000)
    learning_rate: float = 3e-4
    gamma: float = 0.99
    gae_lambda: float = 0.95
    num_minibatches: int = 16
    update_epochs: int = 10
    clip_coef: float = 0.2
    ent_coef: float = 0.0
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    seed: int = 0
    threads: int = 0  # numba threads (0: the CPUs this process may use)


def parse_args(argv=None) -> Args:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    for name, default in vars(Args()).items():
        p.add_argument("--" + name.replace("_", "-"), type=type(default), default=default)
    return Args(**vars(p.parse_args(argv)))


def layer(n_in: int, n_out: int, std: float = np.sqrt(2)) -> nn.Linear:
    lin = nn.Linear(n_in, n_out)
    nn.init.orthogonal_(lin.weight, std)
    nn.init.constant_(lin.bias, 0.0)
    return lin


class Agent(nn.Module):
    def __init__(self, obs_dim: int, act_dim: int) -> None:
        super().__init__()
        self.critic = nn.Sequential(layer(obs_dim, 64), nn.Tanh(), layer(64, 64), nn.Tanh(),
                                    layer(64, 1, 1.0))  # fmt: skip
        self.actor_mean = nn.Sequential(layer(obs_dim, 64), nn.Tanh(), layer(64, 64), nn.Tanh(),
                                        layer(64, act_dim, 0.01))  # fmt: skip
        self.actor_logstd = nn.Parameter(torch.zeros(1, act_dim))

    def value(self, x: torch.Tensor) -> torch.Tensor:
        return self.critic(x).squeeze(-1)

    def act(self, x: torch.Tensor, action: torch.Tensor | None = None):
        mean = self.actor_mean(x)
        dist = torch.distributions.Normal(mean, self.actor_logstd.expand_as(mean).exp())
        if action is None:
            action = dist.sample()
        return action, dist.log_prob(action).sum(-1), dist.entropy().sum(-1), self.value(x)


def train(args: Args, log=print) -> dict:
    """Train; returns the counts and the last update's losses (what the test checks)."""
    torch.manual_seed(args.seed)
    torch.set_num_threads(1)  # 64-unit MLPs: one torch thread (docs/architecture.md "Threads")
    config = {"episode": {"max_steps": args.max_steps}} if args.max_steps else None
    envs = gym.make_vec(args.env_id, num_envs=args.num_envs, scenario=args.scenario,
                        config=config, autoreset_mode="same_step",
                        threads=args.threads)  # fmt: skip
    N, T = args.num_envs, args.num_steps
    obs_dim = envs.single_observation_space.shape[0]
    act_dim = envs.single_action_space.shape[0]
    agent = Agent(obs_dim, act_dim)
    optim = torch.optim.Adam(agent.parameters(), lr=args.learning_rate, eps=1e-5)
    batch = N * T
    minibatch = batch // args.num_minibatches
    obs_buf = torch.zeros((T, N, obs_dim))
    act_buf = torch.zeros((T, N, act_dim))
    logp_buf, rew_buf, done_buf, val_buf = (torch.zeros((T, N)) for _ in range(4))

    next_obs, _ = envs.reset(seed=args.seed)
    next_obs = torch.as_tensor(next_obs)
    next_done = torch.zeros(N)
    steps, episodes, returns, successes = 0, 0, [], []
    updates = max(args.total_steps // batch, 1)
    t0 = time.perf_counter()
    stats: dict = {}
    for update in range(1, updates + 1):
        for t in range(T):
            obs_buf[t], done_buf[t] = next_obs, next_done
            with torch.no_grad():
                action, logp, _, value = agent.act(next_obs)
            act_buf[t], logp_buf[t], val_buf[t] = action, logp, value
            # the env clips actions to [-1, 1]; the buffer keeps the sampled ones
            obs, reward, term, trunc, infos = envs.step(action.numpy())
            steps += N
            reward = torch.as_tensor(reward, dtype=torch.float32)
            if "final_obs" in infos:  # episodes that ended: same-step autoreset
                ended = np.flatnonzero(infos["_final_obs"])
                cut = ended[trunc[ended] & ~term[ended]]  # time limit: bootstrap
                if len(cut):
                    last = torch.as_tensor(np.stack(infos["final_obs"][cut]))
                    with torch.no_grad():
                        reward[cut] += args.gamma * agent.value(last)
                summary = infos["final_info"]["episode_summary"]
                returns += list(summary["return"][ended])
                successes += list(summary["success"][ended])
                episodes += len(ended)
            rew_buf[t] = reward
            next_obs = torch.as_tensor(obs)
            next_done = torch.as_tensor(term | trunc, dtype=torch.float32)

        with torch.no_grad():  # GAE (CleanRL's recursion)
            next_value = agent.value(next_obs)
            adv = torch.zeros_like(rew_buf)
            last_gae = torch.zeros(N)
            for t in reversed(range(T)):
                not_done = 1.0 - (next_done if t == T - 1 else done_buf[t + 1])
                nv = next_value if t == T - 1 else val_buf[t + 1]
                delta = rew_buf[t] + args.gamma * nv * not_done - val_buf[t]
                last_gae = delta + args.gamma * args.gae_lambda * not_done * last_gae
                adv[t] = last_gae
            ret = adv + val_buf

        b_obs, b_act = obs_buf.reshape(batch, obs_dim), act_buf.reshape(batch, act_dim)
        b_logp, b_adv = logp_buf.reshape(-1), adv.reshape(-1)
        b_ret = ret.reshape(-1)
        for _ in range(args.update_epochs):
            order = torch.randperm(batch)
            for start in range(0, batch, minibatch):
                mb = order[start : start + minibatch]
                _, logp, entropy, value = agent.act(b_obs[mb], b_act[mb])
                ratio = (logp - b_logp[mb]).exp()
                a = b_adv[mb]
                a = (a - a.mean()) / (a.std() + 1e-8)
                clipped = ratio.clamp(1 - args.clip_coef, 1 + args.clip_coef)
                pg_loss = torch.max(-a * ratio, -a * clipped).mean()
                v_loss = 0.5 * ((value - b_ret[mb]) ** 2).mean()
                loss = pg_loss - args.ent_coef * entropy.mean() + args.vf_coef * v_loss
                optim.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(agent.parameters(), args.max_grad_norm)
                optim.step()
        rate = steps / (time.perf_counter() - t0)
        recent = returns[-100:]
        mean_ret = float(np.mean(recent)) if recent else float("nan")
        success = float(np.mean(successes[-100:])) if successes else float("nan")
        log(f"update {update}/{updates}: {steps:,} steps, {rate:,.0f} env-steps/s, "
            f"{episodes} episodes; last 100: mean return {mean_ret:.1f}, success "
            f"{100 * success:.0f} %; value loss {v_loss.item():.3g}")  # fmt: skip
        stats = {"steps": steps, "updates": update, "episodes": episodes,
                 "mean_return": mean_ret, "success_rate": success,
                 "value_loss": v_loss.item(), "policy_loss": pg_loss.item()}  # fmt: skip
    envs.close()
    return stats


if __name__ == "__main__":
    train(parse_args())
