"""What the simulator knows about a clip beyond its pictures: event frames and per-frame kinematics.

* **Events** (source frames, None for none): ``onset``, the frame at which the hazard turns onto its collision
  course (``Scene.onset``); ``cue``, the first frame at or after the onset at which the hazard is *visible*;
  and the same two for the near miss, whose manoeuvre looks like a hazard's but turns away
  (``near_miss_onset``, ``near_miss_cue``). Visible means at least ``MIN_VISIBLE_PIXELS`` pixels of the road
  user's box show in the frame, unoccluded by nearer road users (:func:`~.render.visible_pixels`).
* **Kinematics**: a (T, ``KINEMATICS_WIDTH``) float32 row per frame for perfect-perception models: the ego's
  speed, then ``KINEMATIC_USERS`` road users ranked nearest to a collision first (then visible, then near),
  each as ``KINEMATIC_USER_COLUMNS`` (relative position and velocity, time to collision, visibility), zeros
  where fewer road users exist. Columns are documented in data/README.md.

Neither draws random numbers: adding them leaves every generated frame unchanged.
"""

from __future__ import annotations

import numpy as np

from ..base import KINEMATIC_USER_COLUMNS, KINEMATIC_USERS, KINEMATICS_WIDTH, format_events
from .scene import TTC_HORIZON, Scene

__all__ = ["event_frames", "format_events", "kinematics"]


def _first_visible(visible: np.ndarray, user: int | None, onset: int | None) -> int | None:
    if user is None or onset is None:
        return None
    seen = np.flatnonzero(visible[onset:, user])
    return int(onset + seen[0]) if len(seen) else None


def event_frames(scene: Scene, visible: np.ndarray) -> dict[str, int | None]:
    """``onset``, ``cue``, ``near_miss_onset`` and ``near_miss_cue`` in frames of the clip (None: none), from
    the (T, U) visibility of :func:`~.render.visible_mask`."""
    return {
        "onset": scene.onset,
        "cue": _first_visible(visible, scene.hazard, scene.onset),
        "near_miss_onset": scene.near_miss_onset,
        "near_miss_cue": _first_visible(visible, scene.near_miss, scene.near_miss_onset),
    }


def kinematics(scene: Scene, ttc: np.ndarray, visible: np.ndarray) -> np.ndarray:
    """(T, ``KINEMATICS_WIDTH``) float32: per frame, the ego's speed (m/s), then for the ``KINEMATIC_USERS``
    road users nearest to a collision (finite time to collision first, smallest first; then the visible ones,
    then the rest, each by distance from the camera) ``present`` (1), ``x``, ``z`` (m, lateral right and
    forward of the camera), ``vx``, ``vz`` (m/s relative to the ego; central differences, as the time to
    collision uses), ``ttc`` (s, ``TTC_HORIZON`` where none), ``on_course`` (1 where the time to collision is
    finite) and ``visible`` (1 where the user shows at least ``MIN_VISIBLE_PIXELS`` pixels). Empty slots are
    all zero.

    ``ttc`` is :func:`~.scene.user_time_to_collision` (T, U) and ``visible`` the (T, U) visibility.
    """
    n, dt = scene.num_frames, 1.0 / scene.fps
    out = np.zeros((n, KINEMATICS_WIDTH), np.float32)
    out[:, 0] = scene.ego_speed
    if not scene.users:
        return out
    x = np.stack([u.x for u in scene.users], axis=1)  # (T, U)
    z = np.stack([u.z for u in scene.users], axis=1)
    vx = np.stack([np.gradient(u.x, dt) for u in scene.users], axis=1)
    vz = np.stack([np.gradient(u.z, dt) for u in scene.users], axis=1)
    on_course = np.isfinite(ttc)
    # Rank: on a collision course first, by time to collision; then visible before hidden, each by distance
    # (np.lexsort sorts by its last key first).
    keys = (np.hypot(x, z), ~visible, np.where(on_course, ttc, np.inf), ~on_course)
    rank = np.lexsort(keys, axis=1)[:, :KINEMATIC_USERS]
    rows = np.arange(n)[:, None]
    slots = np.stack([np.ones(rank.shape), x[rows, rank], z[rows, rank], vx[rows, rank], vz[rows, rank],
                      np.where(on_course, np.minimum(ttc, TTC_HORIZON), TTC_HORIZON)[rows, rank],
                      on_course[rows, rank], visible[rows, rank]], axis=-1)  # (T, K', columns)
    width = len(KINEMATIC_USER_COLUMNS)
    out[:, 1:1 + slots.shape[1] * width] = slots.reshape(n, -1)
    return out
