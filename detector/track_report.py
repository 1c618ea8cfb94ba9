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
from detector import track_kernels as tk
from detector.compile import COMPILED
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
    if not COMPILED:
        return track_rows_arrays(tracks, keep, measured, widths, ranges, geometry, directions, world, dt,
                                 new_poses, old_poses)
    new_pose, old_pose = world
    new = np.zeros(3) if new_pose is None else np.array(new_pose, dtype=float)
    old = new if old_pose is None else np.array(old_pose, dtype=float)
    return tk.report_rows(
        tracks.positions[keep], tracks.velocities[keep], tracks.measurement[keep], measured.beams, measured.closest,
        widths[keep], ranges, geometry.angle_min, geometry.angle_increment, geometry.sees_360, directions,
        new_pose is not None, new, old, dt, np.vstack((_IDENTITY, new_poses)), np.vstack((_IDENTITY, old_poses)),
    )


def track_rows_arrays(
    tracks: TrackArray, keep: np.ndarray, measured: Measurements, widths: np.ndarray, ranges: np.ndarray,
    geometry: ScanGeometry, directions: np.ndarray, world: tuple[Pose2D | None, Pose2D | None], dt: float,
    new_poses: np.ndarray, old_poses: np.ndarray,
) -> np.ndarray:
    """:func:`track_rows` with whole-array operations."""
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
    # every frame at once: the sensor's own (identity rows) first, then the posed ones
    new_rows, old_rows = np.vstack((_IDENTITY, new_poses)), np.vstack((_IDENTITY, old_poses))
    new = _moved(position, new_rows)  # (F, K, 2)
    if dt > 0:
        moving = (new - _moved(old, old_rows)) / dt
    else:
        moving = _moved(velocity, np.column_stack((np.zeros((len(new_rows), 2)), new_rows[:, 2:])))
    frames = np.concatenate((new, moving, _moved(closest, new_rows)), axis=2)  # (F, K, 6)
    table[:, rep.FIXED_COLUMNS:] = frames.transpose(1, 0, 2).reshape(k, -1)
    return table


def sensor_covariances(covariances: np.ndarray, pose: Pose2D | None) -> np.ndarray:
    """World-frame covariances (K, 2, 2) in the sensor frame."""
    if pose is None:
        return covariances
    r = rotation(pose[2])
    return r.T @ covariances @ r


def _moved(points: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """Sensor-frame points (K, 2) in each frame whose rows (F, 4) hold x, y, cos yaw, sin yaw: (F, K, 2)."""
    x, y, c, s = (rows[:, i, None] for i in range(4))
    px, py = points[None, :, 0], points[None, :, 1]
    return np.stack((x + c * px - s * py, y + s * px + c * py), axis=2)


_IDENTITY = np.array([[0.0, 0.0, 1.0, 0.0]])


__all__ = ["sensor_covariances", "track_rows"]
