"""Sensor poses in named frames, and moving points and velocities between frames.

A pose is the sensor's (x, y, yaw) in a frame (m, m, rad) at one scan's stamp.
"""

from __future__ import annotations

import math
from typing import Mapping, Sequence

import numpy as np

Pose2D = tuple[float, float, float]
WORLD_FRAMES = ("map", "odom")
"""World-fixed frames, in the order in which they decide whether an object moves."""


def validate_poses(poses: Mapping[str, Sequence[float]] | None) -> dict[str, np.ndarray]:
    """Check a ``{frame: (x, y, yaw)}`` mapping and return it as float arrays."""
    if poses is None:
        return {}
    if not isinstance(poses, Mapping):
        raise TypeError(f"poses must be a mapping of frame name to (x, y, yaw), got {type(poses).__name__}")
    out: dict[str, np.ndarray] = {}
    for frame, pose in poses.items():
        if not isinstance(frame, str) or not frame:
            raise TypeError(f"pose frame names must be non-empty strings, got {frame!r}")
        try:
            values = np.asarray(pose, dtype=float)
        except (TypeError, ValueError):
            raise TypeError(f"pose of frame {frame!r} must be three numbers (x, y, yaw), got {pose!r}") from None
        if values.shape != (3,):
            raise ValueError(f"pose of frame {frame!r} must be (x, y, yaw), got shape {values.shape}")
        if not np.isfinite(values).all():
            raise ValueError(f"pose of frame {frame!r} must be finite, got {tuple(values)}")
        out[frame] = values
    return out


def relative_pose(older: np.ndarray, newer: np.ndarray) -> np.ndarray:
    """The newer sensor pose expressed in the older sensor frame (both given in one frame)."""
    dx, dy = newer[0] - older[0], newer[1] - older[1]
    c, s = math.cos(older[2]), math.sin(older[2])
    return np.array([c * dx + s * dy, -s * dx + c * dy, _wrap(newer[2] - older[2])])


def to_frame(poses: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Points (K, 2) in the sensor frame, seen in F frames whose sensor poses are ``poses`` (F, 3).

    Returns (F, K, 2).
    """
    c = np.cos(poses[:, 2])[:, None]
    s = np.sin(poses[:, 2])[:, None]
    x, y = points[:, 0], points[:, 1]
    out = np.empty((poses.shape[0], points.shape[0], 2))
    out[..., 0] = c * x - s * y + poses[:, 0:1]
    out[..., 1] = s * x + c * y + poses[:, 1:2]
    return out


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi
