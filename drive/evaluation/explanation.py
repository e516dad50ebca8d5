"""The visual explanation, measured: where the agent looks and what its fused attention map covers, against the
drivers' fixations and attention maps and, on synthetic data, against the road user that causes the accident.

Every metric is computed from a score dump (``test_scores.npz``, :mod:`drive.evaluation.dumps`) by
:func:`explanation_metrics`, which returns a flat dict whose keys all start with ``explain_``; a run's
``results.json`` holds the same keys in its ``test`` (and ``val``) section beside the protocol's metrics.
:func:`describe` gives the written definitions. The per-step inputs are recorded while a policy plays a split
(:func:`drive.inference.episodes.play_dataset`, with :func:`box_mass`, :func:`step_saliency` and
:func:`target_user` below), so a dump holds per step a few numbers instead of whole maps. NumPy only.
"""

from __future__ import annotations

import inspect
import math

import numpy as np

from .protocols.common import _Clips, _fixation_distance
from .saliency import cc as _cc
from .saliency import fixation_map_from_points, kld, nss
from .saliency import sim as _sim

__all__ = ["KEYS", "PREFIX", "ROLES", "box_mass", "describe", "explanation_metrics", "fovea_hits", "step_saliency",
           "target_user"]

PREFIX = "explain_"

#: What a clip's target road user is (the dump's ``target_roles``): none, the accident's hazard, a near miss.
ROLE_NONE, ROLE_HAZARD, ROLE_NEAR_MISS = 0, 1, 2
ROLES = {ROLE_HAZARD: "hazard", ROLE_NEAR_MISS: "near_miss"}

#: DRIVE's copy of pysaliency adds this to both maps before its KL divergence (``MIT_KLDiv``).
DRIVE_KLD_MINIMUM = 1e-6

#: Consecutive frames a fixation must stay on the target for its first hit to count (the first-hit lead).
STAY = 2

_SALIENCY = ("sim", "cc", "kld", "nss")
_TARGET = ("hit_rate", "first_hit_lead", "attention_mass", "box_share", "attention_ratio", "clips")

#: Every key :func:`explanation_metrics` may return (a key is absent where its inputs are; see :func:`describe`).
KEYS = (tuple(PREFIX + k for k in ("fixation_distance", "fixation_distance_px", "fixation_videos")) +
        tuple(PREFIX + k for k in _SALIENCY) + (PREFIX + "saliency_frames",) +
        tuple(f"{PREFIX}{role}_{k}" for role in ROLES.values() for k in _TARGET))


# --------------------------------------------------------------------------------------------------------------
# Per step, while playing
# --------------------------------------------------------------------------------------------------------------


def target_user(meta: dict, label: int) -> tuple[int | None, int]:
    """The row of ``meta["boxes"]`` (the road users in the simulator's order) of a clip's target and its role:
    a positive's hazard, a negative's near miss, ``(None, ROLE_NONE)`` where there is none or the clip has no boxes
    (real data).

    The synthetic generator (:func:`drive.data.synthetic.scene.simulate`) adds the near miss after every other
    road user and the hazard after the near miss, so the hazard is the last row and the near miss the last row of
    a video without a hazard; the video's events file says whether each exists (``event_frames``: -1 for none;
    a clip as generated, before it is written, has its own event steps instead).
    """
    boxes, frames = meta.get("boxes"), meta.get("event_frames")
    if frames is None and "onset" in meta:  # a clip as generated, not read back: its video is the clip
        frames = {name: -1 if meta.get(name) is None else int(meta[name]) for name in ("onset", "near_miss_onset")}
    if boxes is None or frames is None or np.asarray(boxes).ndim != 3:
        return None, ROLE_NONE
    users = np.asarray(boxes).shape[1]
    hazard = frames.get("onset", -1) >= 0  # the video holds a hazard (a negative row may be cut from it)
    if label == 1:
        return (users - 1, ROLE_HAZARD) if hazard and users else (None, ROLE_NONE)
    if frames.get("near_miss_onset", -1) < 0 or users < 1 + hazard:
        return None, ROLE_NONE
    return users - 1 - hazard, ROLE_NEAR_MISS


def box_mass(attention: np.ndarray, box, frame_size) -> tuple[float, float]:
    """(share of ``attention``'s mass inside ``box``, the box's share of the map's pixels).

    ``attention``: an (h, w) non-negative map covering the whole (H, W) = ``frame_size`` frame; ``box``:
    ``(x1, y1, x2, y2)`` in frame pixels. A map pixel (i, j) lies in the box when its centre, at frame pixel
    ``((j + 0.5) W / w, (i + 0.5) H / h)``, does, ``x1 <= x < x2`` and ``y1 <= y < y2`` (the boxes files'
    rule for the frame's own pixels). NaN mass for a map of no mass."""
    attention = np.clip(np.asarray(attention, np.float64), 0, None)
    h, w = attention.shape
    height, width = frame_size
    x1, y1, x2, y2 = (float(v) for v in box)
    cx = (np.arange(w) + 0.5) * width / w
    cy = (np.arange(h) + 0.5) * height / h
    inside = ((cy >= y1) & (cy < y2))[:, None] & ((cx >= x1) & (cx < x2))[None, :]
    total = attention.sum()
    mass = float(attention[inside].sum() / total) if total > 0 else math.nan
    return mass, float(inside.mean())


def step_saliency(pred: np.ndarray, gt: np.ndarray, fixation: np.ndarray | None = None) -> dict[str, float]:
    """SIM, CC and KL of a fused map ``pred`` against the ground-truth attention map ``gt`` (same shape), as
    DRIVE's ``main_test_RLsaliency.py`` computes them (its KL is pysaliency's ``MIT_KLDiv``, which adds 1e-6 to
    both maps), and NSS at the driver's fixation ``fixation`` ((x, y) in pixels of the maps, or None). NaN for
    what a frame does not define: an all-zero ground truth (every metric), a constant map, no fixation (NSS)."""
    out = dict.fromkeys(_SALIENCY, math.nan)
    pred = np.clip(np.asarray(pred, np.float64), 0, None)
    gt = np.asarray(gt, np.float64)
    if not np.all(np.isfinite(gt)) or not np.any(gt > 0) or not np.all(np.isfinite(pred)):
        return out
    out["sim"], out["cc"] = _sim(pred, gt), _cc(pred, gt)
    out["kld"] = kld(pred, np.clip(gt, 0, None), minimum_value=DRIVE_KLD_MINIMUM)
    if fixation is not None and np.all(np.isfinite(fixation)):
        out["nss"] = nss(pred, fixation_map_from_points(np.asarray(fixation, np.float64)[None], None, gt.shape))
    return out


# --------------------------------------------------------------------------------------------------------------
# From a dump
# --------------------------------------------------------------------------------------------------------------


def box_distance(points: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """Pixels from each point (..., 2) to its box (..., 4) ``(x1, y1, x2, y2)`` (broadcast): 0 inside, NaN for a
    NaN box. Example: (0, 0) to the box (3, 4, 9, 9) is 5."""
    points, boxes = np.asarray(points, np.float64), np.asarray(boxes, np.float64)
    x, y = points[..., 0], points[..., 1]
    with np.errstate(invalid="ignore"):
        dx = np.maximum(np.maximum(boxes[..., 0] - x, x - boxes[..., 2]), 0.0)
        dy = np.maximum(np.maximum(boxes[..., 1] - y, y - boxes[..., 3]), 0.0)
    return np.hypot(dx, dy)


def fovea_hits(fixations: np.ndarray, boxes: np.ndarray, radius: float) -> np.ndarray:
    """(T,) bool: at frame k, whether the fovea, centred where the agent chose at step k - 1 to look at frame k
    (``fixations[k - 1]``, pixels), lies within ``radius`` pixels of the target's box of frame k (``boxes[k]``,
    ``(x1, y1, x2, y2)``, NaN where the target is not visible): the box grown by the radius, corners rounded.
    Frame 0 is seen bottom-up only (no fixation yet): never a hit."""
    fixations, boxes = np.asarray(fixations, np.float64), np.asarray(boxes, np.float64)
    hits = np.zeros(len(boxes), bool)
    if len(boxes) < 2:
        return hits
    with np.errstate(invalid="ignore"):
        hits[1:] = box_distance(fixations[:-1], boxes[1:]) <= radius  # NaN (no box) compares False
    return hits


def _window(dump: dict, i: int) -> tuple[int, int] | None:
    """The frames [start, end) a clip's target is measured on, or None for a clip without a target: a positive's
    hazard from its onset to its accident, a negative's near miss from its onset to the clip's end."""
    role, length = int(dump["target_roles"][i]), int(dump["lengths"][i])
    onsets = dump.get("onsets") if role == ROLE_HAZARD else dump.get("near_miss_onsets")
    if role == ROLE_NONE or onsets is None or onsets[i] < 0:
        return None
    end = int(dump["toas"][i]) if role == ROLE_HAZARD else length
    return max(int(onsets[i]), 1), end  # frame 0 has no fixation


def _target_metrics(dump: dict, role: int) -> dict[str, float]:
    rates, leads, masses, shares = [], [], [], []
    for i in np.flatnonzero(np.asarray(dump["target_roles"]) == role):
        window = _window(dump, i)
        if window is None or window[0] >= window[1]:
            continue
        start, end = window
        hits = fovea_hits(dump["fixations"][i], dump["target_boxes"][i], float(dump["fovea_radius"][i]))[start:end]
        rates.append(float(hits.mean()))
        stays = np.flatnonzero(np.convolve(hits, np.ones(STAY, int), "valid") == STAY)
        fps = float(np.broadcast_to(dump["fps"], dump["labels"].shape)[i])
        leads.append((end - (start + int(stays[0]))) / fps if stays.size else 0.0)
        mass, share = dump["target_mass"][i][start:end], dump["target_share"][i][start:end]
        seen = np.isfinite(mass) & np.isfinite(share)
        if np.any(seen):
            masses.append(float(mass[seen].mean()))
            shares.append(float(share[seen].mean()))
    if not rates:
        return {}
    name = f"{PREFIX}{ROLES[role]}_"
    out = {name + "hit_rate": float(np.mean(rates)), name + "first_hit_lead": float(np.mean(leads)),
           name + "clips": len(rates)}
    if masses:
        out[name + "attention_mass"], out[name + "box_share"] = float(np.mean(masses)), float(np.mean(shares))
        if out[name + "box_share"] > 0:
            out[name + "attention_ratio"] = out[name + "attention_mass"] / out[name + "box_share"]
    return out


def explanation_metrics(dump: dict) -> dict[str, float]:
    """Every explanation metric a loaded score dump (:func:`drive.evaluation.dumps.load_dump`) allows, keyed
    ``explain_*`` (:data:`KEYS`); a metric whose inputs the dump lacks (no fixations, no ground-truth maps, no
    boxes: real data, or a dump written before these fields) is absent, never 0 or NaN. See :func:`describe`."""
    out: dict[str, float] = {}
    n = len(dump["labels"])
    if "fixations" in dump and "gt_fixations" in dump:
        clips = dict(scores=tuple(np.asarray(s, np.float64) for s in dump["scores"]),
                     labels=np.asarray(dump["labels"]), toas=np.asarray(dump["toas"]),
                     fps=np.broadcast_to(np.asarray(dump["fps"], np.float64), (n,)),
                     gt_mask=tuple(dump["gt_fixation_mask"]) if "gt_fixation_mask" in dump else None)
        pixels = _fixation_distance(_Clips(fixations=tuple(dump["fixations"]), gt_fixations=tuple(dump["gt_fixations"]),
                                           **clips), "corrected")
        if "fixation_distance" in pixels:
            out[PREFIX + "fixation_distance_px"] = pixels["fixation_distance"]
            out[PREFIX + "fixation_videos"] = pixels["n_fixation_videos"]
            if "frame_size" in dump:  # (x / W, y / H): the fixation reward's coordinates
                scale = [np.array([w, h], np.float64) for h, w in np.asarray(dump["frame_size"])]
                normalised = _fixation_distance(_Clips(
                    fixations=tuple(f / s for f, s in zip(dump["fixations"], scale, strict=True)),
                    gt_fixations=tuple(g / s for g, s in zip(dump["gt_fixations"], scale, strict=True)), **clips),
                    "corrected")
                out[PREFIX + "fixation_distance"] = normalised["fixation_distance"]
    if all(f"saliency_{m}" in dump for m in _SALIENCY):
        values = {m: np.concatenate([np.asarray(v, np.float64) for v in dump[f"saliency_{m}"]]) for m in _SALIENCY}
        for m, v in values.items():
            if np.any(np.isfinite(v)):
                out[PREFIX + m] = float(v[np.isfinite(v)].mean())
        if frames := int(np.any([np.isfinite(v) for v in values.values()], axis=0).sum()):
            out[PREFIX + "saliency_frames"] = frames  # the frames with a ground-truth map
    if all(k in dump for k in ("target_roles", "target_boxes", "target_mass", "target_share", "fovea_radius",
                               "fixations")):
        for role in ROLES:
            out.update(_target_metrics(dump, role))
    return out


def describe() -> str:
    """The written-out definitions of the explanation metrics (this function's docstring).

    Every key starts with ``explain_``. Fixations are the ones the state was foveated at: the agent's own under
    ``env.fixation_source=policy`` (the default), the source's otherwise (the drivers' replayed, the hazard
    oracle, the road ahead, a random walk; see the env's docs): at step t the point where frame t + 1 is looked
    at (``fixations[t]``, pixels of the frames as played), and the fused map of frame t is the one its state
    at step t is pooled from (bottom-up at frame 0, before any fixation).

    The paper's
    * ``explain_fixation_distance``: the mean Euclidean distance between the agent's fixation and the drivers'
      (the ground truth of the next frame, as the fixation reward compares them), in coordinates normalised by
      the frame, (x / W, y / H), letterbox padding included, as ``drive.env.rewards.fixation_reward`` measures it:
      per video over the steps whose ground truth is valid (``gt_fixation_mask``), then the mean over videos
      with at least one such step. Needs the dump's ``frame_size``.
    * ``explain_fixation_distance_px``: the same in input pixels, as the paper reports it: the ``corrected``
      protocol's ``fixation_distance``, the same computation. ``explain_fixation_videos`` counts the videos.
    * ``explain_sim``, ``explain_cc``, ``explain_kld``, ``explain_nss``: the fused map of each frame against the
      frame's ground-truth attention map, as DRIVE's ``main_test_RLsaliency.py`` compares them: the map is
      resized (bilinear) to the ground truth's resolution and both are cropped to the picture (the letterbox
      padding removed, as its ``padding_inv``); SIM, CC and KL (``drive.evaluation.saliency``, KL with DRIVE's
      ``minimum_value=1e-6``) per frame, then the mean over every test frame that has a non-zero ground-truth
      map; NSS (which DRIVE's script leaves out for want of binary fixations) at the driver's fixation point of
      the frame, over the frames that have one. A frame where a metric is undefined (a constant map) is left
      out of that metric's mean. ``explain_saliency_frames`` counts the frames with a ground-truth map (those
      where any of the four is defined). Absent where the split was
      played without its attention maps (DAD, CCD have none).

    Beyond the paper, from the simulator's truth (synthetic data: its ``boxes`` and events). A clip's target is
    the road user that causes a positive's accident (the hazard; keys ``explain_hazard_*``) or, in a negative,
    the near miss that makes the same manoeuvre but turns away (``explain_near_miss_*``); negatives without a
    near miss have no target. The window is the frames from the target's onset (the first frame of its
    manoeuvre, at least frame 1) to the accident, the accident frame excluded, for the hazard, and to the clip's
    end for the near miss. The fovea's radius is the foveation's Gaussian width, ``env.foveation_sigma``
    (``min(H, W) / 6`` by default), in frame pixels.
    * ``*_hit_rate``: per clip, the share of the window's frames at which the fovea (the fixation chosen at the
      step before, for this frame) lies within the radius of the target's box (the box grown by the radius, its
      corners rounded); a frame where the target is not visible is a miss; the mean over clips.
    * ``*_first_hit_lead``: per clip, the seconds from the first window frame at which the fovea lands on the
      target and stays for at least 2 frames (that frame and the next, both in the window) to the window's end
      (the accident; the clip's end for a near miss); a clip where it never does counts 0 s; the mean over clips.
    * ``*_attention_mass``: per clip, the mean over the window's frames where the target is visible of the share
      of the fused map's mass inside the target's box (a map pixel counts when its centre lies in the box); the
      mean over clips that have such a frame. ``*_box_share``: the same mean of the box's share of the frame,
      what a uniform map would put there. ``*_attention_ratio``: attention mass / box share (1: no more than a
      uniform map; absent when the box share is 0).
    * ``*_clips``: the clips with a non-empty window, over which these are averaged.

    Real data has no boxes: there the target metrics are absent (not 0, not NaN), and the others are computed
    all the same. So are the metrics of a dump that lacks their inputs (one written before these fields).
    """
    return inspect.cleandoc(describe.__doc__ or "")
