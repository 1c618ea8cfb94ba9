"""The bank of Algorithm 1: the last ``m`` scans of one sensor, and the moving objects found in them."""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Mapping, Sequence

import numpy as np

from detector import geometry
from detector.confidence import ConfidenceFunction, PaperConfidence
from detector.config import BankConfig, bank_size_for_rate
from detector.frames import WORLD_FRAMES, relative_pose, validate_poses
from detector.objects import FrameColumns, MovingObjectArray
from detector.segmentation import ScanGeometry, Segments, segment
from detector.tracking import NO_PARENT, compensated_seeds, follow, link_to_previous

if TYPE_CHECKING:
    from detector.pointcloud import CloudProjection

DEFAULT_FRAMES = ("base_link", "odom", "map")
_STILL = 1e-6  # below this relative motion (m, rad) the sensor is taken as not having moved


@dataclass(frozen=True)
class _Slot:
    """One scan in the bank: its stamp, segmentation, sensor poses and link to the previous scan."""

    stamp: float
    segments: Segments
    poses: dict[str, np.ndarray]
    parent: np.ndarray


class Bank:
    """Finds moving objects in a stream of 2D polar scans from one sensor (Algorithm 1).

    Parameters
    ----------
    config:
        Thresholds and options; ``BankConfig.lidar()`` by default.
    angle_min, angle_increment, n_points:
        Beam ``i`` points at ``angle_min + i * angle_increment`` (rad, CCW).
    range_min, range_max:
        The sensor's limits; readings outside them are no return, as in ROS.
    sensor_frame:
        Name of the sensor's own frame (the frame of the top-level vectors).
    name:
        Name of this source, reported as the arrays' ``origin``.
    frames:
        Frames in which objects are wanted; a frame whose pose is missing at the
        newest or oldest scan is left out and makes ``transform_ok`` false.
    confidence:
        ``fn(obj, config, dt, width_old, transform_ok) -> float``; the paper's Eq. 1 by default.
    """

    def __init__(
        self,
        config: BankConfig | None = None,
        *,
        angle_min: float,
        angle_increment: float,
        n_points: int,
        range_min: float = 0.0,
        range_max: float = math.inf,
        sensor_frame: str = "sensor",
        name: str = "bank",
        frames: Sequence[str] = DEFAULT_FRAMES,
        confidence: ConfidenceFunction | None = None,
    ) -> None:
        self.config = BankConfig.lidar() if config is None else config
        if not isinstance(self.config, BankConfig):
            raise TypeError(f"config must be a BankConfig, got {type(self.config).__name__}")
        self.geometry = _checked_geometry(angle_min, angle_increment, n_points)
        if not (range_min >= 0 and range_max > range_min):
            raise ValueError(f"need 0 <= range_min < range_max, got {range_min} and {range_max}")
        if sensor_frame in frames:
            raise ValueError(f"sensor_frame {sensor_frame!r} must differ from the requested frames {list(frames)}")
        self.range_min = float(range_min)
        self.range_max = float(range_max)
        self.sensor_frame = sensor_frame
        self.name = name
        self.frames = tuple(frames)
        self.confidence = PaperConfidence() if confidence is None else confidence
        if not callable(self.confidence):
            raise TypeError("confidence must be callable: fn(obj, config, dt, width_old, transform_ok)")
        self.angles = self.geometry.angles()
        self._unit = np.stack((np.ones(n_points), np.cos(self.angles), np.sin(self.angles)))
        self._step = abs(self.geometry.angle_increment)
        self._dist_min = max(self.config.th_dist_min, self.range_min)
        self._dist_max = min(self.config.th_dist_max, self.range_max)
        size = self.config.bank_size
        self._size: int | None = size
        self._slots: deque[_Slot] = deque(maxlen=size if size else self.config.rate_messages)
        self._first_stamp: float | None = None
        self._count = 0
        self.projection: CloudProjection | None = None

    @classmethod
    def for_cloud(cls, config: BankConfig | None, projection: CloudProjection, **kwargs: Any) -> Bank:
        """A bank fed with point clouds, projected to 2D polar scans by ``projection``."""
        bank = cls(
            BankConfig.camera() if config is None else config,
            angle_min=projection.angle_min,
            angle_increment=projection.angle_increment,
            n_points=projection.n_points,
            **kwargs,
        )
        bank.projection = projection
        return bank

    # ------------------------------------------------------------ properties
    @property
    def size(self) -> int | None:
        """Scans the bank holds (``None`` while the message rate is still being measured)."""
        return self._size

    @property
    def ready(self) -> bool:
        """True once the bank is full and reports objects."""
        return self._size is not None and len(self._slots) == self._size

    @property
    def newest_ranges(self) -> np.ndarray:
        """The newest (EMA'd) scan; +inf where there was no return."""
        if not self._slots:
            raise ValueError("the bank holds no scan yet")
        return self._slots[-1].segments.ranges

    @property
    def newest_stamp(self) -> float | None:
        return self._slots[-1].stamp if self._slots else None

    # ----------------------------------------------------------------- input
    def matches(self, angle_min: float, angle_increment: float, n_points: int) -> bool:
        """Whether a scan of this geometry fits the bank."""
        g = self.geometry
        return (
            n_points == g.n_points
            and math.isclose(angle_min, g.angle_min, abs_tol=1e-6)
            and math.isclose(angle_increment, g.angle_increment, rel_tol=1e-6, abs_tol=1e-9)
        )

    def add_laserscan(self, scan: Any, poses: Mapping[str, Sequence[float]] | None = None) -> MovingObjectArray:
        """Add a LaserScan-like record (``stamp``, ``angle_min``, ``angle_increment``, ``ranges``).

        A record whose geometry differs from the bank's raises ``ValueError``.
        """
        ranges = np.asarray(scan.ranges)
        if not self.matches(float(scan.angle_min), float(scan.angle_increment), int(ranges.shape[0])):
            g = self.geometry
            raise ValueError(
                f"{self.name}: scan geometry changed mid-stream: got angle_min={scan.angle_min}, "
                f"angle_increment={scan.angle_increment}, {ranges.shape[0]} beams; the bank has "
                f"angle_min={g.angle_min}, angle_increment={g.angle_increment}, {g.n_points} beams"
            )
        return self.add_scan(scan.stamp, ranges, poses)

    def add_cloud(
        self, stamp: float, points: np.ndarray, poses: Mapping[str, Sequence[float]] | None = None
    ) -> MovingObjectArray:
        """Project a point cloud (N, 3) to a polar scan and add it.

        An empty cloud (or one with no point in the height band) reports no
        object and leaves the bank as it was.
        """
        if self.projection is None:
            raise ValueError(f"{self.name}: add_cloud needs a bank made with Bank.for_cloud")
        ranges = self.projection.project(points)
        if not np.isfinite(ranges).any():
            self._check_stamp(_checked_stamp(stamp))
            validate_poses(poses)
            return MovingObjectArray.empty(float(stamp), self.name, self.sensor_frame)
        return self.add_scan(stamp, ranges, poses)

    def add_scan(
        self,
        stamp: float,
        ranges: np.ndarray | Sequence[float],
        poses: Mapping[str, Sequence[float]] | None = None,
    ) -> MovingObjectArray:
        """Add one scan and report the moving objects found (an empty array until the bank is full).

        ``ranges``: ``n_points`` ranges (m); NaN, +-inf and readings outside
        ``[range_min, range_max]`` are no return; negative readings raise.
        ``poses``: the sensor's ``(x, y, yaw)`` in named frames at ``stamp``.
        ``stamp`` must be later than the previous scan's.
        """
        stamp = _checked_stamp(stamp)
        self._check_stamp(stamp)
        r = self._checked_ranges(ranges)
        pose_map = validate_poses(poses)
        if self.config.alpha < 1.0 and self._slots:
            r = self._smoothed(r, self._slots[-1].segments.ranges)
        segments = segment(
            r, self.geometry,
            dist_min=self._dist_min, dist_max=self._dist_max, edge_max=self.config.th_edge_max,
        )
        previous = self._slots[-1] if self._slots else None
        parent = self._link(segments, pose_map, previous) if previous else np.full(segments.count + 1, NO_PARENT)
        self._slots.append(_Slot(stamp, segments, pose_map, parent))
        self._count += 1
        if self._first_stamp is None:
            self._first_stamp = stamp
        if self._size is None:
            self._measure_rate(stamp)
        if not self.ready:
            return MovingObjectArray.empty(stamp, self.name, self.sensor_frame)
        return self._report()

    # ------------------------------------------------------------- checking
    def _check_stamp(self, stamp: float) -> None:
        last = self.newest_stamp
        if last is not None and not stamp > last:
            raise ValueError(
                f"{self.name}: stamp {stamp!r} is not after the previous scan's {last!r}; "
                "scans must arrive in time order"
            )

    def _checked_ranges(self, ranges: np.ndarray | Sequence[float]) -> np.ndarray:
        r = np.asarray(ranges)
        if r.dtype.kind not in "fiu":
            raise TypeError(f"{self.name}: ranges must be real numbers, got dtype {r.dtype}")
        if r.shape != (self.geometry.n_points,):
            raise ValueError(
                f"{self.name}: expected {self.geometry.n_points} ranges (one per beam), got shape {r.shape}"
            )
        r = r.astype(np.float64, copy=True)
        if not (r >= 0.0).all():
            negative = np.flatnonzero(r < 0.0)
            finite_negative = negative[np.isfinite(r[negative])]
            if finite_negative.size:
                beam = finite_negative[0]
                raise ValueError(
                    f"{self.name}: negative range {r[beam]} at beam {beam}; "
                    "ranges must be >= 0 (use NaN or inf for no return)"
                )
            r[~(r >= 0.0)] = np.inf  # NaN and -inf: no return, as in ROS
        return r

    def _smoothed(self, r: np.ndarray, newest: np.ndarray) -> np.ndarray:
        """EMA against the newest stored scan where both are returns."""
        both = (r >= self.range_min) & (r <= self.range_max) & (newest <= self.range_max)
        a = self.config.alpha
        return np.where(both, a * r + (1.0 - a) * newest, r)

    def _measure_rate(self, stamp: float) -> None:
        """Automatic bank size: the reference's rule once enough messages were timed."""
        elapsed = stamp - self._first_stamp
        if self._count < 2 or (elapsed < self.config.rate_window and self._count < self.config.rate_messages):
            return
        rate = (self._count - 1) / elapsed
        self._size = bank_size_for_rate(rate, self.config.bank_span)
        self._slots = deque(self._slots, maxlen=self._size)

    # -------------------------------------------------------------- tracking
    def _link(self, segments: Segments, poses: dict[str, np.ndarray], previous: _Slot) -> np.ndarray:
        cfg = self.config
        seeds = expected = None
        if cfg.ego_compensation:
            moved = self._motion(previous.poses, poses)
            if moved is not None:
                seeds, expected = compensated_seeds(segments, moved, self.geometry, self._unit)
        return link_to_previous(
            segments, previous.segments,
            pts_min=cfg.th_pts_min, width_max=cfg.th_width_max, dist_delta_max=cfg.th_dist_delta_max,
            seeds=seeds, expected_range=expected,
        )

    @staticmethod
    def _motion(older: dict[str, np.ndarray], newer: dict[str, np.ndarray]) -> np.ndarray | None:
        """The newer sensor pose in the older sensor frame, from a world frame both scans have."""
        for frame in WORLD_FRAMES:
            if frame in older and frame in newer:
                rel = relative_pose(older[frame], newer[frame])
                return rel if np.abs(rel).max() > _STILL else None
        return None

    # ------------------------------------------------------------- reporting
    def _report(self) -> MovingObjectArray:
        slots = self._slots
        newest, oldest = slots[-1], slots[0]
        new_seg, old_seg = newest.segments, oldest.segments
        parents = [slots[i].parent for i in range(len(slots) - 1, 0, -1)]
        old_runs = follow(parents, np.arange(new_seg.count))
        runs = (old_runs != NO_PARENT).nonzero()[0]
        if runs.size == 0:
            return self._empty()
        old_runs = old_runs[runs]
        cfg = self.config
        beams, mask = geometry.run_beams(new_seg, runs)
        if cfg.position_estimate == "centre":
            p_new, p_old = self._centres(new_seg, old_seg, runs, old_runs, beams, mask)
        else:
            p_new = geometry.surface_points(new_seg, runs, self._unit)
            p_old = geometry.surface_points(old_seg, old_runs, self._unit)
        closest = geometry.closest_beams(new_seg, beams, mask)
        closest_xy = new_seg.ranges[closest][:, None] * self._unit[1:, closest].T
        dt = newest.stamp - oldest.stamp
        names = [self.sensor_frame] + [f for f in newest.poses if f in oldest.poses]
        position, velocity, closest_point = self._in_frames(names, newest.poses, oldest.poses, p_new, p_old, closest_xy, dt)
        world = next((names.index(f) for f in WORLD_FRAMES if f in names), 0)
        keep = np.hypot(velocity[world, :, 0], velocity[world, :, 1]) >= cfg.th_speed_min
        if cfg.shadow_suppression and keep.any():
            moved = self._motion(oldest.poses, newest.poses)
            keep &= ~self._shadowed(new_seg, old_seg, runs, old_runs, beams, mask, moved)
        if not keep.any():
            return self._empty()
        if not keep.all():
            runs, old_runs, closest, p_old = runs[keep], old_runs[keep], closest[keep], p_old[keep]
            position, velocity, closest_point = position[:, keep], velocity[:, keep], closest_point[:, keep]
        frames = {
            name: FrameColumns(position[i], velocity[i], closest_point[i]) for i, name in enumerate(names)
        }
        transform_ok = all(f in frames for f in self.frames)
        width = geometry.seen_widths(new_seg, runs, self._step)
        width_old = geometry.seen_widths(old_seg, old_runs, self._step)
        batch = getattr(self.confidence, "batch", None)
        if batch is None:
            array = self._array(newest.stamp, oldest.stamp, frames, new_seg, runs, closest, width, width_old, p_old, transform_ok)
            confidence = self._checked_confidence(
                [self.confidence(o, cfg, dt, float(w), transform_ok) for o, w in zip(array, width_old)], len(array)
            )
            array = array.with_confidence(confidence)
            reported = confidence >= cfg.th_conf_min
            return array if reported.all() else array.select(reported)
        confidence = self._checked_confidence(batch(width, width_old, new_seg.mean[runs], cfg, dt, transform_ok), runs.size)
        reported = confidence >= cfg.th_conf_min
        if not reported.any():
            return self._empty()
        if not reported.all():
            runs, closest, width, width_old, p_old = (a[reported] for a in (runs, closest, width, width_old, p_old))
            confidence = confidence[reported]
            frames = {
                name: FrameColumns(c.positions[reported], c.velocities[reported], c.closest_points[reported])
                for name, c in frames.items()
            }
        array = self._array(newest.stamp, oldest.stamp, frames, new_seg, runs, closest, width, width_old, p_old, transform_ok)
        return array.with_confidence(confidence)

    def _centres(
        self,
        new_seg: Segments,
        old_seg: Segments,
        runs: np.ndarray,
        old_runs: np.ndarray,
        beams: np.ndarray,
        mask: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Object centres in the newest and oldest scans, with one radius per object for both.

        A radius measured in beams jumps by a beam's worth from scan to scan;
        sharing it keeps that jitter out of the velocity.
        """
        old_beams, old_mask = geometry.run_beams(old_seg, old_runs)
        c_new = geometry.centroids(new_seg, beams, mask, self._unit)
        c_old = geometry.centroids(old_seg, old_beams, old_mask, self._unit)
        r_max = self.config.radius_max
        radius = 0.5 * (
            geometry.circle_radii(c_new, new_seg.length[runs], self._step, r_max)
            + geometry.circle_radii(c_old, old_seg.length[old_runs], self._step, r_max)
        )
        return geometry.centres(c_new, radius), geometry.centres(c_old, radius)

    def _empty(self) -> MovingObjectArray:
        return MovingObjectArray.empty(self._slots[-1].stamp, self.name, self.sensor_frame)

    def _shadowed(
        self,
        new_seg: Segments,
        old_seg: Segments,
        runs: np.ndarray,
        old_runs: np.ndarray,
        beams: np.ndarray,
        mask: np.ndarray,
        moved: np.ndarray | None,
    ) -> np.ndarray:
        """Runs whose apparent motion comes from a changing occlusion of a static surface."""
        cfg = self.config
        wraps = self.geometry.sees_360
        occluded = geometry.occluded_ends(new_seg, runs, cfg.th_edge_max, wraps)
        occluded |= geometry.occluded_ends(old_seg, old_runs, cfg.th_edge_max, wraps)
        if not occluded.any():
            return occluded
        r_new = new_seg.ranges[beams]
        if moved is None:
            expected, observed = r_new, old_seg.ranges[beams]
        else:
            # Where the oldest sensor pose would have seen the newest beams' points.
            x = r_new * self._unit[1, beams]
            y = r_new * self._unit[2, beams]
            c, s = math.cos(moved[2]), math.sin(moved[2])
            px, py = c * x - s * y + moved[0], s * x + c * y + moved[1]
            old_beams, inside = self.geometry.beam_of(np.arctan2(py, px))
            expected = np.hypot(px, py)
            observed = np.where(inside, old_seg.ranges[old_beams], np.inf)
        share = geometry.static_share(expected, observed, mask, cfg.static_tolerance)
        return occluded & (share >= cfg.static_fraction)

    @staticmethod
    def _in_frames(
        names: list[str],
        new_poses: dict[str, np.ndarray],
        old_poses: dict[str, np.ndarray],
        p_new: np.ndarray,
        p_old: np.ndarray,
        closest_xy: np.ndarray,
        dt: float,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Positions, velocities and closest points (F, K, 2) in the sensor frame and the posed frames.

        New points move with the newest scan's pose, old ones with the oldest's.
        """
        k = p_new.shape[0]
        posed = names[1:]
        points = np.concatenate((p_new, closest_xy, p_old))
        out = np.empty((len(names), 3 * k, 2))
        out[0] = points
        if posed:
            pose = np.empty((len(posed), 3 * k, 3))
            pose[:, : 2 * k] = np.array([new_poses[f] for f in posed])[:, None, :]
            pose[:, 2 * k :] = np.array([old_poses[f] for f in posed])[:, None, :]
            c, s = np.cos(pose[..., 2]), np.sin(pose[..., 2])
            x, y = points[:, 0], points[:, 1]
            out[1:, :, 0] = c * x - s * y + pose[..., 0]
            out[1:, :, 1] = s * x + c * y + pose[..., 1]
        position, closest_point, old = out[:, :k], out[:, k : 2 * k], out[:, 2 * k :]
        return position, (position - old) / dt, closest_point

    def _array(
        self,
        stamp: float,
        stamp_old: float,
        frames: dict[str, FrameColumns],
        seg: Segments,
        runs: np.ndarray,
        closest: np.ndarray,
        width: np.ndarray,
        width_old: np.ndarray,
        p_old: np.ndarray,
        transform_ok: bool,
    ) -> MovingObjectArray:
        begin, end = seg.begin[runs], seg.end[runs]
        angles, ranges = self.angles, seg.ranges
        beams = np.empty((runs.shape[0], 2), dtype=np.intp)
        beams[:, 0] = begin
        beams[:, 1] = end
        return MovingObjectArray(
            stamp=stamp,
            stamp_old=stamp_old,
            origin=self.name,
            sensor_frame=self.sensor_frame,
            frames=frames,
            seen_width=width,
            angle_begin=angles[begin],
            angle_end=angles[end],
            distance_at_angle_begin=ranges[begin],
            distance_at_angle_end=ranges[end],
            distance=seg.mean[runs],
            closest_distance=ranges[closest],
            angle_for_closest_distance=angles[closest],
            confidence=np.zeros(runs.shape[0]),
            width_old=width_old,
            positions_old=p_old,
            beams=beams,
            transform_ok=transform_ok,
        )

    def _checked_confidence(self, values: Any, count: int) -> np.ndarray:
        values = np.asarray(values, dtype=float)
        if values.shape != (count,) or not np.isfinite(values).all():
            raise ValueError(f"{self.name}: the confidence function must return one finite number per object")
        return values


def _checked_geometry(angle_min: float, angle_increment: float, n_points: int) -> ScanGeometry:
    if isinstance(n_points, bool) or not isinstance(n_points, (int, np.integer)) or n_points < 2:
        raise ValueError(f"n_points must be an integer >= 2, got {n_points!r}")
    if not (math.isfinite(angle_min) and math.isfinite(angle_increment) and angle_increment != 0):
        raise ValueError(
            f"angle_min must be finite and angle_increment finite and non-zero, got {angle_min}, {angle_increment}"
        )
    if int(n_points) * abs(angle_increment) > 2.0 * math.pi * 1.01:
        raise ValueError(
            f"{n_points} beams of {angle_increment} rad cover more than a full turn; check angle_increment"
        )
    return ScanGeometry(float(angle_min), float(angle_increment), int(n_points))


def _checked_stamp(stamp: float) -> float:
    if isinstance(stamp, bool) or not isinstance(stamp, (int, float, np.integer, np.floating)):
        raise TypeError(f"stamp must be a number of seconds, got {stamp!r}")
    value = float(stamp)
    if not math.isfinite(value):
        raise ValueError(f"stamp must be finite, got {stamp!r}")
    return value
