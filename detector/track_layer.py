"""The track layer: segments of each scan, static structure left out, legs paired into persons, tracks.

One scan at a time, :class:`TrackLayer`

1. splits the scan into segments: consecutive returns (skipping beams
   without one, so that dropouts do not break an object) no farther apart
   than ``cluster_distance``, or than a surface seen ``grazing_angle`` off
   edge-on spaces them at their range (up to ``cluster_distance_max``); it
   keeps those of ``min_beams`` or more returns no wider than ``max_width``
   and over less than half a turn, and those of ``track_beams`` or more as
   *weak* segments (a far leg seen by one beam), which count only as one
   leg of a pair and then update confirmed tracks but start none;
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

from detector import track_kernels as tk
from detector.compile import COMPILED
from detector.frames import Pose2D
from detector.scan_geometry import ScanGeometry
from detector.static_memory import StaticMemory
from detector.track_config import TrackLayerConfig
from detector.tracks import TrackArray, Tracker, moving_confidence
from detector.validation import check_int


_NO_MOTION = np.zeros(3)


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
    """(K,) bool: it may start a track (it has a segment of ``min_beams`` or more returns)."""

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
        self.tracker = Tracker(config.tracks)
        self.memory = StaticMemory(config.static) if config.static is not None else None
        self._last_pose: tuple[float | None, Pose2D | None] = (None, None)
        self._ids = np.zeros(0, dtype=np.int64)
        self._width = np.zeros(0)
        self._person = np.zeros(0, dtype=bool)
        self._confirmed = np.zeros(0, dtype=bool)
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
        tracks = self.tracker.update(stamp, m.positions, m.noise, delays, m.starts, m.legs == 2)
        self._remember(tracks)
        return tracks

    def coast(self, stamp: float) -> TrackArray:
        """Move the tracks on to ``stamp`` without a scan (one that cannot be placed in their frame)."""
        if self.tracker.stamp is not None and stamp <= self.tracker.stamp:
            raise ValueError(f"stamp {stamp} is not after the previous one ({self.tracker.stamp})")
        self.measured = Measurements(np.zeros((0, 2)), np.zeros((0, 2, 2)), np.zeros(0, dtype=np.int64),
                                     np.zeros((0, 2), dtype=np.intp), np.zeros(0, dtype=np.intp), np.zeros(0),
                                     np.zeros(0, dtype=bool))
        self._last_pose = (None, None)
        tracks = self.tracker.update(stamp, self.measured.positions, self.measured.noise)
        self._remember(tracks)
        return tracks

    def reported(self, tracks: TrackArray) -> tuple[np.ndarray, np.ndarray]:
        """Which of the newest ``tracks`` the bank reports (``report``), and their confidences."""
        if self.config.report == "people":
            return tracks.confirmed & self._person[self._rows(tracks)], np.ones(len(tracks))
        return tracks.moving, moving_confidence(tracks, self.config.tracks.min_speed)

    def widths(self, tracks: TrackArray) -> np.ndarray:
        """Each track's width when last measured (m)."""
        return self._width[self._rows(tracks)]

    def _rows(self, tracks: TrackArray) -> np.ndarray:
        """Where each of ``tracks`` (of the newest scan) is in the remembered columns."""
        if not np.isin(tracks.ids, self._ids).all():
            raise ValueError("tracks must be the track layer's newest")
        return np.searchsorted(self._ids, tracks.ids)

    def _remember(self, tracks: TrackArray) -> None:
        """Keep each living track's last measured width, whether it was ever a pair of legs and whether it is
        confirmed, in columns by id (the tracker keeps its tracks in the order of their ids)."""
        ids = tracks.ids
        known = np.isin(ids, self._ids)
        rows = np.searchsorted(self._ids, ids[known])
        width, person = np.zeros(len(ids)), np.zeros(len(ids), dtype=bool)
        width[known], person[known] = self._width[rows], self._person[rows]
        seen = tracks.measurement >= 0
        k = tracks.measurement[seen]
        width[seen] = self.measured.widths[k]
        person[seen] |= self.measured.legs[k] == 2
        self._ids, self._width, self._person, self._confirmed = ids.copy(), width, person, tracks.confirmed.copy()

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
        beam, points = (tk.scan_returns if COMPILED else tk.scan_returns_arrays)(
            r, self._cos, self._sin, max(self.range_min, 1e-6), self.range_max, g.sees_360,
            _NO_MOTION if motion is None else motion, time_increment if motion is not None else 0.0,
        )
        c, s = math.cos(yaw), math.sin(yaw)
        rotation = np.array([[c, -s], [s, c]])
        memory = self.memory if pose is not None else None  # what stands still is only known in a world frame
        returns = points @ rotation.T + (x, y) if memory is not None else points
        labels, size, mean, first, last, closest = (tk.segments if COMPILED else tk.segments_arrays)(
            points, r[beam % g.n_points], beam, config.cluster_distance, config.cluster_distance_max,
            abs(g.angle_increment) / math.sin(config.grazing_angle),
        )
        beam = beam % g.n_points
        count = len(size)
        width = np.hypot(*(points[last] - points[first]).T)
        # a segment over more than half a turn surrounds the sensor: never an object
        half_turn = ((beam[last] - beam[first]) % g.n_points + 1) * abs(g.angle_increment)
        keep = (size >= min(config.track_beams, config.min_beams)) & (width <= config.max_width) & (
            half_turn <= math.pi)
        if memory is not None:
            # what a moving track is about to meet is its object: it neither builds nor meets the static memory
            guarded = self._guarded(stamp, mean @ rotation.T + (x, y))
            memory.update(stamp, (x, y), returns[~guarded[labels]])
            candidate = (keep & ~guarded)[labels]
            static = np.bincount(labels[candidate], weights=memory.static(returns[candidate]), minlength=count)
            keep &= guarded | (static < memory.config.static_share * size)
        first, last, closest, strong = first[keep], last[keep], closest[keep], size[keep] >= config.min_beams
        shapes = (tk.shapes if COMPILED else tk.shapes_arrays)(
            points, mean[keep], first, last, beam, r, g.n_points, g.sees_360, abs(g.angle_increment),
            config.radius_max, config.leg_width, self.range_min,
        )
        centres, hidden, depth = shapes[0] @ rotation.T + (x, y), shapes[1], shapes[2]
        ends = np.stack((beam[first], beam[last]), axis=1)
        chord = (points[last] - points[first]) @ rotation.T
        along = np.where(hidden, config.occluded_noise, 0.0)
        uncertain = _along(chord, along) + _along(shapes[0] @ rotation.T, depth)  # along the bearing: depth
        if not COMPILED:
            return self._pair_legs(centres, width[keep], ends, beam[closest], r, uncertain, strong)
        return Measurements(*tk.measurements(
            centres, width[keep], ends, beam[closest], r, self.directions, uncertain, strong, config.pair_legs,
            config.leg_width, config.pair_distance, config.person_noise, config.leg_noise, config.object_noise,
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

    def _guarded(self, stamp: float, centroids: np.ndarray) -> np.ndarray:
        """Whether each segment's centroid (world frame) lies within ``moving_guard`` of where a moving
        track (or, with the ``people`` report, a confirmed person's) is predicted at ``stamp``."""
        people = self._person & self._confirmed if self.config.report == "people" else None
        ahead = self.tracker.moving_at(stamp, people)
        if not len(ahead) or not len(centroids) or self.config.moving_guard <= 0:
            return np.zeros(len(centroids), dtype=bool)
        d = np.hypot(*(centroids[:, None, :] - ahead[None, :, :]).transpose(2, 0, 1))
        return d.min(axis=1) <= self.config.moving_guard

    def _pair_legs(self, centres: np.ndarray, widths: np.ndarray, ends: np.ndarray, closest: np.ndarray,
                   ranges: np.ndarray, along: np.ndarray, strong: np.ndarray) -> Measurements:
        """Closest pairs of legs first; unpaired legs and other segments pass alone (the whole-array twin of
        :func:`detector.track_kernels.measurements`)."""
        config = self.config
        is_leg = widths <= config.leg_width if config.pair_legs else np.zeros(len(widths), dtype=bool)
        legs = np.flatnonzero(is_leg)
        first, second = (tk.pair_legs if COMPILED else tk.pair_legs_arrays)(centres, legs, config.pair_distance)
        alone = np.ones(len(centres), dtype=bool)
        alone[first], alone[second] = False, False
        single = np.flatnonzero(alone & strong)  # a weak segment counts only as one of a pair of legs
        return self._measurements(first, second, single, centres, widths, ends, closest, is_leg, ranges, along,
                                  strong)

    def _measurements(self, first: np.ndarray, second: np.ndarray, single: np.ndarray, centres: np.ndarray,
                      widths: np.ndarray, ends: np.ndarray, closest: np.ndarray, is_leg: np.ndarray,
                      ranges: np.ndarray, along: np.ndarray, strong: np.ndarray) -> Measurements:
        """One measurement per pair of legs (first), then one per segment left alone."""
        config, n = self.config, self.geometry.n_points
        # a pair runs from the leg met first to the other, the shorter way round the scan
        swap = (ends[second, 0] - ends[first, 0]) % n > (ends[first, 0] - ends[second, 0]) % n
        a, b = np.where(swap, second, first), np.where(swap, first, second)
        pair_beams = np.stack((ends[a, 0], ends[b, 1]), axis=1)
        nearer = np.where(ranges[closest[a]] <= ranges[closest[b]], closest[a], closest[b])
        span = ranges[pair_beams[:, 1], None] * self.directions[pair_beams[:, 1]] - (
            ranges[pair_beams[:, 0], None] * self.directions[pair_beams[:, 0]])
        leg = is_leg[single]
        sigma = np.concatenate((np.full(len(a), config.person_noise),
                                np.where(leg, config.leg_noise, config.object_noise)))
        noise = (sigma**2)[:, None, None] * np.eye(2)
        noise[len(a):] += along[single]
        return Measurements(
            positions=np.concatenate((0.5 * (centres[a] + centres[b]), centres[single])),
            noise=noise,
            legs=np.concatenate((np.full(len(a), 2), leg.astype(np.int64))),
            beams=np.concatenate((pair_beams, ends[single])),
            closest=np.concatenate((nearer, closest[single])),
            widths=np.concatenate((np.hypot(span[:, 0], span[:, 1]), widths[single])),
            starts=np.concatenate((strong[a] | strong[b], strong[single])),
        )


def _middle(beams: np.ndarray, n: int) -> np.ndarray:
    """The middle beam of each (first, last) pair, the short way round."""
    return (beams[:, 0] + ((beams[:, 1] - beams[:, 0]) % n) / 2.0) % n


def _along(chord: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """(K, 2, 2) covariances of ``sigma`` (m) along each chord (K, 2), none across."""
    u = chord / np.maximum(np.hypot(chord[:, 0], chord[:, 1]), 1e-9)[:, None]
    return (sigma**2)[:, None, None] * (u[:, :, None] * u[:, None, :])


__all__ = ["Measurements", "TrackLayer", "TrackLayerConfig"]
