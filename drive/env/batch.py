"""The batched DashCam environment: B clips stepped at once on one device, one network pass per step.

Each slot plays one clip: step t shows frame t, the action at t gives the accident score for frame t and where
to look at frame t + 1 (unless ``EnvConfig.fixation_source`` replaces that point: :mod:`drive.env.fixation`),
and the episode ends (``truncated``; the end of a clip is not an accident) after the last frame. When a slot's
clip ends it starts the next clip in the same call (the returned observation is the new clip's first), and the
last observation of the old clip is in ``info["final_obs"]`` with ``info["_final_obs"]`` marking the slots it
applies to.

With ``autoreset=False`` (whole episodes, clips of any lengths) a slot whose clip has ended stays put: later
steps leave it unchanged, pay it 0 reward and report it in ``info["active"]`` as False, until every slot has
ended (then ``step`` refuses) or ``reset`` starts new clips.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch

from ..data import Clip
from ..vision.attention import AttentionObserver, to_tensor
from .actions import action_to_fixation, action_to_score, fixation_to_action
from .config import EnvConfig
from .fixation import source_fixations, source_problems
from .rewards import anticipation_reward, fixation_reward, information_reward


@dataclass
class Episode:
    """What a slot needs about its clip, on the observer's device."""

    clip: Clip
    index: int  # position of the clip in the dataset
    frames: torch.Tensor  # (T, H, W, 3) uint8
    bottom_up: torch.Tensor  # (T, 1, h, w)
    features: torch.Tensor  # (T, C, h, w)
    gt_fixations: torch.Tensor  # (T, 2) pixels
    gt_mask: torch.Tensor  # (T,) bool
    box: torch.Tensor  # (4,) content box (top, left, rows, cols)
    fixation_scale: np.ndarray  # (2,) box / frame, (cols / W, rows / H): action units -> frame units
    t: int = 0
    state: torch.Tensor | None = None  # (D,) the observation of frame t
    fused: torch.Tensor | None = None  # (1, h, w) the fused saliency of frame t
    fixation: torch.Tensor | None = None  # (2,) where the env looks at frame t (None before the first action)
    looks: torch.Tensor | None = None  # (T, 2) the fixation source's point per step; None: the agent's (policy)

    @property
    def length(self) -> int:
        return len(self.frames)

    @property
    def toa(self) -> int:
        return -1 if self.clip.toa is None else self.clip.toa


class ClipSampler:
    """Clip indices for resets: a new random permutation per pass (``shuffle``), or 0, 1, 2, ... in order."""

    def __init__(self, size: int, shuffle: bool = True):
        if size == 0:
            raise ValueError("the environment needs at least one clip")
        self.size, self.shuffle = size, shuffle
        self.seed(None)

    def seed(self, rng: np.random.Generator | None) -> None:
        self.rng = rng or np.random.default_rng()
        self.order: list[int] = []

    def next(self) -> int:
        if not self.order:
            self.order = list(self.rng.permutation(self.size)) if self.shuffle else list(range(self.size))
        return int(self.order.pop(0))


class BatchDashCamEnv:
    """B DashCam episodes stepped together. ``dataset`` is any sized, indexable sequence of :class:`Clip`."""

    def __init__(self, dataset: Sequence[Clip], observer: AttentionObserver, config: EnvConfig | None = None,
                 batch_size: int = 1, shuffle: bool = True, autoreset: bool = True):
        self.dataset, self.observer = dataset, observer
        self.config = config or EnvConfig()
        self.batch_size, self.autoreset = batch_size, autoreset
        self.sampler = ClipSampler(len(dataset), shuffle)
        self.device = observer.device
        self.episodes: list[Episode | None] = [None] * batch_size
        if problems := source_problems(self.config):
            raise ValueError("; ".join(problems))
        self.fixation_seed = 0  # the random walk's seed when the config names none: the last reset's

    @property
    def state_dim(self) -> int:
        return self.observer.state_dim

    # -- episodes -------------------------------------------------------------------------------------------

    def load(self, index: int) -> Episode:
        clip = self.dataset[index]
        height, width = clip.size
        cfg = self.config
        seed = self.fixation_seed if cfg.fixation_seed is None else cfg.fixation_seed
        peak = cfg.fixation_source == "salient_peak"  # the one source that reads the bottom-up maps
        looks = None if peak else source_fixations(cfg.fixation_source, clip, seed, cfg.fixation_walk_step)
        bottom_up, features = self.observer.bottom_up(clip.frames)  # (a clip a source refuses stops before this)
        if peak:
            looks = source_fixations("salient_peak", clip, bottom_up=bottom_up[:, 0].cpu().numpy())
        box = clip.meta.get("content_box", (0, 0, height, width))
        return Episode(
            clip=clip, index=index,
            frames=torch.as_tensor(clip.frames, device=self.device),
            bottom_up=bottom_up, features=features,
            gt_fixations=torch.as_tensor(clip.fixations, dtype=torch.float32, device=self.device),
            gt_mask=torch.as_tensor(clip.fixation_mask, device=self.device),
            box=torch.tensor(box, dtype=torch.float32, device=self.device),
            fixation_scale=np.array([box[3] / width, box[2] / height], np.float32),
            looks=None if looks is None else torch.as_tensor(looks, dtype=torch.float32, device=self.device),
        )

    def _first_observation(self, episode: Episode) -> None:
        # The first observation is bottom-up only: the agent has not chosen where to look yet.
        state, fused = self.observer.observe(None, episode.bottom_up[:1], episode.features[:1], None,
                                             torch.zeros(1, device=self.device))
        episode.state, episode.fused = state[0], fused[0]

    def reset(self, seed: int | None = None, indices: Sequence[int] | None = None) -> tuple[np.ndarray, dict]:
        """Start every slot on a new clip (``indices`` picks them; otherwise the sampler, seeded by ``seed``)."""
        if seed is not None:
            self.sampler.seed(np.random.default_rng(seed))
            self.fixation_seed = int(seed)
        if indices is not None and len(indices) != self.batch_size:
            raise ValueError(f"indices must name {self.batch_size} clips, got {len(indices)}")
        for slot in range(self.batch_size):
            index = self.sampler.next() if indices is None else int(indices[slot])
            self.episodes[slot] = self.load(index)
            self._first_observation(self.episodes[slot])
        return self._states(), self._info()

    def snapshot(self) -> dict:
        """Everything needed to continue exactly where the env stands (clip order, each slot's clip, step,
        observation and fixation), as tensors and plain values."""
        slots = [{"index": e.index, "t": e.t, "state": e.state.cpu(), "fused": e.fused.cpu(),
                  "fixation": None if e.fixation is None else e.fixation.cpu()} for e in self.episodes]
        return {"sampler": {"bit_generator": self.sampler.rng.bit_generator.state,
                            "order": [int(i) for i in self.sampler.order]}, "slots": slots,
                "fixation_seed": self.fixation_seed}

    def restore(self, snapshot: dict) -> None:
        """Undo :meth:`snapshot`: reload each slot's clip and put it back at its step."""
        self.sampler.rng.bit_generator.state = snapshot["sampler"]["bit_generator"]
        self.sampler.order = list(snapshot["sampler"]["order"])
        self.fixation_seed = int(snapshot.get("fixation_seed", self.fixation_seed))
        for slot, saved in enumerate(snapshot["slots"]):
            episode = self.load(saved["index"])
            episode.t = saved["t"]
            episode.state, episode.fused = saved["state"].to(self.device), saved["fused"].to(self.device)
            episode.fixation = None if saved["fixation"] is None else saved["fixation"].to(self.device)
            self.episodes[slot] = episode

    # -- stepping -------------------------------------------------------------------------------------------

    def step(self, actions: np.ndarray | torch.Tensor):
        """Apply (B, 3) actions; return (obs (B, D), reward (B,), terminated (B,), truncated (B,), info)."""
        if any(e is None for e in self.episodes):
            raise RuntimeError("call reset() before step()")
        active = np.array([e.t < e.length for e in self.episodes])
        if not active.all() and (self.autoreset or not active.any()):
            raise RuntimeError("the episode is over (truncated at the clip's end); call reset()")
        actions = torch.as_tensor(actions, dtype=torch.float32, device=self.device).reshape(self.batch_size, -1)
        if actions.shape[1] != 3:
            raise ValueError(f"actions must be (B, 3) = [score, x, y] in [-1, 1], got {tuple(actions.shape)}")
        if not torch.isfinite(actions).all():
            raise ValueError("actions contain NaN or inf")
        actions = actions.clamp(-1, 1)
        cfg, episodes = self.config, self.episodes
        score = action_to_score(actions[:, 0])
        fixation = action_to_fixation(actions[:, 1:], torch.stack([e.box for e in episodes]))
        rewards = self._rewards(score, fixation)  # on the agent's own fixation, whatever the env looks at
        looked = fixation if cfg.fixation_source == "policy" else self._source_fixation(fixation)
        if not active.all():  # ended slots (autoreset=False) earn nothing more
            keep = torch.as_tensor(active, device=self.device)
            rewards = {key: value * keep for key, value in rewards.items()}
        rho = self.observer.next_rho(score)
        info = self._info(score=score, fixation=looked, rho=rho, rewards=rewards)
        info["policy_fixation"] = fixation.cpu().numpy()
        info["active"] = active

        for episode, point, live in zip(episodes, looked, active, strict=True):
            if live:
                episode.t += 1
                episode.fixation = point
        truncated = np.array([e.t >= e.length for e in episodes])
        ended = truncated & active  # the slots whose clip ended at this step
        live = [i for i, e in enumerate(episodes) if e.t < e.length]  # slots with a next frame to observe
        if live:
            t = [episodes[i].t for i in live]
            images = to_tensor(torch.stack([episodes[i].frames[k] for i, k in zip(live, t, strict=True)]), self.device)
            bottom_up = torch.stack([episodes[i].bottom_up[k] for i, k in zip(live, t, strict=True)])
            features = torch.stack([episodes[i].features[k] for i, k in zip(live, t, strict=True)])
            states, fused = self.observer.observe(images, bottom_up, features, looked[live], rho[live])
            for j, i in enumerate(live):
                episodes[i].state, episodes[i].fused = states[j], fused[j]
        info["final_obs"] = np.zeros((self.batch_size, self.state_dim), np.float32)
        info["_final_obs"] = ended.copy()
        for slot in np.flatnonzero(ended):
            info["final_obs"][slot] = episodes[slot].state.cpu().numpy()
            if self.autoreset:
                self.episodes[slot] = self.load(self.sampler.next())
                self._first_observation(self.episodes[slot])
        total = (cfg.anticipation_weight * rewards["anticipation"] + cfg.fixation_weight * rewards["fixation"]
                 + cfg.information_weight * rewards["information"])
        terminated = np.zeros(self.batch_size, bool)
        return self._states(), total.cpu().numpy().astype(np.float32), terminated, truncated, info

    def _source_fixation(self, fixation: torch.Tensor) -> torch.Tensor:
        """(B, 2) pixels: the fixation source's point for each slot's step (an ended slot keeps the agent's)."""
        rows = [e.looks[e.t] if e.t < e.length else point for e, point in zip(self.episodes, fixation, strict=True)]
        return torch.stack(rows).to(fixation)

    def _rewards(self, score: torch.Tensor, fixation: torch.Tensor) -> dict[str, torch.Tensor]:
        from .rewards import fixation_indicator

        cfg, episodes = self.config, self.episodes
        label = torch.tensor([e.clip.label for e in episodes], device=self.device)
        fps = torch.tensor([e.clip.fps for e in episodes], dtype=torch.float32, device=self.device)
        t = torch.tensor([e.t for e in episodes], dtype=torch.float32, device=self.device) / fps
        toa = torch.tensor([max(e.toa, 0) for e in episodes], dtype=torch.float32, device=self.device) / fps
        anticipation = anticipation_reward(score, label, t, toa, cfg.score_threshold, cfg.strict_threshold,
                                           cfg.negative_reward, cfg.negative_weight, cfg.earliness_horizon)
        if not cfg.fixation_reward:
            rewards = {"anticipation": anticipation, "fixation": torch.zeros_like(anticipation)}
        else:
            nxt = [min(e.t + 1, e.length - 1) for e in episodes]  # the action says where to look next
            target = torch.stack([e.gt_fixations[k] for e, k in zip(episodes, nxt, strict=True)])
            valid = torch.stack([e.gt_mask[k] for e, k in zip(episodes, nxt, strict=True)])
            steps = torch.tensor([e.t for e in episodes], device=self.device)
            toa_steps = torch.tensor([e.toa for e in episodes], device=self.device)
            valid = valid & fixation_indicator(steps, toa_steps, label, cfg.fixation_supervision)
            size = episodes[0].clip.size
            rewards = {"anticipation": anticipation, "fixation": fixation_reward(fixation, target, valid, size,
                                                                                 cfg.fixation_scale)}
        rewards["information"] = (information_reward(score, label) if cfg.information_weight
                                  else torch.zeros_like(anticipation))
        if not cfg.last_step_reward:  # as the reference: the action on a clip's last frame earns nothing
            last = torch.tensor([e.t >= e.length - 1 for e in episodes], device=self.device)
            rewards = {name: torch.where(last, torch.zeros_like(value), value) for name, value in rewards.items()}
        return rewards

    # -- candidate views (agent.fixation_target: view) --------------------------------------------------------

    def candidate_fixations(self, own: torch.Tensor, peaks: int = 3) -> torch.Tensor:
        """(B, 2 + peaks, 2) pixels: the points :meth:`peek` can show each slot's next frame at. For each slot its
        own point ``own`` (B, 2) first, then the road ahead, then the ``peaks`` highest peaks of the next frame's
        bottom-up map (:func:`~drive.env.fixation.saliency_peaks`, a fovea's width apart). None of them reads
        ground truth. A slot without a next frame gets its own point throughout."""
        from .fixation import view_candidates
        from ..vision.foveation import default_sigma

        rows = []
        for episode, point in zip(self.episodes, own, strict=True):
            k = episode.t + 1
            if k >= episode.length:
                rows.append(point.expand(2 + peaks, 2))
                continue
            height, width = episode.clip.size
            spacing = self.config.foveation_sigma or default_sigma(height, width)
            box = tuple(float(v) for v in episode.box.tolist())
            others = view_candidates(episode.bottom_up[k, 0].cpu().numpy(), (height, width), box, peaks, spacing)
            rows.append(torch.cat([point[None], torch.as_tensor(others, dtype=point.dtype, device=point.device)]))
        return torch.stack(rows)

    @torch.no_grad()
    def peek(self, points: torch.Tensor, score: torch.Tensor) -> tuple[torch.Tensor, np.ndarray]:
        """The observations each slot's next frame would give foveated at each of K points, nothing stepped:
        (B, K, D) for ``points`` (B, K, 2) pixels, and which slots have a next frame, (B,) bool (the others'
        rows are zeros). ``score`` (B,) in [0, 1] sets the fusion weight as the step with that score would."""
        if any(e is None for e in self.episodes):
            raise RuntimeError("call reset() before peek()")
        batch, count = points.shape[:2]
        if batch != self.batch_size or points.shape[2] != 2:
            raise ValueError(f"points must be ({self.batch_size}, K, 2) pixels, got {tuple(points.shape)}")
        episodes = self.episodes
        has_next = np.array([e.t + 1 < e.length for e in episodes])
        states = torch.zeros(batch, count, self.state_dim, device=self.device)
        live = np.flatnonzero(has_next)
        if len(live):
            nxt = [episodes[i].t + 1 for i in live]
            images = to_tensor(torch.stack([episodes[i].frames[k] for i, k in zip(live, nxt, strict=True)]),
                               self.device)
            bottom_up = torch.stack([episodes[i].bottom_up[k] for i, k in zip(live, nxt, strict=True)])
            features = torch.stack([episodes[i].features[k] for i, k in zip(live, nxt, strict=True)])
            rho = self.observer.next_rho(score.to(self.device))[live]
            seen, _ = self.observer.observe(images.repeat_interleave(count, 0), bottom_up.repeat_interleave(count, 0),
                                            features.repeat_interleave(count, 0),
                                            points[live].reshape(-1, 2).to(self.device),
                                            rho.repeat_interleave(count, 0))
            states[live] = seen.reshape(len(live), count, -1)
        return states, has_next

    # -- views ----------------------------------------------------------------------------------------------

    def _states(self) -> np.ndarray:
        return torch.stack([e.state for e in self.episodes]).cpu().numpy().astype(np.float32)

    def _info(self, score=None, fixation=None, rho=None, rewards=None) -> dict:
        """Per-slot arrays describing the step just taken (score, fixation in pixels: where the next frame is
        foveated, the agent's own under ``fixation_source: policy``; rho, time in seconds) and the
        clip (label, toa as a step index and ``toa_time`` in seconds, -1 for negatives), with the ground-truth
        fixation of the next frame in pixels and in action coordinates (what the fixation loss compares). Its
        mask (``gt_fixation_mask``) is limited to the steps ``fixation_supervision`` supervises, as the reward."""
        from .rewards import fixation_indicator

        episodes = self.episodes
        gt = torch.stack([e.gt_fixations[min(e.t + 1, e.length - 1)] for e in episodes])  # where to look next
        supervised = fixation_indicator(torch.tensor([e.t for e in episodes]), torch.tensor([e.toa for e in episodes]),
                                        torch.tensor([e.clip.label for e in episodes]),
                                        self.config.fixation_supervision).numpy()
        info = {
            "video_id": [e.clip.video_id for e in episodes],
            "clip_index": np.array([e.index for e in episodes]),
            "label": np.array([e.clip.label for e in episodes]),
            "toa": np.array([e.toa for e in episodes]),
            "step": np.array([e.t for e in episodes]),
            "time": np.array([e.t / e.clip.fps for e in episodes], np.float32),
            "gt_fixation": gt.cpu().numpy(),
            "gt_fixation_action": fixation_to_action(gt, torch.stack([e.box for e in episodes])).cpu().numpy(),
            "gt_fixation_mask": torch.stack([e.gt_mask[min(e.t + 1, e.length - 1)] for e in episodes]).cpu().numpy()
            & supervised,
            "toa_time": np.array([e.toa / e.clip.fps if e.toa >= 0 else -1.0 for e in episodes], np.float32),
            # content box over frame per slot: turns a distance in action units (which span the picture) into
            # one in frame units (which the fixation reward and the fixation loss use)
            "fixation_scale": np.stack([e.fixation_scale for e in episodes]),
        }
        if score is not None:
            info.update(score=score.cpu().numpy(), fixation=fixation.cpu().numpy(), rho=rho.cpu().numpy(),
                        reward_anticipation=rewards["anticipation"].cpu().numpy(),
                        reward_fixation=rewards["fixation"].cpu().numpy(),
                        reward_information=rewards["information"].cpu().numpy())
        return info
