"""The track layer: segments of each scan, static structure left out, legs paired into persons, tracks.

One scan at a time, :class:`TrackLayer`

1. splits the scan into segments: consecutive returns (skipping beams
   without one, so that dropouts do not break an object) no farther apart
   than ``cluster_distance``, or than a surface seen ``grazing_angle`` off
   edge-on spaces them at their range (up to ``cluster_distance_max``); it
   keeps those no wider than ``max_width`` and over less than half a turn
   with ``min_beams`` or more returns; where an object ``min_object_width``
   wide spans fewer beams (far away), as many as it spans, but then only
   as one leg of a pair (a far person on a coarse lidar starts a track,
   lone speckle of as few returns does not); and those of ``track_beams``
   or more (or fewer, as many as are needed) as *weak* segments (a far leg
   seen by one beam), which count only as one leg of a pair and then update
   confirmed tracks but start none;
2. places them in the world frame with the sensor's pose (``odom``, else
   ``map``);
3. leaves out segments whose returns lie mostly in the static memory's
   static cells (walls, furniture, and pieces of them whose visible ends
   come and go), updating that memory with the scan's returns but those
   of segments a moving track is about to meet; without a pose this step
   is skipped and tracks are kept in the sensor frame (what stands still
   relative to a moving sensor is not known);
4. with ``pair_legs``, pairs leg-sized segments (no wider than ``leg_width``)
   whose centres lie within ``pair_distance``: a person is the midpoint of
   its two legs, a lone leg stands for its person with a larger uncertainty;
5. runs the tracker (:mod:`detector.tracks`) on those measurements, so that
   an object missed in a scan (dropouts, an occluding leg) coasts, and
   reports each track with its velocity and covariances; ``moving`` says
   which tracks move faster than their uncertainty.

A segment's width is the distance between its first and last return; its
centre is that of a circle (the radius its angular extent gives, at most
``radius_max``) whose visible arc has the returns' mean as its centroid, for
legs and for segments that bulge toward the sensor as a circle does; a flat
segment's centre is its returns' mean, uncertain along the segment (and in
depth) when one of its ends is hidden.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from detector import measurement_kernels as mk
from detector.compile import COMPILED
from detector.frames import Pose2D
from detector.scan_geometry import ScanGeometry
from detector.static_memory import StaticMemory
from detector.track_config import TrackLayerConfig
from detector.tracks import TrackArray, Tracker, moving_confidence
from detector.validation import check_int


_NO_MOTION = np.zeros(3)
_NO_POINTS = np.zeros((0, 2))


@dataclass(frozen=True)
class Measurements:
    """One scan's measured objects: positions in the world frame, their geometry in the sensor frame."""

    positions: np.ndarray
    """(K, 2) world frame."""
    noise: np.ndarray
    """(K, 2, 2) position covariances (m^2), world frame."""
    legs: np.ndarray
    """(K,) how many leg segments made each measurement (0: not a leg)."""
    beams: np.ndarray
    """(K, 2) first and last beam of the measurement's returns (the first may follow the last across the seam)."""
    closest: np.ndarray
    """(K,) the beam of its nearest return."""
    widths: np.ndarray
    """(K,) distance between its outermost returns (m)."""
    starts: np.ndarray
    """(K,) bool: it may start a track (it has a segment of enough returns for its range: ``min_beams``, or,
    in a pair of legs, fewer where an object ``min_object_width`` wide spans fewer beams)."""

    def __len__(self) -> int:
        return int(self.positions.shape[0])


class TrackLayer:
    """The track layer of one sensor; see the module's docstring."""

    def __init__(self, config: TrackLayerConfig, *, angle_min: float, angle_increment: float, n_points: int,
                 range_min: float = 0.0, range_max: float = math.inf) -> None:
        if not isinstance(config, TrackLayerConfig):
            raise TypeError(f"config must be a TrackLayerConfig, got {type(config).__name__}")
        check_int("n_points", n_points, 1)
        self.config = config
        self.geometry = ScanGeometry(float(angle_min), float(angle_increment), int(n_points))
        angles = self.geometry.angles()
        self._cos, self._sin = np.cos(angles), np.sin(angles)
        self.directions = np.stack((self._cos, self._sin), axis=1)
        """(n, 2) unit vector of each beam, sensor frame."""
        self.range_min, self.range_max = float(range_min), float(range_max)
        step = abs(self.geometry.angle_increment)
        c = config
        self._candidate_settings = tuple(float(v) for v in (
            max(self.range_min, 1e-6), self.range_max, c.cluster_distance, c.cluster_distance_max,
            step / math.sin(c.grazing_angle), step, c.max_width, c.min_beams, c.min_object_width or 0.0,
            c.track_beams, c.moving_guard))
        self._shape_settings = tuple(float(v) for v in (
            step, c.radius_max, c.leg_width, self.range_min, c.occluded_noise, c.pair_distance, c.person_noise,
            c.leg_noise, c.object_noise))
        self.tracker = Tracker(config.tracks)
        self.memory = StaticMemory(config.static) if config.static is not None else None
        self._last_pose: tuple[float | None, Pose2D | None] = (None, None)
        self._tracks: TrackArray | None = None
        self.measured: Measurements | None = None
        """The newest scan's measurements (what :attr:`TrackArray.measurement` indexes)."""

    def add_scan(self, stamp: float, ranges: np.ndarray, pose: Pose2D | None = None,
                 time_increment: float = 0.0) -> TrackArray:
        """Add one scan (ranges in m; NaN, inf and out-of-range readings are no return) seen from ``pose``.

        ``pose``: the sensor's (x, y, yaw) in the world frame at ``stamp``
        (None: the sensor stands at the origin). ``time_increment``: a
        spinning sensor takes beam ``i`` at ``stamp + i * time_increment``;
        each return is then placed with the sensor's pose at its own time (its
        motion from the previous scan's pose carried on) and each measurement
        is taken at its middle beam's time. Returns every track, at ``stamp``.
        """
        self.measured = self.measure(stamp, ranges, pose, time_increment)
        m = self.measured
        delays = None if time_increment == 0 else time_increment * _middle(m.beams, self.geometry.n_points)
        self._tracks = self.tracker.update(stamp, m.positions, m.noise, delays, m.starts, m.legs == 2, m.widths)
        return self._tracks

    def coast(self, stamp: float) -> TrackArray:
        """Move the tracks on to ``stamp`` without a scan (one that cannot be placed in their frame)."""
        if self.tracker.stamp is not None and stamp <= self.tracker.stamp:
            raise ValueError(f"stamp {stamp} is not after the previous one ({self.tracker.stamp})")
        self.measured = Measurements(np.zeros((0, 2)), np.zeros((0, 2, 2)), np.zeros(0, dtype=np.int64),
                                     np.zeros((0, 2), dtype=np.intp), np.zeros(0, dtype=np.intp), np.zeros(0),
                                     np.zeros(0, dtype=bool))
        self._last_pose = (None, None)
        self._tracks = self.tracker.update(stamp, self.measured.positions, self.measured.noise)
        return self._tracks

    def reported(self, tracks: TrackArray) -> tuple[np.ndarray, np.ndarray]:
        """Which of the newest ``tracks`` the bank reports (``report``), and their confidences."""
        if self.config.report == "people":
            return tracks.confirmed & tracks.walkers, np.ones(len(tracks))
        return tracks.moving, moving_confidence(tracks, self.config.tracks.min_speed)

    def measure(self, stamp: float, ranges: np.ndarray, pose: Pose2D | None = None,
                time_increment: float = 0.0) -> Measurements:
        """Steps 1-4 for one scan; updates the static memory."""
        r = np.asarray(ranges, dtype=float)
        if r.shape != (self.geometry.n_points,):
            raise ValueError(f"ranges must have shape ({self.geometry.n_points},), got {r.shape}")
        x, y, yaw = (0.0, 0.0, 0.0) if pose is None else (float(v) for v in pose)
        if self.tracker.stamp is not None and stamp <= self.tracker.stamp:
            raise ValueError(f"stamp {stamp} is not after the previous one ({self.tracker.stamp})")
        motion = self._sensor_motion(stamp, pose) if time_increment else None
        self._last_pose = (stamp, pose)
        g, config = self.geometry, self.config
        view = (math.cos(yaw), math.sin(yaw))
        memory = self.memory if pose is not None else None  # what stands still is only known in a world frame
        ahead = self._ahead(stamp) if memory is not None else _NO_POINTS
        (beam, points, world, labels, size, mean, first, last, closest, width, keep, strong, lone,
         guarded) = (mk.candidates if COMPILED else mk.candidates_arrays)(
            r, self._cos, self._sin, _NO_MOTION if motion is None else motion,
            time_increment if motion is not None else 0.0, ahead, (x, y, *view), g.sees_360,
            self._candidate_settings,
        )
        if memory is not None:
            # what a moving track is about to meet is its object: it neither builds nor meets the static memory
            memory.update(stamp, (x, y), world[~guarded[labels]])
            candidate = (keep & ~guarded)[labels]
            static = np.bincount(labels[candidate], weights=memory.static(world[candidate]), minlength=len(size))
            keep &= guarded | (static < memory.config.static_share * size)
        return Measurements(*(mk.measured if COMPILED else mk.measured_arrays)(
            points, beam, r, self.directions, mean, first, last, closest, width, keep, strong, lone, (x, y, *view),
            g.sees_360, config.pair_legs, self._shape_settings,
        ))

    # ------------------------------------------------------------ internals
    def _sensor_motion(self, stamp: float, pose: Pose2D | None) -> np.ndarray | None:
        """The sensor's velocity (vx, vy, yaw rate) in its own frame at ``stamp``, from the previous scan's pose."""
        last_stamp, last_pose = self._last_pose
        if pose is None or last_pose is None or last_stamp is None:
            return None
        dt = stamp - last_stamp
        c, s = math.cos(pose[2]), math.sin(pose[2])
        dx, dy = (pose[0] - last_pose[0]) / dt, (pose[1] - last_pose[1]) / dt
        turn = math.remainder(pose[2] - last_pose[2], math.tau) / dt
        return np.array([c * dx + s * dy, -s * dx + c * dy, turn])

    def _ahead(self, stamp: float) -> np.ndarray:
        """Where the moving tracks (with the ``people`` report, also the confirmed persons) are predicted at
        ``stamp`` (M, 2), world frame: segments within ``moving_guard`` of them are guarded."""
        last = self._tracks
        people = last.confirmed & last.walkers if self.config.report == "people" and last is not None else None
        return self.tracker.moving_at(stamp, people)


def _middle(beams: np.ndarray, n: int) -> np.ndarray:
    """The middle beam of each (first, last) pair, the short way round."""
    return (beams[:, 0] + ((beams[:, 1] - beams[:, 0]) % n) / 2.0) % n


__all__ = ["Measurements", "TrackLayer", "TrackLayerConfig"]
