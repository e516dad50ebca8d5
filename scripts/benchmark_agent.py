#!/usr/bin/env python
"""SAC updates per second at DRIVE's sizes (state 128, 3 actions, batch 64, hidden 64), side by side in one run.

Rows: DRIVE's agent (sac_rae: shared RAE encoder, recurrent accident head, auxiliary losses), sac_mlp, the
generic single-head SAC (the same network sizes as SB3's), and stable-baselines3's SAC when it is installed
(``pip install stable-baselines3``; it is not a dependency). Each update includes sampling its batch from a
replay buffer. Figures are medians over repeats taken in turn; the ratio is of two figures from this run.

    python scripts/benchmark_agent.py --updates 500 --repeats 5
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import gymnasium as gym
import numpy as np
import torch

from drive.agent import AgentConfig, ReplayBuffer, SACAgent
from drive.data.video import atomic_write_text
from drive.seeding import seed_everything

STATE, ACTIONS, BATCH, HIDDEN, FILL = 128, 3, 64, 64, 10_000


def filled_buffer(hidden_dim: int) -> ReplayBuffer:
    g = np.random.default_rng(0)
    buffer = ReplayBuffer(FILL, STATE, ACTIONS, hidden_dim=hidden_dim, generator=torch.Generator().manual_seed(0))
    batch = {"obs": g.random((FILL, STATE), np.float32), "next_obs": g.random((FILL, STATE), np.float32),
             "action": g.uniform(-1, 1, (FILL, ACTIONS)).astype(np.float32), "reward": g.random(FILL, np.float32),
             "terminated": np.zeros(FILL, bool), "truncated": np.zeros(FILL, bool),
             "time": g.random(FILL, np.float32) * 5, "label": g.integers(0, 2, FILL), "toa": np.full(FILL, 3.0),
             "gt_fixation": g.uniform(-1, 1, (FILL, 2)).astype(np.float32), "gt_fixation_mask": np.ones(FILL, bool)}
    if hidden_dim:
        batch["hidden_h"] = np.zeros((FILL, hidden_dim), np.float32)
        batch["hidden_c"] = np.zeros((FILL, hidden_dim), np.float32)
    buffer.add(batch)
    return buffer


def ours(config: AgentConfig, updates: int):
    """A function running ``updates`` updates of our agent (each sampling its batch)."""
    seed_everything(0)
    agent = SACAgent(STATE, -np.ones(ACTIONS), np.ones(ACTIONS), config)
    buffer = filled_buffer(config.hidden_size if agent.recurrent else 0)

    def run():
        for _ in range(updates):
            agent.update(buffer.sample(BATCH))

    return run


class RandomEnv(gym.Env):
    """Only its spaces matter: SB3 needs an env to build its SAC."""

    observation_space = gym.spaces.Box(-1, 1, (STATE,), np.float32)
    action_space = gym.spaces.Box(-1, 1, (ACTIONS,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return self.observation_space.sample(), {}

    def step(self, action):
        return self.observation_space.sample(), 0.0, False, False, {}


def sb3(updates: int):
    """The same for stable-baselines3's SAC with our network sizes, or None when it is not installed."""
    try:
        from stable_baselines3 import SAC
    except ImportError:
        return None
    model = SAC("MlpPolicy", RandomEnv(), batch_size=BATCH, learning_starts=0, buffer_size=FILL, seed=0,
                policy_kwargs={"net_arch": [HIDDEN, HIDDEN]}, device="cpu", verbose=0)
    model.learn(total_timesteps=FILL, log_interval=None)  # fills the buffer (with updates, untimed)
    return lambda: model.train(gradient_steps=updates, batch_size=BATCH)


def interleaved_medians(runners: dict, repeats: int) -> dict[str, float]:
    """Median seconds of each runner, taking the repeats in turn (A, B, C, A, B, C, ...) so that the machine's
    load drifts over all of them alike."""
    for run in runners.values():
        run()  # warm-up
    times: dict[str, list[float]] = {name: [] for name in runners}
    for _ in range(repeats):
        for name, run in runners.items():
            start = time.perf_counter()
            run()
            times[name].append(time.perf_counter() - start)
    return {name: statistics.median(t) for name, t in times.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--updates", type=int, default=500)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--out", default="outputs/benchmarks/agent.json")
    args = parser.parse_args()
    every_step = {"actor_update_interval": 1, "target_update_interval": 1}
    runners = {
        "drive sac_rae (DRIVE config)": ours(AgentConfig(), args.updates),
        "drive sac_mlp (DRIVE config)": ours(AgentConfig(variant="sac_mlp"), args.updates),
        "drive generic SAC (SB3-equivalent)": ours(AgentConfig(variant="sac_mlp", layout="single", recurrent=False,
                                                               **every_step), args.updates),
    }
    baseline = sb3(args.updates)
    if baseline is not None:
        runners["stable-baselines3 SAC"] = baseline
    rows = {name: args.updates / seconds for name, seconds in interleaved_medians(runners, args.repeats).items()}
    reference = rows.get("stable-baselines3 SAC")
    print(f"updates/s, state {STATE}, batch {BATCH}, hidden {HIDDEN}, {torch.get_num_threads()} threads")
    for name, value in rows.items():
        ratio = f"  ({value / reference:.2f}x SB3)" if reference else ""
        print(f"  {name:<38} {value:8.1f}{ratio}")
    atomic_write_text(args.out, json.dumps({"updates_per_s": rows, "threads": torch.get_num_threads()}, indent=2))


if __name__ == "__main__":
    main()
