"""The track layer's tracks as a bank's report: each moving track's row of the report table, in every posed frame.

The row has the layout of :mod:`detector.reporting` (its fixed columns, then
position, velocity and closest point per frame), so a track layer's report
is a :class:`~detector.objects.MovingObjectArray` like Algorithm 1's. A
track's position comes from its filter; its velocity in a frame is, as for
Algorithm 1's objects, the change of its position in that frame between the
oldest and the newest scan of the bank (the filter's velocity in the world
frame, the sensor's own motion removed or kept as the frame says). Its
beams, ranges and width are those of the segments that updated it in the
newest scan; a track that coasted is seen along the bearing of its
predicted position, with the width it had when last measured.
"""

from __future__ import annotations

import math

import numpy as np

from detector import reporting as rep
from detector.frames import Pose2D
from detector.scan_geometry import ScanGeometry
from detector.track_layer import Measurements
from detector.tracks import TrackArray


def rotation(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s], [s, c]])


def to_sensor(points: np.ndarray, pose: Pose2D | None) -> np.ndarray:
    """World points (K, 2) in the frame of a sensor at ``pose`` (None: the world is the sensor frame)."""
    if pose is None:
        return points
    return (points - pose[:2]) @ rotation(pose[2])


def track_rows(
    tracks: TrackArray, keep: np.ndarray, measured: Measurements, widths: np.ndarray, ranges: np.ndarray,
    geometry: ScanGeometry, directions: np.ndarray, world: tuple[Pose2D | None, Pose2D | None], dt: float,
    new_poses: np.ndarray, old_poses: np.ndarray,
) -> np.ndarray:
    """Report rows of the tracks ``keep`` selects.

    ``widths``: each track's seen width; ``ranges``: the newest scan
    (+inf: no return); ``world``: the sensor's world pose at the newest and
    the oldest scan (None: no world frame); ``new_poses``/``old_poses``: (F, 4)
    rows of x, y, cos yaw, sin yaw of the sensor in each posed frame.
    """
    p_world, v_world = tracks.positions[keep], tracks.velocities[keep]
    k = len(p_world)
    new_pose, old_pose = world
    position = to_sensor(p_world, new_pose)
    old = to_sensor(p_world - v_world * dt, old_pose if old_pose is not None else new_pose)
    velocity = v_world if new_pose is None else v_world @ rotation(new_pose[2])
    width = widths[keep]
    bearing = np.arctan2(position[:, 1], position[:, 0])
    distance = np.hypot(position[:, 0], position[:, 1])
    table = np.zeros((k, rep.FIXED_COLUMNS + rep.FRAME_COLUMNS * (1 + len(new_poses))))
    beam, _ = geometry.beam_of(bearing)
    first, last, near = beam.copy(), beam.copy(), beam.copy()
    edge = np.maximum(distance - 0.5 * width, 0.0)
    at_first, at_last, at_near = edge.copy(), edge.copy(), edge.copy()
    m = tracks.measurement[keep]
    seen = m >= 0
    first[seen], last[seen] = measured.beams[m[seen], 0], measured.beams[m[seen], 1]
    near[seen] = measured.closest[m[seen]]
    at_first[seen], at_last[seen], at_near[seen] = ranges[first[seen]], ranges[last[seen]], ranges[near[seen]]
    angles = geometry.angle_min + geometry.angle_increment * np.stack((first, last, near))
    closest = np.where(seen[:, None], at_near[:, None] * directions[near], position - (0.5 * width / np.maximum(
        distance, 1e-9))[:, None] * position)
    columns = {
        rep.WIDTH: width, rep.WIDTH_OLD: width, rep.DISTANCE: distance, rep.BEAM_BEGIN: first, rep.BEAM_END: last,
        rep.BEAM_CLOSEST: near, rep.OLD_X: old[:, 0], rep.OLD_Y: old[:, 1], rep.ANGLE_BEGIN: angles[0],
        rep.ANGLE_END: angles[1], rep.RANGE_AT_BEGIN: at_first, rep.RANGE_AT_END: at_last,
        rep.CLOSEST_RANGE: at_near, rep.CLOSEST_ANGLE: angles[2],
    }
    for column, values in columns.items():
        table[:, column] = values
    _frame_columns(table, rep.FIXED_COLUMNS, position, old, velocity, closest, dt, None, None)
    for f in range(len(new_poses)):
        _frame_columns(table, rep.FIXED_COLUMNS + rep.FRAME_COLUMNS * (f + 1), position, old, velocity, closest, dt,
                       new_poses[f], old_poses[f])
    return table


def sensor_covariances(covariances: np.ndarray, pose: Pose2D | None) -> np.ndarray:
    """World-frame covariances (K, 2, 2) in the sensor frame."""
    if pose is None:
        return covariances
    r = rotation(pose[2])
    return r.T @ covariances @ r


def _frame_columns(table: np.ndarray, col: int, position: np.ndarray, old: np.ndarray, velocity: np.ndarray,
                   closest: np.ndarray, dt: float, new_row: np.ndarray | None, old_row: np.ndarray | None) -> None:
    """Fill one frame's position, velocity and closest point (sensor-frame values moved by the frame's poses)."""
    def moved(points: np.ndarray, row: np.ndarray | None) -> np.ndarray:
        if row is None:
            return points
        x, y, c, s = row
        return np.stack((x + c * points[:, 0] - s * points[:, 1], y + s * points[:, 0] + c * points[:, 1]), axis=1)

    new = moved(position, new_row)
    table[:, col : col + 2] = new
    if dt > 0:
        table[:, col + 2 : col + 4] = (new - moved(old, old_row)) / dt
    else:
        c, s = (1.0, 0.0) if new_row is None else new_row[2:]
        table[:, col + 2 : col + 4] = np.stack((c * velocity[:, 0] - s * velocity[:, 1],
                                                s * velocity[:, 0] + c * velocity[:, 1]), axis=1)
    table[:, col + 4 : col + 6] = moved(closest, new_row)


__all__ = ["sensor_covariances", "track_rows"]
