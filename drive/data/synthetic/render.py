"""Draw a :class:`~drive.data.synthetic.scene.Scene` as dashcam frames with a pinhole camera.

The camera sits ``CAMERA_HEIGHT`` metres above the road looking along it; a ground point (x, z) projects to
column ``cx + f * x / z`` and row ``horizon + f * CAMERA_HEIGHT / z``. Road users are shaded boxes whose size
follows depth. After the collision the picture shakes, flashes and shows a cracked windscreen.

:func:`visible_pixels` counts, per frame and road user, the pixels of the user's box that the frame shows
(inside the frame, not covered by a nearer user's box); a user is *visible* with at least
``MIN_VISIBLE_PIXELS`` of them (:func:`visible_mask`), the definition of the cue frame and of the kinematics'
visible flag.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..base import BOX_CLASSES, BOX_WIDTH
from .scene import RoadUser, Scene

CAMERA_HEIGHT = 1.3
FOCAL = 0.72  # focal length as a fraction of the frame width (about 70 degrees horizontal field of view)
HORIZON = 0.45  # horizon row as a fraction of the frame height
NEAR, FAR = 0.9, 140.0
SHIFT = 4  # sub-pixel bits for OpenCV's polygon drawing
DASH_PERIOD, DASH_LENGTH = 9.0, 3.0
MIN_VISIBLE_PIXELS = 16  # a road user with fewer unoccluded pixels of its box in the frame is not visible


@dataclass
class Camera:
    height: int
    width: int
    horizon: float  # row of the horizon in this frame (it bobs and shakes)
    dx: float = 0.0  # horizontal shake in pixels

    @property
    def focal(self) -> float:
        return FOCAL * self.width

    def project(self, x: np.ndarray | float, z: np.ndarray | float, y: float = 0.0) -> tuple:
        """Column and row of a point at lateral x, depth z and height y above the road (metres)."""
        z = np.maximum(z, 1e-3)
        u = self.width / 2 + self.dx + self.focal * np.asarray(x) / z
        v = self.horizon + self.focal * (CAMERA_HEIGHT - y) / z
        return u, v


def _poly(img: np.ndarray, points, colour) -> None:
    pts = np.round(np.asarray(points, np.float64) * (1 << SHIFT)).astype(np.int32)
    cv2.fillPoly(img, [pts], tuple(float(c) for c in colour), cv2.LINE_AA, SHIFT)


def _rect(img: np.ndarray, u0, v0, u1, v1, colour) -> None:
    _poly(img, [(u0, v0), (u1, v0), (u1, v1), (u0, v1)], colour)


def _ground_strip(img, cam: Camera, x0, x1, z0, z1, colour) -> None:
    z0, z1 = max(z0, NEAR), min(z1, FAR)
    if z1 <= z0:
        return
    (ua, va), (ub, _), (uc, vc), (ud, _) = (cam.project(x0, z0), cam.project(x1, z0),
                                            cam.project(x1, z1), cam.project(x0, z1))
    _poly(img, [(ua, va), (ub, va), (uc, vc), (ud, vc)], colour)


def draw_background(img: np.ndarray, cam: Camera, scene: Scene, k: int) -> None:
    h, w = img.shape[:2]
    style = scene.style
    horizon = int(np.clip(cam.horizon, 0, h - 1))
    rows = np.linspace(0.0, 1.0, max(horizon, 1))[:, None]
    img[:horizon] = (style["sky"] * (0.75 + 0.25 * rows) + 40 * rows)[:, None, :].clip(0, 255)
    img[horizon:] = style["grass"]
    # A distant tree line along the horizon.
    cols = np.linspace(0, w, 48)
    band = (0.04 + 0.02 * np.sin(cols / w * 17 + style["bob"] * 9)) * h
    outline = np.concatenate([np.stack([cols, cam.horizon - band], 1), [(w, cam.horizon + 1), (0, cam.horizon + 1)]])
    _poly(img, outline, style["grass"] * 0.55)
    road = style["road"]
    _ground_strip(img, cam, -5.4, 5.4, NEAR, FAR, (road, road, road * 1.02))
    _ground_strip(img, cam, 5.4, 7.6, NEAR, FAR, (150, 145, 135))  # sidewalks
    _ground_strip(img, cam, -7.6, -5.4, NEAR, FAR, (150, 145, 135))
    for x in (-5.25, 5.25):  # solid edge lines
        _ground_strip(img, cam, x - 0.08, x + 0.08, NEAR, FAR, (225, 225, 225))
    _ground_strip(img, cam, -1.87, -1.71, NEAR, FAR, (220, 190, 60))  # centre line (oncoming side)
    odometer = scene.odometer[k] + style["dash_phase"]
    first = -(odometer % DASH_PERIOD)
    for z0 in np.arange(first, 80.0, DASH_PERIOD):  # dashed lane line: flows toward the camera
        _ground_strip(img, cam, 1.67, 1.83, z0, z0 + DASH_LENGTH, (235, 235, 235))
    for spacing, draw in ((style["pole_spacing"], _pole), (style["tree_spacing"], _tree)):
        start = -(scene.odometer[k] % spacing)
        for i, z in enumerate(np.arange(start, 120.0, spacing)[::-1]):
            if z > NEAR + 0.5:
                draw(img, cam, z, i)


def _pole(img, cam: Camera, z: float, i: int) -> None:
    for side in (-1, 1):
        u0, v0 = cam.project(side * 8.0 - 0.1, z)
        u1, v1 = cam.project(side * 8.0 + 0.1, z, 5.0)
        _rect(img, u0, v1, u1, v0, (110, 110, 115))


def _tree(img, cam: Camera, z: float, i: int) -> None:
    side = 1 if i % 2 else -1
    x = side * (10.0 + (i % 3))
    u0, v0 = cam.project(x - 0.2, z)
    u1, v1 = cam.project(x + 0.2, z, 3.0)
    _rect(img, u0, v1, u1, v0, (80, 60, 40))
    uc, vc = cam.project(x, z, 4.2)
    radius = cam.focal * 1.8 / z
    cv2.circle(img, (int(uc), int(vc)), max(1, int(radius)), (40, 100 + 10 * (i % 3), 45), -1, cv2.LINE_AA)


def user_box(cam: Camera, user: RoadUser, k: int) -> tuple[float, float, float, float]:
    """(u0, v0, u1, v1) pixel box of a road user at frame k."""
    x, z = user.x[k], user.z[k]
    u0, v1 = cam.project(x - user.width / 2, z)
    u1, v0 = cam.project(x + user.width / 2, z, user.height)
    return u0, v0, u1, v1


def draw_user(img: np.ndarray, cam: Camera, user: RoadUser, k: int, light: float) -> None:
    u0, v0, u1, v1 = user_box(cam, user, k)
    bw, bh = u1 - u0, v1 - v0
    shadow = (20, 20, 22)
    _poly(img, [(u0 - 0.05 * bw, v1), (u1 + 0.05 * bw, v1), (u1, v1 + 0.06 * bh), (u0, v1 + 0.06 * bh)], shadow)
    colour = user.colour
    if user.kind == "pedestrian":
        legs = 0.45 * bh
        swing = 0.12 * bw * np.sin(k * 0.9)
        _rect(img, u0 + 0.15 * bw + swing, v1 - legs, u0 + 0.45 * bw + swing, v1, (40, 40, 60))
        _rect(img, u1 - 0.45 * bw - swing, v1 - legs, u1 - 0.15 * bw - swing, v1, (40, 40, 60))
        _rect(img, u0, v0 + 0.18 * bh, u1, v1 - legs, colour)
        centre = (int(round((u0 + u1) / 2)), int(round(v0 + 0.09 * bh)))
        cv2.circle(img, centre, max(1, int(0.09 * bh)), (205, 170, 140), -1, cv2.LINE_AA)
        return
    _rect(img, u0, v0, u1, v1, colour)
    _rect(img, u0, v1 - 0.2 * bh, u1, v1, colour * 0.45)  # bumper and shade under the body
    _rect(img, u0 + 0.02 * bw, v1 - 0.08 * bh, u0 + 0.18 * bw, v1 + 0.03 * bh, (15, 15, 15))  # wheels
    _rect(img, u1 - 0.18 * bw, v1 - 0.08 * bh, u1 - 0.02 * bw, v1 + 0.03 * bh, (15, 15, 15))
    if user.kind == "car":
        _rect(img, u0 + 0.12 * bw, v0 + 0.08 * bh, u1 - 0.12 * bw, v0 + 0.4 * bh, (70, 85, 100))  # window
    lamp_top, lamp_bottom = v0 + 0.5 * bh, v0 + 0.62 * bh
    if user.facing == "rear":
        lit = user.brake[k]
        lamp = (255, 40, 30) if lit else (140, 20, 20)
        grow = 0.04 * bw if lit else 0.0
        _rect(img, u0 + 0.04 * bw, lamp_top - grow, u0 + 0.2 * bw + grow, lamp_bottom, lamp)
        _rect(img, u1 - 0.2 * bw - grow, lamp_top - grow, u1 - 0.04 * bw, lamp_bottom, lamp)
    else:
        _rect(img, u0 + 0.05 * bw, lamp_top, u0 + 0.22 * bw, lamp_bottom, (255, 250, 215))  # headlights
        _rect(img, u1 - 0.22 * bw, lamp_top, u1 - 0.05 * bw, lamp_bottom, (255, 250, 215))
        _rect(img, u0 + 0.3 * bw, lamp_top, u1 - 0.3 * bw, lamp_bottom, colour * 0.3)  # grille


def crash_overlay(img: np.ndarray, since: float, rng: np.random.Generator, cracks: list) -> np.ndarray:
    """Flash and cracked windscreen ``since`` seconds after the collision."""
    h, w = img.shape[:2]
    if not cracks:
        centre = (rng.uniform(0.3, 0.7) * w, rng.uniform(0.3, 0.7) * h)
        for angle in rng.uniform(0, 2 * np.pi, 9):
            length = rng.uniform(0.3, 0.8) * w
            cracks.append((centre, (centre[0] + length * np.cos(angle), centre[1] + length * np.sin(angle))))
    for a, b in cracks:
        cv2.line(img, (int(a[0]), int(a[1])), (int(b[0]), int(b[1])), (235, 235, 240), max(1, w // 200),
                 cv2.LINE_AA)
    flash = 0.85 * np.exp(-since / 0.25)
    return img * (1 - flash) + 255 * flash


@dataclass
class SceneGeometry:
    """Where the camera points and where every road user lands in each frame of a clip (no pixels drawn).

    Attributes:
        cameras: one :class:`Camera` per frame (its horizon bobs; after a collision it shakes).
        boxes: (T, U, 4) float32 pixel boxes (u0, v0, u1, v1) of the road users in scene order, unclipped.
        drawn: (T, U) bool, True where the renderer draws the user (between ``NEAR`` and ``FAR`` and
            overlapping the frame).
    """

    cameras: list[Camera]
    boxes: np.ndarray
    drawn: np.ndarray


def scene_geometry(scene: Scene, size: tuple[int, int], rng: np.random.Generator) -> SceneGeometry:
    """The camera track and the road users' boxes of a clip of frame ``size`` = (H, W) pixels.

    The post-collision shake of a positive is this clip's first draw from ``rng`` after the simulation (and the
    only one made here), so a simulation followed by this call reproduces a generated clip's boxes without
    rendering a frame. :func:`render` calls it.
    """
    h, w = size
    n = scene.num_frames
    t = np.arange(n) / scene.fps
    bob = 0.004 * h * np.sin(2 * np.pi * (1.3 * t + scene.style["bob"]))
    shake = np.zeros((n, 2))
    if scene.toa is not None:
        after = t > t[scene.toa]
        decay = np.exp(-(t - t[scene.toa]) / 0.6)[:, None]
        shake = np.where(after[:, None], rng.normal(0, 0.03, (n, 2)) * decay * [w, h], 0.0)
    cameras = [Camera(h, w, HORIZON * h + bob[k] + shake[k, 1], shake[k, 0]) for k in range(n)]
    boxes = np.zeros((n, len(scene.users), 4), np.float32)
    drawn = np.zeros((n, len(scene.users)), bool)
    for k, cam in enumerate(cameras):
        for i, user in enumerate(scene.users):
            boxes[k, i] = user_box(cam, user, k)
            u0, v0, u1, v1 = boxes[k, i]
            drawn[k, i] = NEAR < user.z[k] < FAR and u1 > 0 and u0 < w and v1 > 0 and v0 < h
    return SceneGeometry(cameras, boxes, drawn)


def render(scene: Scene, size: tuple[int, int], noise: float, rng: np.random.Generator):
    """Frames (T, H, W, 3) uint8 RGB, the road users' pixel boxes (T, U, 4) and their visibility (T, U)."""
    geometry = scene_geometry(scene, size, rng)
    h, w = size
    n = scene.num_frames
    frames = np.empty((n, h, w, 3), np.uint8)
    t = np.arange(n) / scene.fps
    cracks: list = []
    for k, cam in enumerate(geometry.cameras):
        img = np.zeros((h, w, 3), np.float32)
        draw_background(img, cam, scene, k)
        for i in sorted(range(len(scene.users)), key=lambda i: -scene.users[i].z[k]):  # far to near
            if geometry.drawn[k, i]:
                draw_user(img, cam, scene.users[i], k, scene.style["light"])
        img *= scene.style["light"]
        if scene.toa is not None and k >= scene.toa:
            img = crash_overlay(img, t[k] - t[scene.toa], rng, cracks)
        if noise > 0:
            img += noise * rng.standard_normal(img.shape, dtype=np.float32)
        frames[k] = np.clip(img, 0, 255).astype(np.uint8)
    return frames, geometry.boxes, geometry.drawn


def _pixel_span(a: float, b: float, limit: int) -> tuple[int, int]:
    """Pixel indices ``[first, stop)`` whose centres (integer coordinates, as OpenCV draws) lie in [a, b)."""
    return int(np.clip(np.ceil(a), 0, limit)), int(np.clip(np.ceil(b), 0, limit))


def visible_pixels(scene: Scene, boxes: np.ndarray, drawn: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """(T, U) int32: how many pixels of each road user's box frame k shows, from :func:`render`'s boxes and
    drawn flags (its ``visible``).

    Pixel (row r, column c) has its centre at (c, r); a box (u0, v0, u1, v1) covers it when u0 <= c < u1 and
    v0 <= r < v1. A road user's pixels are those of the frame its box covers and no box drawn after it covers
    (the renderer paints the drawn users from far to near, so nearer users occlude farther ones). A user the
    renderer does not draw (closer than ``NEAR``, beyond ``FAR``, or out of the frame) has 0. Uses no random
    numbers: the frames are unchanged.
    """
    h, w = size
    n, count = drawn.shape
    pixels = np.zeros((n, count), np.int32)
    owner = np.empty((h, w), np.int32)
    for k in range(n):
        owner.fill(count)  # "no road user"
        for i in sorted(range(count), key=lambda i: -scene.users[i].z[k]):  # the renderer's order
            if drawn[k, i]:
                u0, v0, u1, v1 = boxes[k, i]
                (c0, c1), (r0, r1) = _pixel_span(u0, u1, w), _pixel_span(v0, v1, h)
                owner[r0:r1, c0:c1] = i
        pixels[k] = np.bincount(owner.ravel(), minlength=count + 1)[:count]
    return pixels


def visible_mask(pixels: np.ndarray) -> np.ndarray:
    """(T, U) bool: a road user is visible in a frame when it shows at least ``MIN_VISIBLE_PIXELS`` pixels."""
    return pixels >= MIN_VISIBLE_PIXELS


def ground_truth_boxes(scene: Scene, boxes: np.ndarray, visible: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """(T, U, ``BOX_WIDTH``) float32 ground-truth detections of the road users in scene order, one row per frame:
    x1, y1, x2, y2 in pixels of the (H, W) = ``size`` frame (the renderer's box clipped to [0, W] x [0, H]), a
    score of 1 and the class id (``BOX_CLASSES``: 1 car, 2 truck, 3 pedestrian) where the user is ``visible``
    ((T, U) bool of :func:`visible_mask`); all six columns 0 where it is not. Uses no random numbers."""
    h, w = size
    n, count = visible.shape
    out = np.zeros((n, count, BOX_WIDTH), np.float32)
    ids = {name: number for number, name in BOX_CLASSES.items()}
    out[..., 0] = np.clip(boxes[..., 0], 0, w)
    out[..., 1] = np.clip(boxes[..., 1], 0, h)
    out[..., 2] = np.clip(boxes[..., 2], 0, w)
    out[..., 3] = np.clip(boxes[..., 3], 0, h)
    out[..., 4] = 1.0
    out[..., 5] = np.array([ids[user.kind] for user in scene.users], np.float32)
    out[~visible] = 0.0
    return out
