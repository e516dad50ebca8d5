"""Fixation sources: where the environment foveates the next frame (``EnvConfig.fixation_source``).

Under "policy" (the default) the environment looks where the agent's fixation action says, as DRIVE does. The
other sources replace that point, and only that point: the agent still outputs a fixation, its fixation reward
and fixation loss are still computed on its own action, but the top-down pass of the next frame is foveated at
the source's point instead, and that point is what the step reports as ``info["fixation"]`` (the agent's own
is ``info["policy_fixation"]``). So a run can keep a score learner and change only where its state looks.

None of the sources other than "policy" depends on the agent's actions: each gives a clip a fixed sequence of
points, one per step, computed when the clip is loaded (:func:`source_fixations`). Step t chooses where to look
at frame k = min(t + 1, T - 1), the frame whose ground truth the fixation reward compares the action with.

* "human": the drivers' fixation of frame k (the ground truth the fixation reward reads, ``Clip.fixations``
  where ``Clip.fixation_mask`` holds; the mask only, not ``fixation_supervision``'s indicator); where frame k
  has none, the previous step's point; the road ahead before the first.
* "hazard_oracle": the centre of the hazard's box in frame k, ((x1 + x2) / 2, (y1 + y2) / 2), from the hazard's
  onset on (k >= ``Clip.meta["onset"]``); the road ahead before it, on negatives and on clips without a hazard;
  after the onset, at a frame where the hazard is not visible, the previous step's point. The hazard is the
  road user that :func:`drive.evaluation.explanation.target_user` names (the last row of ``meta["boxes"]``).
* "road_ahead": the road ahead at every step (:func:`road_ahead`).
* "salient_peak": the highest peak of frame k's bottom-up saliency map (:func:`saliency_peaks`), the classic
  bottom-up gaze: look where the frame stands out most. It reads no ground truth, only the env's own bottom-up
  pass, so it is the one source besides the policy that real test clips allow; it is computed from the clip's
  bottom-up maps right after they are (:func:`source_fixations` with ``bottom_up``).
* "random_walk": from the road ahead, independent Gaussian steps of std ``EnvConfig.fixation_walk_step`` times
  the picture's width (x) and height (y), each point clipped to the picture; the steps are drawn from
  ``numpy.random.default_rng([seed, crc32(video_id)])``, so a clip's walk depends only on the seed and the clip
  (not on the batch it is played in or the clips before it) and repeats whenever the clip is replayed.

"human" and "hazard_oracle" are privileged: they read the ground truth of the frame about to be seen, which no
real test clip has (not available on real data). A clip without the truth they need (no driver fixations at
all for "human"; no boxes or events file for "hazard_oracle": real data) is refused when it is loaded, before
its saliency pass, with a message naming the clip; :func:`source_problems` says so before a run starts.
"""

from __future__ import annotations

import zlib
from collections.abc import Iterable

import numpy as np

from ..data import Clip

FIXATION_SOURCES = ("policy", "human", "hazard_oracle", "road_ahead", "random_walk", "salient_peak")
#: The sources that read ground truth no real test clip has.
PRIVILEGED_SOURCES = ("human", "hazard_oracle")


def content_box(clip: Clip) -> tuple[float, float, float, float]:
    """The picture inside the clip's frames, (top, left, rows, cols) pixels (the whole frame without letterbox)."""
    height, width = clip.size
    return tuple(float(v) for v in clip.meta.get("content_box", (0, 0, height, width)))


def road_ahead(box: tuple[float, float, float, float]) -> np.ndarray:
    """The road ahead, (x, y) pixels: the centre of the picture ``box`` = (top, left, rows, cols),
    ``(left + cols / 2, top + rows / 2)``.

    It is where the synthetic drivers look when nothing draws their eyes (``road_ahead = (W / 2, H / 2)`` in
    :func:`drive.data.synthetic.attention.observer_fixations`; a letterbox or resize maps that point to the
    picture's centre), and where the fixation action (0, 0) lands (:func:`drive.env.actions.action_to_fixation`).
    The synthetic horizon (``HORIZON = 0.45`` of the height, the vanishing point of the road) lies a little above
    it; the drivers' point is used because it is the one the ground-truth fixations rest on."""
    top, left, rows, cols = box
    return np.array([left + cols / 2, top + rows / 2], np.float64)


def hazard_row(clip: Clip) -> int | None:
    """The row of ``clip.meta["boxes"]`` of the clip's hazard, or None (a negative, a positive without a hazard,
    a clip without boxes or events). The rule of :func:`drive.evaluation.explanation.target_user` for a positive's
    hazard: the simulator adds it after every other road user, so it is the last row."""
    boxes = clip.meta.get("boxes")
    if clip.label != 1 or boxes is None or np.ndim(boxes) != 3 or clip.meta.get("onset") is None:
        return None
    users = np.shape(boxes)[1]
    return users - 1 if users else None


def truth_problem(source: str, clip: Clip) -> str | None:
    """Why ``clip`` cannot be played under ``source`` (it lacks the ground truth the source reads), or None."""
    if source == "human" and not np.any(clip.fixation_mask):
        return (f"env.fixation_source=human replays the drivers' fixations, but clip {clip.video_id} has none "
                "(DAD and CCD record no fixations); use another fixation source")
    if source == "hazard_oracle" and (clip.meta.get("boxes") is None or "onset" not in clip.meta):
        missing = " and ".join(n for n, ok in (("road-user boxes", clip.meta.get("boxes") is not None),
                                               ("events (the hazard's onset)", "onset" in clip.meta)) if not ok)
        return (f"env.fixation_source=hazard_oracle looks at the hazard's box from its onset on, but clip "
                f"{clip.video_id} has no {missing} (synthetic data only; privileged: not available on real "
                "data); use another fixation source")
    return None


def source_problems(config, clips: Iterable[Clip] = ()) -> list[str]:
    """What keeps ``config`` (an :class:`~drive.env.config.EnvConfig`) from playing under its fixation source: an
    unknown source, a negative walk step, and for each of ``clips`` the ground truth it lacks. One line each."""
    problems: list[str] = []
    source = config.fixation_source
    if source not in FIXATION_SOURCES:
        problems.append(f"env.fixation_source={source!r} is unknown; choose one of {', '.join(FIXATION_SOURCES)}")
        return problems
    if not config.fixation_walk_step >= 0:
        problems.append(f"env.fixation_walk_step={config.fixation_walk_step} must be >= 0 (a fraction of the "
                        "picture's width and height)")
    for clip in clips:
        if (problem := truth_problem(source, clip)) is not None:
            problems.append(problem)
    return problems


def walk_seed(seed: int, video_id: str) -> list[int]:
    """The seed sequence of a clip's random walk: the env's seed and a stable hash of the clip's id."""
    return [int(seed) & 0xFFFFFFFFFFFFFFFF, zlib.crc32(str(video_id).encode())]


def looked_frames(steps: int) -> np.ndarray:
    """(steps,) the frame each step chooses where to look at: k = min(t + 1, T - 1)."""
    return np.minimum(np.arange(steps) + 1, steps - 1)


def source_fixations(source: str, clip: Clip, seed: int = 0, walk_step: float = 0.05,
                     bottom_up: np.ndarray | None = None) -> np.ndarray | None:
    """(T, 2) float64 pixels: the point each step of ``clip`` foveates the next frame at under ``source`` (see the
    module's docstring); None for "policy" (the agent's action). "salient_peak" needs ``bottom_up``, the clip's
    (T, h, w) bottom-up maps. Raises ValueError for a clip that lacks
    the ground truth the source reads (:func:`truth_problem`) or an unknown source."""
    if source == "policy":
        return None
    if source not in FIXATION_SOURCES:
        raise ValueError(f"env.fixation_source={source!r} is unknown; choose one of {', '.join(FIXATION_SOURCES)}")
    if (problem := truth_problem(source, clip)) is not None:
        raise ValueError(problem)
    steps = clip.num_frames
    box = content_box(clip)
    ahead = road_ahead(box)
    out = np.empty((steps, 2), np.float64)
    nxt = looked_frames(steps)
    if source == "road_ahead":
        out[:] = ahead
    elif source == "salient_peak":
        if bottom_up is None or np.ndim(bottom_up) != 3 or len(bottom_up) != steps:
            raise ValueError(f"env.fixation_source=salient_peak needs the clip's (T={steps}, h, w) bottom-up maps, "
                             f"got {None if bottom_up is None else np.shape(bottom_up)}")
        for t, k in enumerate(nxt):
            out[t] = saliency_peaks(bottom_up[k], 1, clip.size, spacing=1.0)[0]  # one peak: no spacing
    elif source == "human":
        previous = ahead
        for t, k in enumerate(nxt):
            if clip.fixation_mask[k]:
                previous = np.asarray(clip.fixations[k], np.float64)
            out[t] = previous
    elif source == "hazard_oracle":
        row, previous = hazard_row(clip), ahead
        onset = clip.meta.get("onset")
        boxes = None if row is None else np.asarray(clip.meta["boxes"], np.float64)
        for t, k in enumerate(nxt):
            if boxes is not None and k >= onset and k < len(boxes) and boxes[k, row, 4] > 0:
                x1, y1, x2, y2 = boxes[k, row, :4]
                previous = np.array([(x1 + x2) / 2, (y1 + y2) / 2])
            out[t] = previous
    else:  # random_walk
        top, left, rows, cols = box
        low, high = np.array([left, top]), np.array([left + cols - 1, top + rows - 1])
        noise = np.random.default_rng(walk_seed(seed, clip.video_id)).standard_normal((steps, 2))
        point = ahead
        for t in range(steps):
            point = np.clip(point + noise[t] * walk_step * np.array([cols, rows]), low, high)
            out[t] = point
    return out


def saliency_peaks(saliency: np.ndarray, count: int, frame_size: tuple[int, int],
                   spacing: float) -> np.ndarray:
    """(count, 2) float64 pixels (x, y): the ``count`` highest peaks of a saliency map (h, w), each at least
    ``spacing`` frame pixels from the ones before it (greedy: the maximum, then the maximum of what lies outside
    the disks around the peaks so far). A cell (i, j) of the map stands for the frame point
    ((j + 0.5) W / w, (i + 0.5) H / h). Where fewer than ``count`` cells lie outside the disks, the last peak
    repeats. Example: a 2x4 map whose largest cells are (0, 3) then (1, 0), for a 20x40 frame and spacing 5:
    [[35, 5], [5, 15], ...]."""
    values = np.asarray(saliency, np.float64)
    if values.ndim != 2 or values.size == 0:
        raise ValueError(f"a saliency map must be (h, w) with at least one cell, got shape {values.shape}")
    if count < 1:
        raise ValueError(f"count must be >= 1, got {count}")
    height, width = frame_size
    rows, cols = values.shape
    ys = (np.arange(rows) + 0.5) * height / rows
    xs = (np.arange(cols) + 0.5) * width / cols
    grid_x, grid_y = np.meshgrid(xs, ys)
    free = np.ones_like(values, bool)
    peaks: list[np.ndarray] = []
    for _ in range(count):
        if not free.any():
            peaks.append(peaks[-1])
            continue
        flat = int(np.argmax(np.where(free, values, -np.inf)))
        i, j = divmod(flat, cols)
        point = np.array([xs[j], ys[i]])
        peaks.append(point)
        free[i, j] = False
        free &= (grid_x - point[0]) ** 2 + (grid_y - point[1]) ** 2 >= spacing**2
    return np.stack(peaks)


def view_candidates(bottom_up: np.ndarray, frame_size: tuple[int, int], box: tuple[float, float, float, float],
                    peaks: int, spacing: float) -> np.ndarray:
    """(1 + peaks, 2) float64 pixels: the candidate views of a frame that read no ground truth, the road ahead of
    the picture ``box`` (top, left, rows, cols), then the ``peaks`` highest peaks of its bottom-up map (h, w),
    ``spacing`` pixels apart (:func:`saliency_peaks`); ``peaks`` 0 gives the road ahead alone."""
    ahead = road_ahead(box)[None]
    if peaks == 0:
        return ahead
    return np.concatenate([ahead, saliency_peaks(bottom_up, peaks, frame_size, spacing)])
