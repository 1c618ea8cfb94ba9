"""Sensor poses in named frames, and moving points and velocities between frames.

A pose is the sensor's (x, y, yaw) in a frame (m, m, rad) at one scan's stamp.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

Pose2D = tuple[float, float, float]
WORLD_FRAMES = ("map", "odom")
"""World-fixed frames, in the order in which they decide whether an object moves."""
TRACK_FRAMES = ("odom", "map")
"""World-fixed frames in the order the track layer prefers them: ``odom`` is continuous, while ``map``
jumps each time localization corrects it (REP 105), which would move every static thing at once."""
POSITION_LIMIT = 1e8
"""Largest ``|x|`` and ``|y|`` of a pose (m): beyond it, differences of positions lose every centimetre."""
YAW_LIMIT = 1e6
"""Largest ``|yaw|`` of a pose (rad): beyond it, a float's yaw is not known to a degree."""


def validate_poses(poses: Mapping[str, Sequence[float]] | None) -> dict[str, Pose2D]:
    """Check a ``{frame: (x, y, yaw)}`` mapping and return it with the poses as float tuples.

    Positions must lie within ``POSITION_LIMIT`` and yaws within ``YAW_LIMIT``.
    """
    if poses is None:
        return {}
    if not isinstance(poses, Mapping):
        raise TypeError(f"poses must be a mapping of frame name to (x, y, yaw), got {type(poses).__name__}")
    out: dict[str, Pose2D] = {}
    for frame, pose in poses.items():
        if not isinstance(frame, str) or not frame:
            raise TypeError(f"pose frame names must be non-empty strings, got {frame!r}")
        try:
            x, y, yaw = pose
            x, y, yaw = float(x), float(y), float(yaw)
        except (TypeError, ValueError):
            shape = getattr(pose, "shape", None)
            if shape is not None or (isinstance(pose, Sequence) and not isinstance(pose, str)):
                raise ValueError(f"pose of frame {frame!r} must be (x, y, yaw), got {pose!r}") from None
            raise TypeError(f"pose of frame {frame!r} must be three numbers (x, y, yaw), got {pose!r}") from None
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(yaw)):
            raise ValueError(f"pose of frame {frame!r} must be finite, got {(x, y, yaw)}")
        if not (abs(x) <= POSITION_LIMIT and abs(y) <= POSITION_LIMIT and abs(yaw) <= YAW_LIMIT):
            raise ValueError(
                f"pose of frame {frame!r} must have |x| and |y| <= {POSITION_LIMIT:g} m and "
                f"|yaw| <= {YAW_LIMIT:g} rad, got {(x, y, yaw)}"
            )
        out[frame] = (x, y, yaw)
    return out


def relative_pose(older: Pose2D, newer: Pose2D) -> Pose2D:
    """The newer sensor pose expressed in the older sensor frame (both given in one frame)."""
    dx, dy = newer[0] - older[0], newer[1] - older[1]
    c, s = math.cos(older[2]), math.sin(older[2])
    return (c * dx + s * dy, -s * dx + c * dy, _wrap(newer[2] - older[2]))


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi
