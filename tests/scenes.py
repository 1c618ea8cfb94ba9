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
    """Distance along each unit direction to the segment a-b; +inf on a miss."""
    e = b - a
    denom = directions[:, 0] * e[1] - directions[:, 1] * e[0]
    w = a - origin
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (w[0] * e[1] - w[1] * e[0]) / denom
        u = (w[0] * directions[:, 1] - w[1] * directions[:, 0]) / denom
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
