"""The measured sections of ``drive-bench``. Each is a plain function of keyword arguments returning a dict of
figures, run in its own process by :func:`drive.benchmarks.isolation.run_isolated`.

Settings are named after what they model:

* ``synthetic``: the default training run, the light saliency network on 120x288 synthetic frames, four clips
  stepped together (``train.env_batch: 4``);
* ``drive``: DRIVE's published setting, MLNet on 480x640 (letterboxed DADA-2000) frames, five clips together
  (``experiment=sac_ae_mlnet``).

An env step is one frame of every clip in the batch; "env steps/s" counts frames (transitions), not batched
calls, so the two settings compare.
"""

from __future__ import annotations

import statistics
import time
from dataclasses import dataclass

import numpy as np
import torch

from ..agent import AgentConfig, ReplayBuffer, SACAgent, build_agent
from ..data.synthetic import SceneConfig, generate_clip
from ..env import BatchDashCamEnv, EnvConfig
from ..seeding import derive_rng, seed_everything
from ..training.env_learner import LoopConfig, TrainConfig
from ..training.rl import sac_steps
from ..training.rollout import start
from ..vision.attention import AttentionObserver, BandCache, BottomUpCache
from ..vision.foveation import Foveator, foveate_per_sample
from ..vision.saliency import build_saliency_model, count_conv_macs
from .timing import MATMUL_FLOPS, interleaved_medians, matmul_runner, synchronize


@dataclass(frozen=True)
class Setting:
    model: str
    size: tuple[int, int]
    batch: int
    frames: int
    """Frames per clip of the benchmark's clips (each episode has ``frames - 1`` steps)."""
    max_repeats: int | None = None
    """Caps on the repeats and on the timed training steps (a CPU takes seconds per 480x640 MLNet batch, whose
    medians need fewer samples)."""
    max_steps: int | None = None

    def repeats(self, asked: int) -> int:
        return asked if self.max_repeats is None else max(1, min(asked, self.max_repeats))

    def steps(self, asked: int) -> int:
        return asked if self.max_steps is None else max(1, min(asked, self.max_steps))


SETTINGS = {
    "synthetic": Setting("light", (120, 288), 4, 12),
    "drive": Setting("mlnet", (480, 640), 5, 4, max_repeats=3, max_steps=4),
}
QUICK_SETTINGS = {  # the same code paths on tiny frames, for tests and a first look
    "synthetic": Setting("light", (48, 96), 2, 5),
    "drive": Setting("mlnet", (64, 96), 2, 4),
}


def setting(name: str, quick: bool) -> Setting:
    table = QUICK_SETTINGS if quick else SETTINGS
    if name not in table:
        raise ValueError(f"unknown setting {name!r}; choose from {sorted(table)}")
    return table[name]


def benchmark_clips(s: Setting, count: int) -> list:
    """``count`` synthetic clips of the setting's size (half of them accidents), made in memory."""
    cfg = SceneConfig(size=s.size, observers=1)
    return [generate_clip(cfg, derive_rng(0, "bench", i), s.frames, 6.0, i % 2, s.frames - 2 if i % 2 else None,
                          video_id=f"bench/{i}") for i in range(count)]


def idle(device: str = "cpu") -> dict:
    """Nothing: the memory floor of a section (interpreter, PyTorch, this package)."""
    return {}


def vision(setting_name: str, device: str = "cpu", repeats: int = 5, quick: bool = False) -> dict:
    """Foveation, saliency forward against matmul, and env steps with and without the bottom-up cache; the
    cached step also with the band cache (each clip's foveation pyramids kept), timed in the same episodes."""
    s, dev = setting(setting_name, quick), torch.device(device)
    repeats = s.repeats(repeats)
    seed_everything(0)
    model = build_saliency_model(s.model).to(dev).eval()
    images = torch.rand(s.batch, 3, *s.size, device=dev)
    fixations = torch.stack([torch.rand(s.batch) * s.size[1], torch.rand(s.batch) * s.size[0]], 1).to(dev)
    foveator = Foveator().to(dev)
    flops = 2 * count_conv_macs(model, s.size) * s.batch
    cached = AttentionObserver(model, cache=BottomUpCache(4096), device=dev)
    banded = AttentionObserver(model, cache=BottomUpCache(4096), device=dev, band_cache=BandCache(4096))
    uncached = AttentionObserver(model, cache=None, device=dev)
    with torch.no_grad():  # the forward as the env runs it: the observer's memory layout, min-max included
        times = interleaved_medians({
            "matmul": matmul_runner(dev), "forward": lambda: cached.saliency(images),
            "foveation": lambda: foveator(images, fixations),
            "foveation_loop": lambda: foveate_per_sample(images, fixations),
        }, repeats, dev)
    dataset = benchmark_clips(s, 2 * s.batch)
    steps = _step_seconds(dataset, {"cached": cached, "banded": banded}, s.batch, repeats)
    step, step_banded = steps["cached"], steps["banded"]
    episodes = interleaved_medians({"cached": lambda: _episode(dataset, cached, s.batch),
                                    "uncached": lambda: _episode(dataset, uncached, s.batch)}, repeats, dev)
    frames = s.batch * (s.frames - 1)
    matmul = MATMUL_FLOPS / times["matmul"] / 1e9
    gflops = flops / times["forward"] / 1e9
    return {
        "model": s.model, "frame_size": list(s.size), "batch": s.batch, "frames_per_clip": s.frames,
        "channels_last": cached.memory_format == torch.channels_last, "repeats": repeats, "matmul_gflops": matmul,
        "foveation_fps": s.batch / times["foveation"], "foveation_loop_fps": s.batch / times["foveation_loop"],
        "foveation_speedup": times["foveation_loop"] / times["foveation"],
        "foveation_ms": 1000 * times["foveation"],
        "saliency_forward_ms": 1000 * times["forward"], "saliency_gflops": gflops,
        "saliency_fraction_of_matmul": gflops / matmul,
        "step_ms_cached": 1000 * step, "step_over_forward": step / times["forward"],
        "step_ms_band_cached": 1000 * step_banded, "step_over_forward_band_cached": step_banded / times["forward"],
        "band_cache_speedup": step / step_banded,
        "env_steps_per_s_cached": frames / episodes["cached"],
        "env_steps_per_s_uncached": frames / episodes["uncached"],
        "cache_speedup": episodes["uncached"] / episodes["cached"],
    }


def _step_seconds(dataset, observers: dict[str, AttentionObserver], batch: int, repeats: int) -> dict[str, float]:
    """Median seconds of one batched step inside episodes, the caches warm (resets are not timed), for each
    observer: one env each, stepped in turn with the same actions, so that every figure sees the same machine."""
    envs = {name: BatchDashCamEnv(dataset, observer, EnvConfig(), batch_size=batch, autoreset=False)
            for name, observer in observers.items()}
    rng = np.random.default_rng(0)
    times: dict[str, list[float]] = {name: [] for name in observers}
    for r in range(repeats + 1):  # the first pass fills the caches and is not counted
        indices = [(r * batch + i) % len(dataset) for i in range(batch)]
        for env in envs.values():
            env.reset(indices=indices)
        for _ in range(dataset[0].num_frames - 1):
            action = rng.uniform(-1, 1, (batch, 3)).astype(np.float32)
            for name, env in envs.items():
                begin = time.perf_counter()
                env.step(action)
                synchronize(env.device)
                if r > 0:
                    times[name].append(time.perf_counter() - begin)
    return {name: statistics.median(values) for name, values in times.items()}


def _episode(dataset, observer, batch: int) -> None:
    """Whole episodes of ``batch`` clips: the reset (and so the bottom-up pass when it is not cached) and every
    step."""
    env = BatchDashCamEnv(dataset, observer, EnvConfig(), batch_size=batch, autoreset=False)
    action = np.zeros((batch, 3), np.float32)
    env.reset(indices=list(range(batch)))
    for _ in range(dataset[0].num_frames - 1):
        env.step(action)


STATE, ACTIONS, BATCH, HIDDEN, FILL = 128, 3, 64, 64, 10_000


def agent_updates(device: str = "cpu", updates: int = 500, repeats: int = 5, quick: bool = False) -> dict:
    """SAC updates/s at DRIVE's sizes (state 128, 3 actions, batch 64, hidden 64), each update sampling its
    batch from a replay buffer: DRIVE's sac_rae, sac_mlp, a generic single-head SAC with SB3's network shape,
    and stable-baselines3's SAC when it is installed (it is not a dependency)."""
    dev = torch.device(device)
    if quick:
        updates = min(updates, 20)
    every_step = {"actor_update_interval": 1, "target_update_interval": 1}
    runners = {
        "sac_rae": _our_updates(AgentConfig(), updates, dev),
        "sac_mlp": _our_updates(AgentConfig(variant="sac_mlp"), updates, dev),
        "generic": _our_updates(AgentConfig(variant="sac_mlp", layout="single", recurrent=False, **every_step),
                                updates, dev),
    }
    sb3 = _sb3_updates(updates, dev)
    if sb3 is not None:
        runners["sb3"] = sb3
    times = interleaved_medians(runners, repeats, dev)
    result: dict = {f"{name}_updates_per_s": updates / seconds for name, seconds in times.items()}
    result["sb3_installed"] = sb3 is not None
    if sb3 is not None:
        for name in ("sac_rae", "sac_mlp", "generic"):
            result[f"{name}_over_sb3"] = times["sb3"] / times[name]
    return result


def _filled_buffer(hidden_dim: int, device: torch.device) -> ReplayBuffer:
    g = np.random.default_rng(0)
    buffer = ReplayBuffer(FILL, STATE, ACTIONS, hidden_dim=hidden_dim, device=device,
                          generator=torch.Generator(device=device).manual_seed(0))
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


def _our_updates(config: AgentConfig, updates: int, device: torch.device):
    seed_everything(0)
    agent = SACAgent(STATE, -np.ones(ACTIONS), np.ones(ACTIONS), config, device=device)
    buffer = _filled_buffer(config.hidden_size if agent.recurrent else 0, device)

    def run():
        for _ in range(updates):
            agent.update(buffer.sample(BATCH))

    return run


def _sb3_updates(updates: int, device: torch.device):
    try:
        import gymnasium as gym
        from stable_baselines3 import SAC
    except ImportError:
        return None

    class Spaces(gym.Env):  # only its spaces matter: SB3 builds its networks from an env
        observation_space = gym.spaces.Box(-1, 1, (STATE,), np.float32)
        action_space = gym.spaces.Box(-1, 1, (ACTIONS,), np.float32)

        def reset(self, *, seed=None, options=None):
            super().reset(seed=seed)
            return self.observation_space.sample(), {}

        def step(self, action):
            return self.observation_space.sample(), 0.0, False, False, {}

    model = SAC("MlpPolicy", Spaces(), batch_size=BATCH, learning_starts=0, buffer_size=FILL, seed=0,
                policy_kwargs={"net_arch": [HIDDEN, HIDDEN]}, device=str(device), verbose=0)
    model.learn(total_timesteps=min(FILL, 2 * BATCH + updates), log_interval=None)  # fills the buffer, untimed
    return lambda: model.train(gradient_steps=updates, batch_size=BATCH)


TRAINING_VARIANTS = {
    "default": {},
    "large_batch": {"updates_per_step": 1, "batch_size": 256},
}
"""The update settings the training section times side by side: DRIVE's (``updates_per_step`` 4 of batch 64
per batched step of 4 clips, one update per transition) and one update of 256 per batched step (the same
transitions sampled per env step, a quarter of the updates; ``agent.updates_per_step=1 agent.batch_size=256``)."""


def training(setting_name: str, device: str = "cpu", repeats: int = 3, steps: int = 8, quick: bool = False) -> dict:
    """End-to-end SAC training throughput: env steps/s including the agent's updates (DRIVE's sac_rae), through
    the training loop's own step function, with the bottom-up cache warm as it is after the first epoch, for each
    update setting of :data:`TRAINING_VARIANTS` and with the band cache (each clip's foveation pyramids kept:
    warm here, as in a run whose clips all fit the cache). Beside them, the env alone in the same run, so the
    share of the updates shows."""
    s, dev = setting(setting_name, quick), torch.device(device)
    repeats, steps = s.repeats(repeats), s.steps(steps)
    seed_everything(0)
    model = build_saliency_model(s.model).to(dev).eval()
    dataset = benchmark_clips(s, 2 * s.batch)
    env_cfg = EnvConfig()
    runners, trainers = {}, {}
    for name, overrides in TRAINING_VARIANTS.items():
        trainers[name] = _trainer(dataset, AttentionObserver(model, cache=BottomUpCache(4096), device=dev), env_cfg,
                                  AgentConfig(**overrides), s, steps, dev)
    trainers["band_cached"] = _trainer(dataset, AttentionObserver(model, cache=BottomUpCache(4096), device=dev,
                                                                  band_cache=BandCache(4096)),
                                       env_cfg, AgentConfig(), s, steps, dev)
    env = trainers["default"].env
    action = np.zeros((s.batch, 3), np.float32)

    def env_steps():
        for _ in range(steps):
            env.step(action)

    runners = {name: trainer.run for name, trainer in trainers.items()} | {"env": env_steps}
    before = {name: trainer.agent.updates for name, trainer in trainers.items()}
    times = interleaved_medians(runners, repeats, dev)
    default = trainers["default"]
    updates_per_call = (default.agent.updates - before["default"]) / (repeats + 1)
    figures = {
        "model": s.model, "frame_size": list(s.size), "batch": s.batch, "agent": default.agent.config.variant,
        "updates_per_step": default.agent.config.updates_per_step, "repeats": repeats, "steps": steps,
        "train_env_steps_per_s": steps * s.batch / times["default"],
        "train_updates_per_s": updates_per_call / times["default"],
        "env_only_steps_per_s": steps * s.batch / times["env"],
        "update_share": 1.0 - times["env"] / times["default"],
    }
    for name in ("large_batch", "band_cached"):
        figures[f"train_env_steps_per_s_{name}"] = steps * s.batch / times[name]
        figures[f"{name}_speedup"] = times["default"] / times[name]
    return figures


@dataclass
class _Trainer:
    env: BatchDashCamEnv
    agent: SACAgent
    run: object


def _trainer(dataset, observer, env_cfg: EnvConfig, agent_cfg: AgentConfig, s: Setting, steps: int, dev) -> _Trainer:
    """An env, agent and buffer past their random warm-up (the cache warm and a batch in the buffer), and a
    function that runs ``steps`` batched training steps through the loop's own :func:`sac_steps`."""
    env = BatchDashCamEnv(dataset, observer, env_cfg, batch_size=s.batch, autoreset=True)
    cfg = TrainConfig(env=env_cfg, agent=agent_cfg, train=LoopConfig(env_batch=s.batch))
    agent = build_agent(cfg.agent, env.state_dim, -np.ones(3), np.ones(3), device=dev)
    buffer = ReplayBuffer(10_000, env.state_dim, 3, cfg.agent.hidden_size if agent.recurrent else 0,
                          generator=torch.Generator().manual_seed(0))
    state = {"rollout": start(env, agent, seed=0), "transitions": 0}
    # Random steps over every clip (twice: the buffer must hold a batch), so the caches are warm and updates run.
    fill = max(2 * (s.frames - 1), -(-cfg.agent.batch_size // s.batch))
    state["rollout"], state["transitions"], _ = sac_steps(cfg, env, agent, buffer, state["rollout"], 0, fill,
                                                          warmup=10**9, progress=False)

    def run():
        state["rollout"], state["transitions"], _ = sac_steps(cfg, env, agent, buffer, state["rollout"],
                                                              state["transitions"], steps, warmup=0, progress=False)

    return _Trainer(env, agent, run)
