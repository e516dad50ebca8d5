"""The world of a synthetic clip: the ego vehicle and the road users, as trajectories in metres.

Coordinates are relative to the ego camera: ``x`` lateral (metres, right positive, ego lane centred on 0),
``z`` forward distance (metres). The road has three lanes 3.5 m wide: oncoming traffic at x = -3.5, the ego
lane at 0, same-direction traffic at +3.5; sidewalks lie beyond |x| = 5.5.

A positive clip has one *hazard* that turns onto a collision course ``lead_time`` seconds before the
collision and reaches the ego's front bumper at the accident frame; the ego then stops. Near misses use the
same manoeuvres but turn away, stop short or pass at a safe distance, so "something large approaches" does not
separate the classes: only the collision course does.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import SceneConfig

LANE = 3.5
EGO_WIDTH = 1.8
CONTACT_Z = 2.2  # distance from the camera to the front bumper: a road user this close in the lane has hit
SIDEWALK_X = 6.4
HAZARD_KINDS = ("cut_in", "braking", "pedestrian", "oncoming")
TTC_HORIZON = 10.0  # seconds; longer times to collision count as none (inf)

VEHICLE_COLOURS = np.array([
    (200, 40, 40), (40, 80, 190), (230, 230, 230), (35, 35, 35), (150, 150, 160), (210, 170, 40),
    (60, 140, 70), (120, 60, 140), (240, 120, 30), (90, 50, 30),
], dtype=np.float32)
CLOTHES = np.array([(200, 50, 50), (40, 60, 160), (230, 200, 60), (30, 30, 30), (90, 160, 90)], np.float32)


@dataclass
class RoadUser:
    """One road user's appearance and trajectory over the T frames of a clip."""

    kind: str  # "car", "truck" or "pedestrian"
    role: str  # "traffic", "oncoming", "hazard" or "near_miss"
    width: float  # metres
    height: float  # metres
    colour: np.ndarray  # RGB 0..255
    facing: str  # "rear" (same direction) or "front" (oncoming)
    x: np.ndarray  # (T,) metres
    z: np.ndarray  # (T,) metres
    brake: np.ndarray  # (T,) bool, brake lights on

    @property
    def corridor(self) -> float:
        """Half-width of lateral overlap with the ego (metres)."""
        return (EGO_WIDTH + self.width) / 2


@dataclass
class Scene:
    """Everything the renderer and the attention model need for one clip."""

    fps: float
    ego_speed: np.ndarray  # (T,) m/s
    odometer: np.ndarray  # (T,) metres travelled, drives the flow of lane markings and roadside objects
    users: list[RoadUser]
    label: int
    toa: int | None  # frame of the collision
    hazard: int | None  # index into users of the hazard
    onset: int | None  # frame at which the hazard turns onto its collision course
    style: dict  # per-clip appearance: sky, grass, light, roadside spacing
    near_miss: int | None = None  # index into users of the near miss
    near_miss_onset: int | None = None  # first frame of the near miss's manoeuvre (it heads for the ego)

    @property
    def num_frames(self) -> int:
        return len(self.ego_speed)


def smoothstep(u: np.ndarray) -> np.ndarray:
    u = np.clip(u, 0.0, 1.0)
    return u * u * (3 - 2 * u)


def integrate(speed: np.ndarray, dt: float) -> np.ndarray:
    """Positions from speeds, starting at 0 (left Riemann sum: position[k] = sum of speed[:k] * dt)."""
    return np.concatenate([[0.0], np.cumsum(speed[:-1]) * dt])


def _vehicle(rng: np.random.Generator, role: str, facing: str, x, z, brake=None) -> RoadUser:
    truck = rng.random() < 0.2
    width, height = (2.4, rng.uniform(2.8, 3.4)) if truck else (rng.uniform(1.7, 1.95), rng.uniform(1.4, 1.7))
    colour = VEHICLE_COLOURS[rng.integers(len(VEHICLE_COLOURS))] * rng.uniform(0.8, 1.1)
    brake = np.zeros(len(x), bool) if brake is None else brake
    return RoadUser("truck" if truck else "car", role, width, height, np.clip(colour, 0, 255), facing,
                    np.asarray(x, float), np.asarray(z, float), brake)


def _pedestrian(rng: np.random.Generator, role: str, x, z) -> RoadUser:
    colour = CLOTHES[rng.integers(len(CLOTHES))]
    return RoadUser("pedestrian", role, 0.55, rng.uniform(1.55, 1.85), colour, "front",
                    np.asarray(x, float), np.asarray(z, float), np.zeros(len(x), bool))


def _braking(z: np.ndarray, dt: float) -> np.ndarray:
    """Brake lights follow the vehicle's own deceleration relative to the ego (closing faster)."""
    return np.gradient(z, dt) < -1.5


# Ordinary traffic. Each returns relative trajectories given the ego odometer s (world z = s + relative z).

def lead_vehicle(rng, t, s, v0):
    z_world = rng.uniform(14, 30) + v0 * t + rng.uniform(0, 3) * np.sin(rng.uniform(0.2, 0.6) * t + rng.uniform(0, 6))
    z = z_world - s
    x = rng.normal(0, 0.1) + 0.1 * np.sin(rng.uniform(0.3, 0.8) * t)
    return _vehicle(rng, "traffic", "rear", x, z, _braking(z, t[1] - t[0]))


def side_vehicle(rng, t, s, v0):
    z = rng.uniform(-5, 55) + (v0 + rng.uniform(-4, 4)) * t - s
    x = LANE + rng.normal(0, 0.15) + 0.1 * np.sin(rng.uniform(0.3, 0.8) * t)
    return _vehicle(rng, "traffic", "rear", x, z)


def oncoming_vehicle(rng, t, s, v0):
    z = rng.uniform(30, 110) - rng.uniform(8, 14) * t - s
    x = -LANE + rng.normal(0, 0.15) + 0.1 * np.sin(rng.uniform(0.3, 0.8) * t)
    return _vehicle(rng, "oncoming", "front", x, z)


def sidewalk_pedestrian(rng, t, s, v0):
    side = rng.choice([-1.0, 1.0])
    z = rng.uniform(5, 60) + rng.choice([-1, 1]) * rng.uniform(0.8, 1.5) * t - s
    x = side * (SIDEWALK_X + rng.uniform(-0.4, 0.6)) + 0.05 * np.sin(3 * t)
    return _pedestrian(rng, "traffic", x, z)


# Manoeuvres. A manoeuvre is planned relative to the ego over [onset, end] (u goes 0 -> 1); `collide`
# chooses whether it ends on the ego's front bumper or turns away. Outside the window the road user drives on
# in the world (or, after a collision, stays stuck to the ego).

def _manoeuvre(rng, kind: str, t, s, v0, t_on: float, lead: float, collide: bool) -> RoadUser:
    u = (t - t_on) / lead
    before = u < 0
    x_end = rng.uniform(-0.3, 0.3) if collide else 0.0
    if kind == "cut_in" or kind == "braking":
        x_on = LANE + rng.normal(0, 0.1) if kind == "cut_in" else rng.normal(0, 0.1)
        z_on = rng.uniform(9, 18) if kind == "cut_in" else rng.uniform(11, 22)
        v_before = rng.uniform(-1.5, 0.5)  # relative speed before the onset
        if collide:
            z_end, lateral_end = CONTACT_Z, x_end
        elif kind == "cut_in" and rng.random() < 0.5:
            z_end, lateral_end = rng.uniform(8, 12), 0.0  # a safe merge: it ends up ahead, in our lane
        else:  # stops short (braking) or aborts half-way (cut-in)
            z_end = rng.uniform(4.0, 7.0)
            lateral_end = rng.uniform(2.5, 2.9) if kind == "cut_in" else x_on
        z = np.where(before, z_on + v_before * (t - t_on), z_on + (z_end - z_on) * np.clip(u, 0, 1) ** 1.6)
        x = np.where(before, x_on, x_on + (lateral_end - x_on) * smoothstep(1.3 * u))
        if not collide:  # afterwards: pull away (relative speed grows) and, if aborted, return to its lane
            after = u > 1
            z = np.where(after, z_end + 0.9 * (t - t_on - lead) ** 2 + 1.5 * (t - t_on - lead), z)
            if kind == "cut_in" and lateral_end > 1:
                x = np.where(after, lateral_end + (x_on - lateral_end) * smoothstep(t - t_on - lead), x)
        user = _vehicle(rng, "hazard" if collide else "near_miss", "rear", x, z)
        user.brake = (u >= 0) & (u <= 1.0) if kind == "braking" else _braking(z, t[1] - t[0])
        return user
    if kind == "oncoming":
        closing = v0 + rng.uniform(6, 12)
        x_on = -LANE + rng.normal(0, 0.1)
        lateral_end = x_end if collide else -rng.uniform(2.5, 2.9)
        z = CONTACT_Z + closing * (t_on + lead - t)
        x = x_on + (lateral_end - x_on) * smoothstep(1.2 * u)
        if not collide:
            x = np.where(u > 1, lateral_end + (x_on - lateral_end) * smoothstep(2 * (u - 1)), x)
        return _vehicle(rng, "hazard" if collide else "near_miss", "front", x, z)
    # A pedestrian steps off the sidewalk and crosses at a steady pace; it stands still along the road, so it
    # approaches at the ego's speed. A near miss stops at the road's edge or crosses far enough ahead.
    side = rng.choice([-1.0, 1.0])
    x_on = side * SIDEWALK_X
    crossing_beyond = False
    if collide:
        z_end, lateral_end = CONTACT_Z, x_end
    elif rng.random() < 0.5:
        z_end, lateral_end = CONTACT_Z + 0.5, side * rng.uniform(4.2, 4.8)
    else:
        z_end, lateral_end, crossing_beyond = CONTACT_Z + v0 * rng.uniform(1.3, 2.0), 0.0, True
    z_world_end = s[np.searchsorted(t, t_on + lead).clip(0, len(t) - 1)] + z_end
    z = z_world_end - s
    progress = np.clip(u, 0, None if crossing_beyond else 1)
    x = np.clip(x_on + (lateral_end - x_on) * progress, -SIDEWALK_X, SIDEWALK_X)
    return _pedestrian(rng, "hazard" if collide else "near_miss", x, z)


def simulate(rng: np.random.Generator, cfg: SceneConfig, num_frames: int, fps: float, label: int,
             toa: int | None = None) -> Scene:
    """Draw one clip's world. Positives need ``toa`` (the collision frame); negatives have none."""
    if (toa is None) == (label == 1):
        raise ValueError("a positive needs toa and a negative must not have one")
    dt = 1.0 / fps
    t = np.arange(num_frames) * dt
    v0 = rng.uniform(8, 14)
    kinds = HAZARD_KINDS if cfg.pedestrians else tuple(k for k in HAZARD_KINDS if k != "pedestrian")
    hazard_kind = kinds[rng.integers(len(kinds))] if label == 1 else None
    near_miss_kind = None
    if rng.random() < cfg.near_miss_rate:
        # One lead vehicle per lane: a braking hazard leaves no room for a braking near miss.
        choices = [k for k in kinds if not (k == "braking" and hazard_kind == "braking")]
        near_miss_kind = choices[rng.integers(len(choices))]

    # The ego drives at v0 and, after a collision, stops within a few tenths of a second.
    speed = np.full(num_frames, v0)
    onset = t_c = lead = None
    if label == 1:
        t_c = toa * dt
        lead = min(rng.uniform(*cfg.hazard_lead_time), 0.8 * t_c)
        onset = int(np.ceil((t_c - lead) * fps))
        speed = np.where(t > t_c, v0 * np.exp(-(t - t_c) / 0.15), v0)
    s = integrate(speed, dt)

    users = []
    if "braking" not in (hazard_kind, near_miss_kind) and rng.random() < 0.7:
        users.append(lead_vehicle(rng, t, s, v0))
    users += [side_vehicle(rng, t, s, v0) for _ in range(rng.integers(cfg.vehicles[0], cfg.vehicles[1] + 1))]
    if rng.random() < cfg.oncoming_rate:
        users += [oncoming_vehicle(rng, t, s, v0) for _ in range(rng.integers(1, 4))]
    if cfg.pedestrians:
        users += [sidewalk_pedestrian(rng, t, s, v0) for _ in range(rng.integers(0, 4))]

    near_miss = near_miss_onset = None
    if near_miss_kind is not None:
        window = (toa if label else num_frames) * dt
        miss_lead = rng.uniform(*cfg.hazard_lead_time)
        t_on = rng.uniform(0.1, max(0.2, window - 0.5 * miss_lead))
        users.append(_manoeuvre(rng, near_miss_kind, t, s, v0, t_on, miss_lead, collide=False))
        near_miss = len(users) - 1
        first = int(np.searchsorted(t, t_on))  # the first frame with t >= t_on: where the manoeuvre starts
        near_miss_onset = first if first < num_frames else None
    hazard = None
    if label == 1:
        user = _manoeuvre(rng, hazard_kind, t, s, v0, t_c - lead, lead, collide=True)
        after = t > t_c  # after the collision the hazard is stuck to the ego's front
        user.z = np.where(after, CONTACT_Z - 0.3 * (1 - np.exp(-(t - t_c) / 0.1)), user.z)
        user.x = np.where(after, user.x[toa], user.x)
        users.append(user)
        hazard = len(users) - 1

    style = {
        "light": rng.uniform(0.6, 1.15),
        "sky": np.array([rng.uniform(120, 180), rng.uniform(160, 200), rng.uniform(200, 240)]),
        "grass": np.array([rng.uniform(50, 110), rng.uniform(90, 140), rng.uniform(40, 70)]),
        "road": rng.uniform(70, 110),
        "pole_spacing": rng.uniform(12, 25),
        "tree_spacing": rng.uniform(15, 35),
        "dash_phase": rng.uniform(0, 9),
        "bob": rng.uniform(0.0, 1.0),
        "hazard_kind": hazard_kind,
        "near_miss_kind": near_miss_kind,
    }
    return Scene(fps, speed, s, users, label, toa, hazard, onset, style, near_miss, near_miss_onset)


def user_time_to_collision(scene: Scene) -> np.ndarray:
    """(T, U) seconds until each road user reaches the ego's front bumper under constant velocity (inf: never).

    Velocities are finite differences of the trajectories. A road user collides when it overlaps the ego's
    lateral corridor and is no farther than the bumper at the same instant, within ``TTC_HORIZON``.
    """
    dt = 1.0 / scene.fps
    ahead = np.arange(0.0, TTC_HORIZON, dt / 2)[None, :]  # (1, K) look-ahead times
    ttc = np.full((scene.num_frames, len(scene.users)), np.inf)
    for i, user in enumerate(scene.users):
        vx, vz = np.gradient(user.x, dt), np.gradient(user.z, dt)
        x = user.x[:, None] + vx[:, None] * ahead
        z = user.z[:, None] + vz[:, None] * ahead
        hit = (np.abs(x) < user.corridor) & (z <= CONTACT_Z + 0.05) & (z > -2.0)
        ttc[:, i] = np.where(hit.any(axis=1), ahead[0, hit.argmax(axis=1)], np.inf)
    if scene.hazard is not None:
        ttc[scene.toa:, scene.hazard] = 0.0
    return ttc


def time_to_collision(scene: Scene) -> np.ndarray:
    """(T,) the ground-truth risk signal: the smallest time to collision over all road users (inf: none)."""
    if not scene.users:
        return np.full(scene.num_frames, np.inf)
    return user_time_to_collision(scene).min(axis=1)


def in_contact(scene: Scene) -> np.ndarray:
    """(T,) bool: some road user touches the ego's front (overlapping corridor, at or inside the bumper)."""
    contact = np.zeros(scene.num_frames, bool)
    for user in scene.users:
        contact |= (np.abs(user.x) < user.corridor) & (user.z <= CONTACT_Z + 0.05) & (user.z > -2.0)
    return contact
