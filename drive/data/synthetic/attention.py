"""Where simulated drivers look, and the saliency maps made from it.

Each observer fixates the road ahead or the lead vehicle, glances now and then at other road users, turns to
any road user that comes close to a collision course, and, in a positive clip, follows the hazard from a short
reaction time after it turns dangerous. Pursuit is smooth, with fixational jitter. The saliency map of a frame
is the blurred density of all observers' fixations; observer 0's fixations are the clip's ground truth.
"""

from __future__ import annotations

import numpy as np

from .scene import Scene, user_time_to_collision

ALERT_TTC = 2.5  # seconds: a road user closer than this to colliding draws the eye
PURSUIT_TIME = 0.08  # seconds: time constant of smooth pursuit


def observer_fixations(scene: Scene, boxes: np.ndarray, visible: np.ndarray, size: tuple[int, int],
                       jitter: float, rng: np.random.Generator, ttc: np.ndarray) -> np.ndarray:
    """(T, 2) fixation (x, y) in pixels of one observer."""
    h, w = size
    n, dt = scene.num_frames, 1.0 / scene.fps
    centres = np.stack([(boxes[..., 0] + boxes[..., 2]) / 2, boxes[..., 1] + 0.45 * (boxes[..., 3] - boxes[..., 1])],
                       axis=-1)  # (T, U, 2): a little above the middle of each box
    road_ahead = np.array([w / 2, 0.5 * h])
    reaction = rng.uniform(0.15, 0.4)
    glance_until, glance_target = -1.0, None
    targets = np.empty((n, 2))
    for k in range(n):
        t = k * dt
        target = road_ahead
        lead = [i for i, u in enumerate(scene.users) if visible[k, i] and abs(u.x[k]) < 1.5 and u.z[k] < 40]
        if lead:
            target = centres[k, min(lead, key=lambda i: scene.users[i].z[k])]
        if glance_target is not None and t < glance_until and visible[k, glance_target]:
            target = centres[k, glance_target]
        elif rng.random() < 0.6 * dt and visible[k].any():  # about one glance every 1.7 s
            glance_target = int(rng.choice(np.flatnonzero(visible[k])))
            glance_until = t + rng.uniform(0.25, 0.6)
        danger = np.where(visible[k], ttc[k], np.inf)
        if np.isfinite(danger).any() and danger.min() < ALERT_TTC:
            target = centres[k, int(np.argmin(danger))]
        if scene.hazard is not None and t >= scene.onset * dt + reaction and visible[k, scene.hazard]:
            target = centres[k, scene.hazard]
        targets[k] = target
    fix = np.empty((n, 2))
    gain = 1 - np.exp(-dt / PURSUIT_TIME)
    fix[0] = targets[0]
    for k in range(1, n):
        fix[k] = fix[k - 1] + gain * (targets[k] - fix[k - 1])
    fix += rng.normal(0, jitter * w, fix.shape)
    return np.stack([np.clip(fix[:, 0], 1, w - 1), np.clip(fix[:, 1], 1, h - 1)], axis=1).astype(np.float32)


def dropout_mask(n: int, rate: float, rng: np.random.Generator) -> np.ndarray:
    """(T,) bool, False in short runs (1-3 frames) so that about ``rate`` of the frames have no fixation."""
    mask = np.ones(n, bool)
    if rate <= 0:
        return mask
    starts = np.flatnonzero(rng.random(n) < rate / 2)
    for s in starts:
        mask[s:s + rng.integers(1, 4)] = False
    return mask


def gaussian_maps(points: np.ndarray, valid: np.ndarray, size: tuple[int, int], sigma: float) -> np.ndarray:
    """(T, H, W) sum of isotropic Gaussians at ``points`` (T, P, 2) where ``valid`` (T, P), max-normalised."""
    h, w = size
    cols, rows = np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32)
    points = points.astype(np.float32)
    gx = np.exp(-((cols[None, None, :] - points[..., 0:1]) ** 2) / np.float32(2 * sigma**2))  # (T, P, W)
    gy = np.exp(-((rows[None, None, :] - points[..., 1:2]) ** 2) / np.float32(2 * sigma**2))  # (T, P, H)
    maps = np.matmul((gy * valid[..., None]).transpose(0, 2, 1), gx).astype(np.float32)  # (T, H, W)
    peak = maps.reshape(len(maps), -1).max(axis=1)
    return maps / np.where(peak > 0, peak, 1.0)[:, None, None]


def attention(scene: Scene, boxes: np.ndarray, visible: np.ndarray, size: tuple[int, int], observers: int,
              jitter: float, dropout: float, sigma: float, rng: np.random.Generator):
    """Ground-truth fixations (T, 2), their mask (T,), saliency maps (T, H, W) and focus maps (T, H, W)."""
    ttc = user_time_to_collision(scene) if scene.users else np.full((scene.num_frames, 0), np.inf)
    fixations = np.stack([observer_fixations(scene, boxes, visible, size, jitter, rng, ttc)
                          for _ in range(max(1, observers))], axis=1)  # (T, P, 2)
    valid = np.stack([dropout_mask(scene.num_frames, dropout, rng) for _ in range(fixations.shape[1])], axis=1)
    sigma_px = sigma * size[1]
    saliency = gaussian_maps(fixations, valid, size, sigma_px)
    focus = gaussian_maps(fixations[:, :1], valid[:, :1], size, 0.6 * sigma_px)
    return fixations[:, 0], valid[:, 0], saliency, focus
