"""Supervised GRU probes: floors and ceilings for the agent, trained on the states it could have seen.

A probe reads one feature vector per step of a clip and outputs an accident score per step through a GRU (causal:
the score at step t sees steps 0..t only). Three feature sets bracket the agent:

* ``bottom_up``: the env's state with bottom-up attention only (no foveation): what the agent's state holds
  when its fusion weight is 0. Not privileged; a supervised floor the agent should beat.
* ``top_down_gt``: the env's state with the top-down pass foveated at the *drivers'* fixation of each frame
  and static fusion at ``env.fusion_margin`` (the most top-down weight dynamic fusion reaches). Privileged:
  the ceiling the agent's own foveation could reach.
* ``kinematics``: the synthetic simulator's per-frame road-user kinematics (``Clip.meta["kinematics"]``):
  perfect perception, the ceiling of any visual state.

Labels: ``earliness`` trains with the agent's own exponentially weighted anticipation loss (every step of a
positive counts, weighted by its closeness to the accident); ``onset`` marks a positive's steps from its hazard
onset on (``Clip.meta["onset"]``, synthetic data) as positive and every other step as negative.

The probe runs on the shared run skeleton (:class:`~drive.runs.workspace.Workspace`): the same run folder,
preflight, resume, selection on validation, one test, ``results.json`` and a score dump as ``drive-train``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch import nn
from tqdm import tqdm

from ..agent.losses import anticipation_loss
from ..data import DataConfig, ensure_data, open_split
from ..env import EnvConfig, make_observer
from ..evaluation.dumps import EVENT_KEYS, event_step
from ..evaluation.protocols import evaluate
from ..pretraining.saliency import SaliencyModelConfig, build_model
from ..runs.distributed import resolve_device
from ..runs.preflight import PreflightError, data_problems, device_problems, env_problems, saliency_model_problems
from ..runs.workspace import ScheduleConfig, Workspace, limit_clips, saved_config
from ..vision.attention import to_tensor
from .env_learner import check_finite

log = logging.getLogger("drive.training.probes")

FEATURES = ("bottom_up", "top_down_gt", "kinematics")
LABELS = ("earliness", "onset")


@dataclass
class ProbeSettings:
    """The probe (the ``probe`` config node)."""

    features: str = "bottom_up"
    """What the probe reads per step: "bottom_up", "top_down_gt" (privileged) or "kinematics" (synthetic only)."""
    labels: str = "earliness"
    """"earliness" (the agent's weighted anticipation loss) or "onset" (positive from the hazard onset on)."""
    post_accident_loss: bool = True
    """labels=earliness: keep positives' frames at or after the accident in the loss (as the agent's
    ``agent.post_accident_loss``; False leaves them out)."""
    hidden_size: int = 64
    lr: float = 1e-3
    weight_decay: float = 0.0
    batch_clips: int = 16
    """Clips per optimisation step (padded to the longest, padding masked out)."""


@dataclass
class ProbeLoop(ScheduleConfig):
    """The probe's schedule and selection (the ``train`` config node)."""

    epochs: int = 30
    keep_checkpoints: int = 2


@dataclass
class ProbeConfig:
    """``drive-probe`` (``configs/probe.yaml``)."""

    data: DataConfig = field(default_factory=DataConfig)
    saliency: SaliencyModelConfig = field(default_factory=SaliencyModelConfig)
    """The saliency network whose states the probe reads (``saliency.checkpoint``; not used by kinematics)."""
    env: EnvConfig = field(default_factory=EnvConfig)
    probe: ProbeSettings = field(default_factory=ProbeSettings)
    train: ProbeLoop = field(default_factory=ProbeLoop)
    seed: int = 0
    device: str = "auto"
    deterministic: bool = True
    resume: str | None = None
    """A probe run folder to continue from its newest epoch checkpoint (its saved config is used)."""


class GRUProbe(nn.Module):
    """(B, T, D) features -> (B, T) accident scores in (0, 1), causally."""

    def __init__(self, input_dim: int, hidden_size: int = 64):
        super().__init__()
        self.gru = nn.GRU(input_dim, hidden_size, batch_first=True)
        self.head = nn.Linear(hidden_size, 1)

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        out, _ = self.gru(features)
        return torch.sigmoid(self.head(out))[..., 0]


@torch.no_grad()
def clip_features(clip, observer, features: str, chunk: int = 16) -> torch.Tensor:
    """(T, D) float32 features of one clip on the CPU (see the module docstring for each kind)."""
    if features == "kinematics":
        return torch.as_tensor(np.asarray(clip.meta["kinematics"], np.float32))
    bottom_up, bottom = observer.bottom_up(clip.frames)
    if features == "bottom_up":
        states, _ = observer.observe(None, bottom_up, bottom, None, torch.zeros(len(bottom_up)))
        return states.cpu()
    fixations = _filled_fixations(clip)
    out = []
    for first in range(0, clip.num_frames, chunk):
        part = slice(first, first + chunk)
        images = to_tensor(clip.frames[part], observer.device)
        points = torch.as_tensor(fixations[part], device=observer.device)
        rho = torch.full((len(images),), observer.rho, device=observer.device)
        states, _ = observer.observe(images, bottom_up[part], bottom[part], points, rho)
        out.append(states.cpu())
    return torch.cat(out)


def _filled_fixations(clip) -> np.ndarray:
    """The drivers' fixation per frame (pixels); a frame without one keeps the last known, or the centre."""
    height, width = clip.size
    out = np.empty((clip.num_frames, 2), np.float32)
    last = np.array([width / 2, height / 2], np.float32)
    for t in range(clip.num_frames):
        if clip.fixation_mask[t]:
            last = clip.fixations[t].astype(np.float32)
        out[t] = last
    return out


@dataclass
class _Split:
    """A split's probe inputs: features per clip and what scoring needs."""

    features: list[torch.Tensor]
    labels: np.ndarray
    toas: np.ndarray  # step index, -1 for negatives
    fps: np.ndarray
    onsets: np.ndarray  # step index, -1 where none
    video_ids: list[str]
    risk: list
    fixations: list[np.ndarray]
    fixation_mask: list[np.ndarray]
    events: dict[str, list]  # the score dump's event steps (episodes.EVENT_KEYS), as play_dataset records them


class ProbeWorkspace(Workspace):
    """``drive-probe``: features of every clip computed once, then a GRU trained on them."""

    kind = "probe"

    def preflight(self) -> None:
        cfg = self.cfg
        problems = device_problems(cfg.device) + env_problems(cfg.env)
        if self.world.distributed:
            raise PreflightError([f"drive-probe runs on one process; it was started on {self.world.size} (torchrun)"])
        settings = cfg.probe
        if settings.features not in FEATURES:
            problems.append(f"probe.features={settings.features!r} is unknown; choose one of {', '.join(FEATURES)}")
        if settings.labels not in LABELS:
            problems.append(f"probe.labels={settings.labels!r} is unknown; choose one of {', '.join(LABELS)}")
        if settings.features != "kinematics":
            if not cfg.saliency.checkpoint:
                problems.append("saliency.checkpoint is required: the probe reads the states of a trained saliency "
                                "network (drive-train-saliency writes one)")
            else:
                problems += saliency_model_problems(cfg.saliency)
        if not problems:
            ensure_data(cfg.data)
        problems += data_problems(cfg.data, {"train": cfg.data.train_split, "validation": cfg.data.val_split,
                                             "test": cfg.data.test_split}, ("validation", "test"))
        if not problems:
            problems += self._meta_problems()
        if problems:
            raise PreflightError(problems)
        self.device = resolve_device(cfg.device)

    def _meta_problems(self) -> list[str]:
        """The synthetic extras the probe needs, checked for every clip of every split it reads (their files'
        presence: nothing is decoded), so that one clip without them stops the run before any compute."""
        needs = [(key, path) for key, path, on in (
            ("kinematics", "kinematics_path", self.cfg.probe.features == "kinematics"),
            ("onset", "events_path", self.cfg.probe.labels == "onset")) if on]
        if not needs:
            return []
        problems = []
        data = self.cfg.data
        for split in dict.fromkeys(s for s in (data.train_split, data.val_split, data.test_split) if s):
            dataset = open_split(data, split, maps=False)
            for key, where in needs:
                option = "probe.features=kinematics" if key == "kinematics" else "probe.labels=onset"
                found = [(record, getattr(dataset, where)(record)) for record in dataset.records]
                lacking = [(record, path) for record, path in found if path is None or not path.is_file()]
                if lacking:
                    record, path = lacking[0]
                    problems.append(f"{data.root} {split}: {len(lacking)} of {len(found)} clips have no {key!r} "
                                    f"file, e.g. {record.video_id} ({path or 'this layout has none'}; only the "
                                    f"synthetic generator writes it), which {option} needs")
        return problems

    def setup(self, resumed: dict | None) -> None:
        cfg = self.cfg
        observer = None
        if cfg.probe.features != "kinematics":
            env = EnvConfig(**{**vars(cfg.env), "cache_memory_mb": 0.0})
            env.fusion = "bottom_up" if cfg.probe.features == "bottom_up" else "static"
            env.rho = cfg.env.fusion_margin  # the most top-down weight dynamic fusion reaches
            observer = make_observer(build_model(cfg.saliency).to(self.device), env, self.device)
        limits = {"train": cfg.train.max_train_clips, "val": cfg.train.max_val_clips,
                  "test": cfg.train.max_test_clips}
        names = {"train": cfg.data.train_split, "val": cfg.data.val_split, "test": cfg.data.test_split}
        self.splits = {role: self._load(role, names[role], limits[role], observer) for role in names}
        input_dim = self.splits["train"].features[0].shape[1]
        self.model = GRUProbe(input_dim, cfg.probe.hidden_size).to(self.device)
        self.optimizer = torch.optim.Adam(self.model.parameters(), lr=cfg.probe.lr,
                                          weight_decay=cfg.probe.weight_decay)
        if resumed is not None:
            self.model.load_state_dict(resumed["probe"])
            self.optimizer.load_state_dict(resumed["loop"]["optimizer"])

    def _load(self, role: str, split: str, limit: int | None, observer) -> _Split:
        dataset = limit_clips(open_split(self.cfg.data, split, train=role == "train", maps=False), limit)
        rows, events = [], {key: [] for key in EVENT_KEYS}
        for i in tqdm(range(len(dataset)), desc=f"{role} features", unit="clip", leave=False):
            clip = dataset[i]
            for key, name in EVENT_KEYS.items():
                events[key].append(event_step(clip.meta, name))
            onset = clip.meta.get("onset")
            rows.append((clip_features(clip, observer, self.cfg.probe.features), clip.label,
                         -1 if clip.toa is None else clip.toa, clip.fps, -1 if onset is None else int(onset),
                         clip.video_id, clip.risk, clip.fixations, clip.fixation_mask))
        columns = list(zip(*rows, strict=True))
        return _Split(list(columns[0]), np.array(columns[1]), np.array(columns[2]), np.array(columns[3], float),
                      np.array(columns[4]), list(columns[5]), list(columns[6]), list(columns[7]), list(columns[8]),
                      events)

    def train_epoch(self, epoch: int) -> dict:
        data, cfg = self.splits["train"], self.cfg.probe
        self.model.train()
        order = torch.randperm(len(data.features)).tolist()  # seeded by seed_everything
        losses = []
        for first in range(0, len(order), cfg.batch_clips):
            batch = order[first:first + cfg.batch_clips]
            features, mask = _pad([data.features[i] for i in batch])
            scores = self.model(features.to(self.device))[mask.to(self.device)]
            loss = self._loss(scores, data, batch, mask)
            self.optimizer.zero_grad(set_to_none=True)
            loss.backward()
            self.optimizer.step()
            losses.append(loss.item())
        check_finite({"loss/probe": float(np.mean(losses))}, epoch)
        if self.writer is not None:
            self.writer.add_scalar("loss/probe", float(np.mean(losses)), epoch)
        return {"train_loss": float(np.mean(losses))}

    def _loss(self, scores: torch.Tensor, data: _Split, batch: list[int], mask: torch.Tensor) -> torch.Tensor:
        """Per valid step (flattened like ``scores``): the configured supervised loss."""
        steps = torch.arange(mask.shape[1]).expand_as(mask)[mask].float()
        column = torch.arange(len(batch))[:, None].expand_as(mask)[mask]
        pick = np.asarray(batch)[column.numpy()]
        label = torch.as_tensor(data.labels[pick], device=scores.device)
        if self.cfg.probe.labels == "onset":
            onset = torch.as_tensor(data.onsets[pick], device=scores.device).float()
            target = ((label == 1) & (onset >= 0) & (steps.to(scores.device) >= onset)).float()
            return nn.functional.binary_cross_entropy(scores.clamp(1e-6, 1 - 1e-6), target)
        fps = torch.as_tensor(data.fps[pick], dtype=torch.float32, device=scores.device)
        toa = torch.as_tensor(np.maximum(data.toas[pick], 0), dtype=torch.float32, device=scores.device) / fps
        return anticipation_loss(scores, label, steps.to(scores.device) / fps, toa,
                                 post_accident=self.cfg.probe.post_accident_loss)

    @torch.no_grad()
    def score(self, split: str) -> tuple[dict, dict]:
        data = self.splits[split]
        self.model.eval()
        scores = [self.model(f[None].to(self.device))[0].cpu().numpy().astype(np.float64) for f in data.features]
        metrics = evaluate(scores, data.labels, data.toas, data.fps, protocol=self.cfg.train.protocol)
        played = {"scores": scores, "labels": data.labels, "toas": data.toas, "fps": data.fps,
                  "video_ids": data.video_ids, "risk": data.risk,
                  "fixations": [np.full((len(s), 2), np.nan, np.float32) for s in scores],  # a probe has none
                  "gt_fixations": [f.astype(np.float32) for f in data.fixations],
                  "gt_fixation_mask": [m.astype(bool) for m in data.fixation_mask], **data.events}
        return metrics, played

    def model_state(self, epoch: int) -> dict:
        return {"probe": self.model.state_dict(), "input_dim": int(self.model.gru.input_size)}

    def loop_state(self) -> dict:
        return {"optimizer": self.optimizer.state_dict()}

    def load_model(self, payload: dict) -> None:
        self.model.load_state_dict(payload["probe"])


def _pad(features: list[torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
    """(B, T_max, D) zero-padded features and the (B, T_max) mask of real steps."""
    longest = max(len(f) for f in features)
    out = torch.zeros(len(features), longest, features[0].shape[1])
    mask = torch.zeros(len(features), longest, dtype=torch.bool)
    for i, f in enumerate(features):
        out[i, : len(f)], mask[i, : len(f)] = f, True
    return out, mask


def train_probe(cfg: ProbeConfig, run_dir: str | Path, writer=None) -> dict:
    """Train a probe, select it on validation, test it once; return the summary (as
    ``drive.training.registry.train`` does)."""
    return ProbeWorkspace(cfg, run_dir, writer).run()


def resume_probe_config(run_dir: str | Path, overrides: dict | None = None) -> ProbeConfig:
    """The config a probe run was started with, set to resume it (see ``workspace.saved_config``)."""
    return saved_config(ProbeConfig, "probe", run_dir, overrides, app="drive-probe")
