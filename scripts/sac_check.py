#!/usr/bin/env python
"""The generic SAC core on a problem whose answer is known: gymnasium's Pendulum-v1.

Target: an average return of at least -250 within 15,000 environment steps, for every seed. Prints the learning
curve (mean return of the last 5 episodes every 1,000 steps) and writes it as JSON.

    python scripts/sac_check.py                       # seeds 0 1 2, 15,000 steps each
    python scripts/sac_check.py --seeds 0 --steps 5000
"""

from __future__ import annotations

import argparse
import json
import time

import gymnasium as gym
import numpy as np
import torch

from drive.agent import AgentConfig, ReplayBuffer, SACAgent
from drive.fileio import atomic_write_text
from drive.seeding import seed_everything

# Standard SAC settings for Pendulum; only the network width and batch differ from DRIVE's sizes.
PENDULUM = AgentConfig(variant="sac_mlp", layout="single", hidden_size=256, batch_size=256, lr=1e-3,
                       lr_alpha=1e-3, alpha=0.5, alpha_min=1e-4, updates_per_step=1, actor_update_interval=1,
                       weight_decay=0.0, gamma=0.99, tau=0.005)


def run(seed: int, steps: int, start_steps: int = 1000, report_every: int = 1000) -> dict:
    seed_everything(seed)
    env = gym.make("Pendulum-v1")
    agent = SACAgent(env.observation_space.shape[0], env.action_space.low, env.action_space.high, PENDULUM)
    buffer = ReplayBuffer(steps, env.observation_space.shape[0], env.action_space.shape[0],
                          generator=torch.Generator().manual_seed(seed))
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    returns, episode_return, curve = [], 0.0, []
    started = time.perf_counter()
    for step in range(1, steps + 1):
        if step <= start_steps:
            action = env.action_space.sample()
        else:
            action = agent.act(obs[None])[0][0]
        next_obs, reward, terminated, truncated, _ = env.step(action)
        buffer.add({"obs": obs[None], "action": action[None], "reward": np.array([reward]),
                    "next_obs": next_obs[None], "terminated": np.array([terminated]),
                    "truncated": np.array([truncated])})
        episode_return += reward
        obs = next_obs
        if terminated or truncated:
            returns.append(episode_return)
            episode_return = 0.0
            obs, _ = env.reset()
        if step > start_steps:
            for _ in range(PENDULUM.updates_per_step):
                agent.update(buffer.sample(PENDULUM.batch_size))
        if step % report_every == 0:
            recent = float(np.mean(returns[-5:])) if returns else float("nan")
            curve.append({"step": step, "mean_return_last5": recent, "alpha": agent.alpha})
            print(f"seed {seed} step {step:>6}: mean return (last 5 episodes) {recent:8.1f}, alpha {agent.alpha:.3f}")
    return {"seed": seed, "curve": curve, "final": curve[-1]["mean_return_last5"],
            "seconds": time.perf_counter() - started}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--steps", type=int, default=15_000)
    parser.add_argument("--target", type=float, default=-250.0)
    parser.add_argument("--out", default="outputs/benchmarks/sac_pendulum.json")
    args = parser.parse_args()
    results = [run(seed, args.steps) for seed in args.seeds]
    atomic_write_text(args.out, json.dumps(results, indent=2))
    for r in results:
        verdict = "reached" if r["final"] >= args.target else "missed"
        print(f"seed {r['seed']}: final mean return {r['final']:.1f} ({verdict} {args.target}), {r['seconds']:.0f} s")
    if not all(r["final"] >= args.target for r in results):
        raise SystemExit(1)


if __name__ == "__main__":
    main()
