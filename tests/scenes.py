"""Hand-built 2D scenes for the detector tests: exact ranges of circles and walls."""

from __future__ import annotations

import numpy as np


def ray_circle(origin: np.ndarray, directions: np.ndarray, centre: np.ndarray, radius: float) -> np.ndarray:
    """Distance along each unit direction (n, 2) from ``origin`` to a circle; +inf on a miss."""
    oc = origin - centre
    b = directions @ oc
    c = oc @ oc - radius * radius
    disc = b * b - c
    t = -b - np.sqrt(np.maximum(disc, 0.0))
    return np.where((disc >= 0) & (t > 0), t, np.inf)


def ray_segment(origin: np.ndarray, directions: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance along each unit direction to the segment a-b; +inf on a miss. ``origin``: (2,), or (n, 2), one per ray."""
    e = b - a
    denom = directions[:, 0] * e[1] - directions[:, 1] * e[0]
    w = a - origin
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (w[..., 0] * e[1] - w[..., 1] * e[0]) / denom
        u = (w[..., 0] * directions[:, 1] - w[..., 1] * directions[:, 0]) / denom
    hit = (np.abs(denom) > 1e-12) & (t > 0) & (u >= 0) & (u <= 1)
    return np.where(hit, t, np.inf)


def room_walls(half_x: float, half_y: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """The four walls of an axis-aligned room centred on the origin."""
    c = [np.array(p, dtype=float) for p in ((-half_x, -half_y), (half_x, -half_y), (half_x, half_y), (-half_x, half_y))]
    return [(c[i], c[(i + 1) % 4]) for i in range(4)]


def scan(
    angles: np.ndarray,
    sensor: tuple[float, float, float] = (0.0, 0.0, 0.0),
    circles: list[tuple[float, float, float]] = (),
    walls: list[tuple[np.ndarray, np.ndarray]] = (),
    range_max: float = np.inf,
) -> np.ndarray:
    """Ranges seen by a sensor at pose (x, y, yaw) in the world; +inf for no return."""
    origin = np.array(sensor[:2], dtype=float)
    world = angles + sensor[2]
    directions = np.stack((np.cos(world), np.sin(world)), axis=1)
    ranges = np.full(angles.shape, np.inf)
    for cx, cy, r in circles:
        ranges = np.minimum(ranges, ray_circle(origin, directions, np.array([cx, cy]), r))
    for a, b in walls:
        ranges = np.minimum(ranges, ray_segment(origin, directions, a, b))
    return np.where(ranges <= range_max, ranges, np.inf)


def visible(sensor: tuple[float, float, float], centre: tuple[float, float], radius: float, ranges: np.ndarray, angles: np.ndarray) -> bool:
    """Whether the beam nearest the bearing to a circle's centre hits that circle first."""
    dx, dy = centre[0] - sensor[0], centre[1] - sensor[1]
    bearing = np.arctan2(dy, dx) - sensor[2]
    beam = int(np.argmin(np.abs(np.angle(np.exp(1j * (angles - bearing))))))
    return bool(abs(ranges[beam] - (np.hypot(dx, dy) - radius)) < 0.05)


def driving_scene(
    angles: np.ndarray, *, speed: float = 1.0, yaw_rate: float = 0.0, rate: float = 11.0, scans: int = 50,
    noise: float = 0.01, seed: int = 0,
):
    """A robot driving through a walled room with pillars while three people walk.

    Yields ``(t, ranges, pose, people, velocities, seen)`` per scan: the sensor
    pose (x, y, yaw) in the world, people's centres (3, 2), their velocities
    (3, 2), and which of them the scan sees.
    """
    rng = np.random.default_rng(seed)
    walls = room_walls(6.0, 4.0)
    pillars = [(-2.0, 3.4, 0.2), (2.5, -3.4, 0.25), (5.4, 2.5, 0.3)]
    start = np.array([[-1.0, -3.0], [3.0, 1.5], [0.0, 3.3]])
    velocity = np.array([[0.3, 1.2], [-1.0, 0.0], [0.0, -1.0]])
    radius = 0.3
    for k in range(scans):
        t = k / rate
        pose = (-4.0 + speed * t, 0.0, yaw_rate * t)
        people = start + velocity * t
        ranges = scan(angles, sensor=pose, circles=pillars + [(x, y, radius) for x, y in people], walls=walls)
        seen = [visible(pose, p, radius, ranges, angles) for p in people]
        ranges = ranges + rng.normal(0.0, noise, ranges.shape)
        yield t, ranges, pose, people, velocity, seen


def spinning_crossing_scene(
    angles: np.ndarray, *, speed: float, distance: float = 3.0, rate: float = 11.0, scans: int = 20,
    time_increment: float = 0.0, sensor_speed: float = 0.0, yaw_rate: float = 0.0,
):
    """A sensor whose beam ``i`` is taken ``i * time_increment`` after each stamp, from where the sensor is
    then: it drives along +x at ``sensor_speed`` turning at ``yaw_rate``. A walker (r 0.3 m) crosses
    ``distance`` m ahead of its start along +y at ``speed``, in a walled room.

    Yields ``(t, ranges, pose, people, velocities, seen)`` as :func:`driving_scene`, pose and truth at the stamps.
    """
    walls = room_walls(6.0, 4.0)
    velocity = np.array([[0.0, speed]])
    start = np.array([distance, -1.5])
    pose_at = lambda t: (sensor_speed * t, 0.0, yaw_rate * t)  # noqa: E731
    for k in range(scans):
        t = k / rate
        times = t + time_increment * np.arange(len(angles))  # each beam's
        origins = np.column_stack((sensor_speed * times, np.zeros_like(times)))
        directions = np.stack((np.cos(angles + yaw_rate * times), np.sin(angles + yaw_rate * times)), axis=1)
        offsets = start + velocity * times[:, None] - origins  # the walker's centre from each beam's origin
        b = np.sum(directions * offsets, axis=1)
        disc = b * b - (np.sum(offsets * offsets, axis=1) - 0.09)
        near = b - np.sqrt(np.maximum(disc, 0.0))
        walker = np.where((disc >= 0) & (near > 0), near, np.inf)
        ranges = walker
        for a, c in walls:
            ranges = np.minimum(ranges, ray_segment(origins, directions, a, c))
        yield t, ranges, pose_at(t), start + velocity * t, velocity, [bool(np.isfinite(walker).any())]


def score_scene(bank, scene, gate: float = 0.5) -> tuple[float, float, float, float]:
    """Run a bank over a scene of ``(t, ranges, pose, people, velocities, seen)``; score it against the truth.

    Returns the detection rate (share of scans after the bank filled in which
    each person seen through the whole bank is reported within ``gate`` m),
    false reports per scan, and the median errors of position (to the
    person's centre) and velocity, in the map frame.
    """
    history, found, chances, false, scans = [], 0, 0, 0, 0
    position_errors, velocity_errors = [], []
    for t, ranges, pose, people, velocity, seen in scene:
        history.append(seen)
        out = bank.add_scan(t, ranges, poses={"base_link": (0.0, 0.0, 0.0), "odom": pose, "map": pose})
        if not bank.ready:
            continue
        scans += 1
        trackable = [all(h[j] for h in history[-bank.size:]) for j in range(len(people))]
        hits = set()
        for o in out:
            d = np.linalg.norm(people - np.array(o.frames["map"].position), axis=1)
            j = int(d.argmin())
            if d[j] < gate:
                hits.add(j)
                position_errors.append(d[j])
                velocity_errors.append(np.linalg.norm(np.array(o.frames["map"].velocity) - velocity[j]))
            else:
                false += 1
        chances += sum(trackable)
        found += sum(1 for j in hits if trackable[j])

    def median(values: list[float]) -> float:
        return float(np.median(values)) if values else float("nan")

    return found / max(chances, 1), false / scans, median(position_errors), median(velocity_errors)
