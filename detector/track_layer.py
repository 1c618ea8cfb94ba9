"""The track layer: segments of each scan, static structure left out, legs paired into persons, tracks.

One scan at a time, :class:`TrackLayer`

1. splits the scan into segments: consecutive returns (skipping beams
   without one, so that dropouts do not break an object) no farther apart
   than ``cluster_distance``; it keeps those of ``min_beams`` or more returns
   no wider than ``max_width``;
2. places them in the world frame with the sensor's pose (``map``, else
   ``odom``);
3. leaves out segments whose returns lie mostly in the static memory's
   static cells (walls, furniture, and pieces of them whose visible ends
   come and go), updating that memory with every return of the scan;
   without a pose this step is skipped and tracks are kept in the sensor
   frame (what stands still relative to a moving sensor is not known);
4. with ``pair_legs``, pairs leg-sized segments (no wider than ``leg_width``)
   whose centres lie within ``pair_distance``: a person is the midpoint of
   its two legs, a lone leg stands for its person with a larger uncertainty;
5. runs the tracker (:mod:`detector.tracks`) on those measurements, so that
   an object missed in a scan (dropouts, an occluding leg) coasts, and
   reports each track with its velocity and covariances; ``moving`` says
   which tracks move faster than their uncertainty.

A segment's width is the distance between its first and last return; its
centre is that of a circle (radius half its width, at least ``leg_radius``
and at most ``radius_max``) whose visible arc has the returns' mean as its
centroid, for legs and for segments that bulge toward the sensor as a circle
does; a flat segment's centre is its returns' mean.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar, Mapping

import numpy as np

from detector.frames import Pose2D
from detector.scan_geometry import ScanGeometry
from detector.static_memory import StaticMemory, StaticMemoryConfig
from detector.tracks import TrackArray, TrackConfig, Tracker
from detector.validation import check_bool, check_int, check_number, from_mapping


ROUND = 0.15
"""A segment whose centroid lies this share of its width in front of its chord is round (a half circle: 0.32)."""


@dataclass(frozen=True)
class TrackLayerConfig:
    """Settings of the track layer; metres, seconds."""

    NESTED: ClassVar[dict[str, type]] = {"tracks": TrackConfig, "static": StaticMemoryConfig}

    cluster_distance: float = 0.13
    """Consecutive returns (skipping beams without one) farther apart than this start a new segment ..."""
    grazing_angle: float = 0.26
    """... unless a surface seen at this angle (rad, between beam and surface) would space its returns
    farther apart: at the returns' range and angular gap, that spacing is the threshold ..."""
    cluster_distance_max: float = 0.4
    """... up to this (m)."""
    min_beams: int = 2
    max_width: float = 0.8
    """Wider segments are structure."""
    pair_legs: bool = True
    """Pair leg-sized segments into persons (a lidar at leg height)."""
    leg_width: float = 0.25
    """Segments up to this wide are legs."""
    leg_radius: float = 0.06
    radius_max: float = 0.6
    """The largest radius the circle model of a segment's centre may assume."""
    pair_distance: float = 0.55
    """Two legs whose centres lie this close are one person's."""
    leg_noise: float = 0.45
    """Position uncertainty (m) of a person seen by one leg (a leg swings up to half a step from the body)."""
    person_noise: float = 0.08
    """... seen by both legs."""
    object_noise: float = 0.05
    """... of a segment that is not a leg (or of any segment when legs are not paired)."""
    occluded_noise: float = 2.0
    """Uncertainty (m) along a flat segment whose end is hidden (next to a nearer return, a beam without
    one, or the edge of the view): its visible extent, and so its centre, slides along it as the hiding
    thing or the sensor moves, while its position across stays known."""
    tracks: TrackConfig = field(default_factory=TrackConfig)
    static: StaticMemoryConfig | None = field(default_factory=StaticMemoryConfig)
    """The static memory (``None``: off)."""

    def __post_init__(self) -> None:
        check_number("track_layer.cluster_distance", self.cluster_distance, 0.0, 10.0, low_open=True)
        check_number("track_layer.grazing_angle", self.grazing_angle, 0.0, math.pi / 2, low_open=True)
        check_number("track_layer.cluster_distance_max", self.cluster_distance_max, self.cluster_distance, 10.0)
        check_int("track_layer.min_beams", self.min_beams, 1, 10_000)
        check_number("track_layer.max_width", self.max_width, 0.0, 100.0, low_open=True)
        check_bool("track_layer.pair_legs", self.pair_legs)
        check_number("track_layer.leg_width", self.leg_width, 0.0, self.max_width, low_open=True)
        check_number("track_layer.leg_radius", self.leg_radius, 0.0, 1.0)
        check_number("track_layer.radius_max", self.radius_max, self.leg_radius, 10.0)
        check_number("track_layer.pair_distance", self.pair_distance, 0.0, 10.0)
        for name in ("leg_noise", "person_noise", "object_noise", "occluded_noise"):
            check_number(f"track_layer.{name}", getattr(self, name), 0.0, 10.0, low_open=True)
        if not isinstance(self.tracks, TrackConfig):
            raise TypeError(f"track_layer.tracks must be a TrackConfig, got {type(self.tracks).__name__}")
        if self.static is not None and not isinstance(self.static, StaticMemoryConfig):
            raise TypeError(f"track_layer.static must be a StaticMemoryConfig or None, got {type(self.static).__name__}")

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> TrackLayerConfig:
        """Build from a mapping (``tracks`` and ``static`` as sub-mappings); unknown keys raise listing the valid ones."""
        return from_mapping(cls, values, cls.NESTED)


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
        self._directions = np.stack((np.cos(angles), np.sin(angles)), axis=1)
        self.range_min, self.range_max = float(range_min), float(range_max)
        self.tracker = Tracker(config.tracks)
        self.memory = StaticMemory(config.static) if config.static is not None else None
        self._last_pose: tuple[float | None, Pose2D | None] = (None, None)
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
        return self.tracker.update(stamp, m.positions, m.noise, delays)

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
        with np.errstate(invalid="ignore"):
            valid = np.isfinite(r) & (r >= max(self.range_min, 1e-6)) & (r <= self.range_max)
        beam = np.flatnonzero(valid)
        points = r[beam, None] * self._directions[beam]  # sensor frame, in beam order
        c, s = math.cos(yaw), math.sin(yaw)
        rotation = np.array([[c, -s], [s, c]])
        memory = self.memory if pose is not None else None  # what stands still is only known in a world frame
        if motion is not None:  # each return where the sensor was when its beam was taken
            points = _swept(points, motion, time_increment * beam)
        returns = points @ rotation.T + (x, y) if memory is not None else points
        if memory is not None:
            memory.update(stamp, (x, y), returns)
        labels = self._clusters(points, r[beam], beam)
        count = int(labels.max()) + 1 if labels.size else 0
        size = np.bincount(labels, minlength=count)
        first, last = _ends(labels, count)
        width = np.hypot(*(points[last] - points[first]).T) if count else np.zeros(0)
        keep = (size >= self.config.min_beams) & (width <= self.config.max_width)
        if memory is not None:
            candidate = keep[labels]
            static = np.bincount(labels[candidate], weights=memory.static(returns[candidate]), minlength=count)
            keep &= static < memory.config.static_share * size
        mean = np.stack([np.bincount(labels, weights=points[:, i], minlength=count) for i in (0, 1)], axis=1)
        mean = mean[keep] / size[keep, None]
        closest = _nearest(r[beam], labels, count)[keep]
        radius = np.clip(0.5 * width[keep], self.config.leg_radius, self.config.radius_max)
        round_ = (width[keep] <= self.config.leg_width) | _bulges(mean, points[first[keep]], points[last[keep]])
        centres = _circle_centres(mean, np.where(round_, radius, 0.0)) @ rotation.T + (x, y)
        ends = np.stack((beam[first[keep]], beam[last[keep]]), axis=1)
        chord = (points[last[keep]] - points[first[keep]]) @ rotation.T
        hidden = (~round_ & (width[keep] > self.config.leg_width)
                  & (self._hidden(ends[:, 0], -1, r) | self._hidden(ends[:, 1], 1, r)))
        along = np.where(hidden, self.config.occluded_noise, 0.0)
        return self._pair_legs(centres, width[keep], ends, beam[closest], r, _along(chord, along))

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

    def _hidden(self, end: np.ndarray, step: int, r: np.ndarray) -> np.ndarray:
        """Whether the beam beyond each segment end (``step`` -1: before the first, 1: after the last)
        has no return or a nearer one, or lies outside the view."""
        n = self.geometry.n_points
        beyond = end + step
        outside = (beyond < 0) | (beyond >= n)
        if self.geometry.sees_360:
            beyond, outside = beyond % n, np.zeros(len(end), dtype=bool)
        beyond = np.clip(beyond, 0, n - 1)
        with np.errstate(invalid="ignore"):
            return outside | ~np.isfinite(r[beyond]) | (r[beyond] < self.range_min) | (r[beyond] < r[end])

    def _clusters(self, points: np.ndarray, ranges: np.ndarray, beam: np.ndarray) -> np.ndarray:
        """Segment label of each return (in beam order); a full circle's last segment joins its first if close."""
        if len(points) == 0:
            return np.zeros(0, dtype=np.intp)
        gap = np.hypot(*np.diff(points, axis=0).T) > self._threshold(ranges[:-1], np.diff(beam))
        labels = np.concatenate(([0], np.cumsum(gap))).astype(np.intp)
        wrap = self.geometry.n_points - beam[-1] + beam[0]
        if (self.geometry.sees_360 and labels[-1] > 0
                and np.hypot(*(points[0] - points[-1])) <= self._threshold(ranges[-1:], np.array([wrap]))[0]):
            labels[labels == labels[-1]] = 0
        return labels

    def _threshold(self, ranges: np.ndarray, beams_apart: np.ndarray) -> np.ndarray:
        """Largest distance between consecutive returns of one segment, ``beams_apart`` beams apart at ``ranges``."""
        config = self.config
        spacing = ranges * beams_apart * abs(self.geometry.angle_increment) / math.sin(config.grazing_angle)
        return np.clip(spacing, config.cluster_distance, config.cluster_distance_max)

    def _pair_legs(self, centres: np.ndarray, widths: np.ndarray, ends: np.ndarray, closest: np.ndarray,
                   ranges: np.ndarray, along: np.ndarray) -> Measurements:
        """Closest pairs of legs first; unpaired legs and other segments pass alone."""
        config = self.config
        is_leg = widths <= config.leg_width if config.pair_legs else np.zeros(len(widths), dtype=bool)
        legs = np.flatnonzero(is_leg)
        order: list[tuple[int, ...]] = []
        if legs.size >= 2:
            d = np.hypot(*(centres[legs, None, :] - centres[None, legs, :]).transpose(2, 0, 1))
            i, j = np.triu_indices(legs.size, 1)
            close = np.flatnonzero(d[i, j] <= config.pair_distance)
            paired: set[int] = set()
            for k in close[np.argsort(d[i[close], j[close]], kind="stable")]:
                a, b = int(legs[i[k]]), int(legs[j[k]])
                if a not in paired and b not in paired:
                    paired.update((a, b))
                    order.append((a, b))
            order += [(k,) for k in range(len(centres)) if k not in paired]
        else:
            order = [(k,) for k in range(len(centres))]
        return self._measurements(order, centres, widths, ends, closest, is_leg, ranges, along)

    def _measurements(self, order: list[tuple[int, ...]], centres: np.ndarray, widths: np.ndarray,
                      ends: np.ndarray, closest: np.ndarray, is_leg: np.ndarray, ranges: np.ndarray,
                      along: np.ndarray) -> Measurements:
        """One measurement per group of segments (a pair of legs, or one segment)."""
        config, n = self.config, self.geometry.n_points
        k = len(order)
        positions, noise = np.zeros((k, 2)), np.zeros((k, 2, 2))
        legs, beams = np.zeros(k, dtype=np.int64), np.zeros((k, 2), dtype=np.intp)
        near, width = np.zeros(k, dtype=np.intp), np.zeros(k)
        for m, group in enumerate(order):
            if len(group) == 2:
                a, b = group
                # the pair runs from the leg met first to the other, the shorter way round the scan
                a, b = (a, b) if (ends[b, 0] - ends[a, 0]) % n <= (ends[a, 0] - ends[b, 0]) % n else (b, a)
                positions[m] = 0.5 * (centres[a] + centres[b])
                noise[m], legs[m] = config.person_noise**2 * np.eye(2), 2
                beams[m] = ends[a, 0], ends[b, 1]
                near[m] = closest[a] if ranges[closest[a]] <= ranges[closest[b]] else closest[b]
                width[m] = _chord(ranges, self._directions, ends[a, 0], ends[b, 1])
            else:
                (a,) = group
                positions[m] = centres[a]
                noise[m] = (config.leg_noise if is_leg[a] else config.object_noise) ** 2 * np.eye(2) + along[a]
                legs[m] = 1 if is_leg[a] else 0
                beams[m], near[m], width[m] = ends[a], closest[a], widths[a]
        return Measurements(positions, noise, legs, beams, near, width)


def _middle(beams: np.ndarray, n: int) -> np.ndarray:
    """The middle beam of each (first, last) pair, the short way round."""
    return (beams[:, 0] + ((beams[:, 1] - beams[:, 0]) % n) / 2.0) % n


def _swept(points: np.ndarray, motion: np.ndarray, delay: np.ndarray) -> np.ndarray:
    """Sensor-frame points (N, 2) taken ``delay`` (N,) s after the stamp by a sensor moving at ``motion``
    (vx, vy, yaw rate, its own frame), in the sensor frame at the stamp."""
    turn = motion[2] * delay
    c, s = np.cos(turn), np.sin(turn)
    x, y = points[:, 0], points[:, 1]
    return np.stack((c * x - s * y + motion[0] * delay, s * x + c * y + motion[1] * delay), axis=1)


def _along(chord: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """(K, 2, 2) covariances of ``sigma`` (m) along each chord (K, 2), none across."""
    u = chord / np.maximum(np.hypot(chord[:, 0], chord[:, 1]), 1e-9)[:, None]
    return (sigma**2)[:, None, None] * u[:, :, None] * u[:, None, :]


def _chord(ranges: np.ndarray, directions: np.ndarray, first: int, last: int) -> float:
    """Distance between the returns of two beams."""
    return float(np.hypot(*(ranges[last] * directions[last] - ranges[first] * directions[first])))


def _nearest(ranges: np.ndarray, labels: np.ndarray, count: int) -> np.ndarray:
    """Index (among the returns) of each segment's nearest return."""
    if count == 0:
        return np.zeros(0, dtype=np.intp)
    order = np.lexsort((ranges, labels))  # by segment, nearest first
    starts = np.flatnonzero(np.diff(labels[order], prepend=-1))
    return order[starts]


def _bulges(centroids: np.ndarray, first: np.ndarray, last: np.ndarray) -> np.ndarray:
    """Whether each segment's returns bulge toward the sensor like a circle's (centroid at least
    ``ROUND`` of the width in front of the chord between its ends), not lie flat like a wall's."""
    chord = last - first
    width = np.maximum(np.hypot(chord[:, 0], chord[:, 1]), 1e-9)

    def side(p: np.ndarray) -> np.ndarray:  # signed distance of p from the chord's line
        return (chord[:, 0] * (p[..., 1] - first[:, 1]) - chord[:, 1] * (p[..., 0] - first[:, 0])) / width

    towards_sensor = np.sign(side(np.zeros((1, 2))))
    return side(centroids) * towards_sensor >= ROUND * width


def _circle_centres(centroids: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """Centres of circles of ``radius`` whose visible arcs have their centroids at ``centroids`` (K, 2).

    A circle seen from distance D shows an arc of half angle t (cos t = R/D)
    whose centroid lies ``D * shortfall`` short of the centre, along the
    bearing; two fixed-point steps from ``c + 0.8 R`` reach millimetres.
    """
    c = np.maximum(np.hypot(centroids[:, 0], centroids[:, 1]), 1e-9)
    distance = c + 0.8 * radius
    for _ in range(2):
        sin_p = np.minimum(radius / distance, 1.0)
        t = np.arccos(sin_p)
        distance = c + distance * 0.5 * sin_p * (sin_p + t / np.maximum(np.sin(t), 1e-9))
    return centroids * (distance / c)[:, None]


def _ends(labels: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray]:
    """Index of the first and last return of each segment (a joined wrap-around segment: its two far ends)."""
    if count == 0:
        return np.zeros(0, dtype=np.intp), np.zeros(0, dtype=np.intp)
    boundaries = np.flatnonzero(np.diff(labels)) + 1
    starts = np.concatenate(([0], boundaries))
    stops = np.concatenate((boundaries - 1, [len(labels) - 1]))
    first = np.empty(count, dtype=np.intp)
    last = np.empty(count, dtype=np.intp)
    # for a segment split in two pieces (joined across the seam), the later piece's start and the earlier's stop
    first[labels[starts[::-1]]] = starts[::-1]
    last[labels[stops]] = stops
    if labels[-1] == 0 and len(starts) > 1:
        first[0], last[0] = starts[-1], stops[0]
    return first, last


__all__ = ["Measurements", "TrackLayer", "TrackLayerConfig"]
