"""The bank of Algorithm 1: the last ``m`` scans of one sensor, and the moving objects found in them."""

from __future__ import annotations

import copy
import math
from collections import deque
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Mapping, Sequence

import numpy as np

from detector.confidence import ConfidenceFunction, ConstantConfidence, PaperConfidence
from detector.compile import COMPILED
from detector.config import MAX_BANK_SIZE, BankConfig, bank_size_for_rate
from detector.frames import TRACK_FRAMES, WORLD_FRAMES, Pose2D, relative_pose, validate_poses
from detector.objects import MovingObjectArray, TableFrames
from detector import reporting as rep
from detector.reporting import FIXED_COLUMNS, FRAME_COLUMNS, at_stamps, followed_runs, report_rows, scored_rows
from detector.segmentation import ScanGeometry, Segments
from detector.track_layer import TrackLayer
from detector.track_report import sensor_covariances, track_rows
from detector.tracking import NO_PARENT, NOT_MOVED, History, follow, segment_and_link

if TYPE_CHECKING:
    from detector.pointcloud import CloudProjection

DEFAULT_FRAMES = ("base_link", "odom", "map")
_STILL = 1e-6  # below this relative motion (m, rad) the sensor is taken as not having moved
STAMP_LIMIT = 1e10
"""Largest ``|stamp|`` (s): year 2286 in seconds since 1970, where a float still resolves 2 microseconds."""
MIN_SCAN_GAP = 1e-7
"""Shortest time (s) from one scan to the next: closer stamps are duplicates or not in seconds."""
# Runs whose surface point moves slower than this share of th_speed_min are not examined further.
# Exact for the paper's surface position; for centres it leaves room for a surface point that
# moves slower than the centre (an object crossing close by).
_PREFILTER = {"surface": 1.0, "centre": 0.5}
_STILL_POSE = (0.0, 0.0, 0.0)
_NO_POSES = np.empty((0, 4))
_NO_LINKS = np.full(1, NO_PARENT)
_UNSET = object()
_NO_IDS = np.zeros(0, dtype=np.int64)
_NO_COVARIANCES = np.zeros((0, 2, 2))
_OWN_CONFIDENCES = (PaperConfidence, ConstantConfidence)  # their results need no checking
_FramePlan = tuple[tuple[str, ...], int, bool, "list[int] | None", "list[int] | None"]


@dataclass(frozen=True)
class _Slot:
    """One scan in the bank: its stamp, segmentation, sensor poses and link to the previous scan."""

    stamp: float
    ranges: np.ndarray
    """The (EMA'd) ranges; +inf where there was no return."""
    segments: Segments | None
    """Algorithm 1's runs (None with the track layer, which segments the scan itself)."""
    poses: dict[str, Pose2D]
    parent: np.ndarray
    rows: np.ndarray
    """(F, 4) rows of x, y, cos yaw, sin yaw of ``poses``, in their order."""
    time_increment: float
    """Time (s) from one beam of the scan to the next."""
    motion: Pose2D | None
    """The sensor pose in the previous scan's sensor frame, when ego compensation seeded by it."""

    @classmethod
    def make(
        cls, stamp: float, ranges: np.ndarray, segments: Segments | None, poses: dict[str, Pose2D],
        parent: np.ndarray, time_increment: float, motion: Pose2D | None,
    ) -> _Slot:
        """The slot of a scan, with its pose rows."""
        rows = np.array([(x, y, math.cos(yaw), math.sin(yaw)) for x, y, yaw in poses.values()]) if poses else _NO_POSES
        return cls(stamp, ranges, segments, poses, parent, rows, time_increment, motion)

    def pose_rows(self, index: list[int] | None) -> np.ndarray:
        """The rows of the poses at ``index`` (``None``: all, in their order)."""
        return self.rows if index is None else self.rows[index]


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
    time_increment:
        Time (s) from one beam to the next of a spinning sensor (LaserScan's
        ``time_increment``: beam ``i`` taken at ``stamp + i * time_increment``,
        negative when the last beam comes first); 0 for a sensor that takes
        all its beams at once. A scan may give its own (:meth:`add_scan`).
    sensor_frame:
        Name of the sensor's own frame (the frame of the top-level vectors).
    name:
        Name of this source, reported as the arrays' ``origin``.
    frames:
        Frames in which objects are wanted; a frame whose pose is missing at the
        newest or oldest scan is left out and makes ``transform_ok`` false.
    confidence:
        ``fn(obj, config, dt, width_old, transform_ok) -> float``; by default the paper's Eq. 1, and
        with the track layer the probability that the track moves faster than its ``min_speed``.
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
        time_increment: float = 0.0,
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
        self.time_increment = _checked_time_increment(time_increment, n_points)
        self.sensor_frame = sensor_frame
        self.name = name
        self.frames = tuple(frames)
        self.confidence = PaperConfidence() if confidence is None else confidence
        if not callable(self.confidence):
            raise TypeError("confidence must be callable: fn(obj, config, dt, width_old, transform_ok)")
        self.angles = self.geometry.angles()
        self._unit = np.stack((np.ones(n_points), np.cos(self.angles), np.sin(self.angles)))
        self._step = abs(self.geometry.angle_increment)
        self._cos, self._sin = self._unit[1].tolist(), self._unit[2].tolist()
        self._dist_min = max(self.config.th_dist_min, self.range_min)
        self._dist_max = min(self.config.th_dist_max, self.range_max)
        size = self.config.bank_size
        self._size: int | None = size
        self._slots: deque[_Slot] = deque(maxlen=size if size else self.config.rate_messages)
        self._first_stamp: float | None = None
        self._count = 0
        self._links: np.ndarray | None = self._ring(size) if COMPILED and size else None
        self.projection: CloudProjection | None = None
        self._no_objects: dict[tuple[str, ...], MovingObjectArray] = {}
        self._plans: dict[tuple[tuple[str, ...], tuple[str, ...]], _FramePlan] = {}
        cfg, g = self.config, self.geometry
        self.track_layer = None if cfg.track_layer is None else TrackLayer(
            cfg.track_layer, angle_min=g.angle_min, angle_increment=g.angle_increment, n_points=g.n_points,
            range_min=self._dist_min, range_max=self._dist_max,
        )
        """The track layer (None: Algorithm 1's report); see :mod:`detector.track_layer`."""
        self._confidence_given = confidence is not None
        self._track_frame: str | None | object = _UNSET
        """The frame the track layer tracks in: its first scan's ``odom``, else ``map``, else the sensor's (None)."""
        self._thresholds = (  # report_rows' settings, in its order
            cfg.th_speed_min, cfg.move_beams, _PREFILTER[cfg.position_estimate], cfg.position_estimate == "centre",
            cfg.radius_max, self._step, cfg.shadow_suppression, cfg.th_edge_max, g.sees_360,
            cfg.static_tolerance, cfg.static_fraction, g.angle_min, g.angle_increment,
        )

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
        return self._slots[-1].ranges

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
        """Add a LaserScan-like record (``stamp``, ``angle_min``, ``angle_increment``, ``ranges``, and
        ``time_increment`` if it has one).

        A record whose geometry differs from the bank's raises ``ValueError``; one without those
        attributes, ``TypeError``.
        """
        missing = [name for name in ("stamp", "angle_min", "angle_increment", "ranges") if not hasattr(scan, name)]
        if missing:
            raise TypeError(f"{self.name}: expected a LaserScan-like record, but it has no attribute(s) {missing}")
        ranges = np.asarray(scan.ranges)
        if ranges.ndim != 1:  # add_scan names what is wrong with them
            return self.add_scan(scan.stamp, ranges, poses, getattr(scan, "time_increment", None))
        angle_min, angle_increment = _checked_angle("angle_min", scan.angle_min), _checked_angle(
            "angle_increment", scan.angle_increment
        )
        if not self.matches(angle_min, angle_increment, int(ranges.shape[0])):
            g = self.geometry
            raise ValueError(
                f"{self.name}: scan geometry changed mid-stream: got angle_min={scan.angle_min}, "
                f"angle_increment={scan.angle_increment}, {ranges.shape[0]} beams; the bank has "
                f"angle_min={g.angle_min}, angle_increment={g.angle_increment}, {g.n_points} beams"
            )
        return self.add_scan(scan.stamp, ranges, poses, getattr(scan, "time_increment", None))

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
            stamp = _checked_stamp(stamp)
            self._check_stamp(stamp)
            pose_map = self._checked_poses(poses)
            return self._nothing_seen(stamp, pose_map, self._slots[0].poses if self._slots else pose_map)
        return self.add_scan(stamp, ranges, poses)

    def add_scan(
        self,
        stamp: float,
        ranges: np.ndarray | Sequence[float],
        poses: Mapping[str, Sequence[float]] | None = None,
        time_increment: float | None = None,
    ) -> MovingObjectArray:
        """Add one scan and report the moving objects found (an empty array until the bank is full).

        ``ranges``: ``n_points`` ranges (m); NaN, +-inf and readings outside
        ``[range_min, range_max]`` are no return; negative readings raise.
        ``poses``: the sensor's ``(x, y, yaw)`` in named frames at ``stamp``
        (not in its own frame; see :func:`detector.frames.validate_poses` for
        their limits). ``stamp`` (s, within ``STAMP_LIMIT``) must be at least
        ``MIN_SCAN_GAP`` after the previous scan's. ``time_increment``: this
        scan's time between beams (s); ``None``: the bank's. An input that
        raises leaves the bank as it was; so does a scan on whose objects the
        confidence function fails. A measured rate that asks for more than
        ``MAX_BANK_SIZE`` scans raises.
        """
        stamp = _checked_stamp(stamp)
        self._check_stamp(stamp)
        spin = self.time_increment if time_increment is None else _checked_time_increment(
            time_increment, self.geometry.n_points
        )
        r = self._checked_ranges(ranges)
        pose_map = self._checked_poses(poses)
        size = self._measured_size(stamp) if self._size is None else None
        if self.config.alpha < 1.0 and self._slots:
            r = self._smoothed(r, self._slots[-1].ranges)
        if self.track_layer is not None:
            return self._add_to_track_layer(stamp, r, pose_map, spin, size)
        previous = self._slots[-1] if self._slots else None
        cfg = self.config
        moved = self._motion(previous.poses, pose_map) if previous and cfg.ego_compensation else None
        history = self._history(stamp) if cfg.predictive_seeding and len(self._slots) >= 2 else None
        segments, parent = segment_and_link(
            r, self.geometry, self._unit, previous.segments if previous else None, moved,
            dist_min=self._dist_min, dist_max=self._dist_max, edge_max=cfg.th_edge_max,
            pts_min=cfg.th_pts_min, width_max=cfg.th_width_max, dist_delta_max=cfg.th_dist_delta_max, history=history,
        )
        # A user's confidence function may fail on this scan's objects: then the bank forgets the scan.
        saved = None if isinstance(self.confidence, _OWN_CONFIDENCES) else self._state()
        self._slots.append(_Slot.make(stamp, r, segments, pose_map, parent, spin, moved))
        if self._links is not None:
            self._keep_links(self._count, parent)
        self._count += 1
        if self._first_stamp is None:
            self._first_stamp = stamp
        if size is not None:
            self._resize(size)
        if not self.ready:
            return self._nothing_seen(stamp, pose_map, self._slots[0].poses)
        if saved is None:
            return self._report()
        try:
            return self._report()
        except Exception:
            self._slots, self._links, self._count, self._first_stamp, self._size = saved
            raise

    def _add_to_track_layer(
        self, stamp: float, r: np.ndarray, pose_map: dict[str, Pose2D], spin: float, size: int | None
    ) -> MovingObjectArray:
        """:meth:`add_scan` with the track layer: store the scan, update the tracks, report the moving ones."""
        # A user's confidence function may fail on this scan's objects: then the bank forgets the scan.
        saved = (copy.deepcopy(self.track_layer), self._state()) if self._confidence_given else None
        try:
            return self._track(stamp, r, pose_map, spin, size)
        except Exception:
            if saved is not None:
                self.track_layer, (self._slots, self._links, self._count, self._first_stamp, self._size) = saved
            raise

    def _track(
        self, stamp: float, r: np.ndarray, pose_map: dict[str, Pose2D], spin: float, size: int | None
    ) -> MovingObjectArray:
        layer = self.track_layer
        if not self._slots and self._track_frame is _UNSET:
            self._track_frame = next((f for f in TRACK_FRAMES if f in pose_map), None)
        world = self._track_frame
        spinning = spin if self.config.sweep_compensation else 0.0
        if world is None or world in pose_map:
            tracks = layer.add_scan(stamp, r, pose_map[world] if world else None, spinning)
        else:  # the scan cannot be placed in the tracks' frame: they only move on
            tracks = layer.coast(stamp)
        self._slots.append(_Slot.make(stamp, r, None, pose_map, _NO_LINKS, spin, None))
        self._count += 1
        if self._first_stamp is None:
            self._first_stamp = stamp
        if size is not None:
            self._size = size
            self._slots = deque(self._slots, maxlen=size)
        newest, oldest = self._slots[-1], self._slots[0]
        names, _, transform_ok, new_index, old_index = self._frame_plan(tuple(newest.poses), tuple(oldest.poses))
        keep, confidence = layer.reported(tracks)
        if not keep.any():
            return self._empty(stamp, names, transform_ok)
        world_poses = (newest.poses.get(world), oldest.poses.get(world)) if world else (None, None)
        table = track_rows(tracks, keep, layer.measured, tracks.widths, r, self.geometry, layer.directions,
                           world_poses,
                           stamp - oldest.stamp, newest.pose_rows(new_index), oldest.pose_rows(old_index))
        covariances = {
            "track_ids": tracks.ids[keep],
            "position_covariances": sensor_covariances(tracks.position_covariances[keep], world_poses[0]),
            "velocity_covariances": sensor_covariances(tracks.velocity_covariances[keep], world_poses[0]),
        }
        if self._confidence_given:
            array = self._array(table, names, stamp, oldest.stamp, transform_ok)._replace(**covariances)
            values = [self.confidence(o, self.config, array.dt, o.width_old, transform_ok) for o in array]
            array = array.with_confidence(self._checked_confidence(values, len(array)))
        else:
            array = self._array(table, names, stamp, oldest.stamp, transform_ok, confidence[keep])
            array = array._replace(**covariances)
        reported = array.confidence >= self.config.th_conf_min
        return array if reported.all() else array.select(reported)

    def _state(self) -> tuple[deque[_Slot], np.ndarray | None, int, float | None, int | None]:
        """Copies of what storing a scan changes."""
        links = None if self._links is None else self._links.copy()
        return deque(self._slots, maxlen=self._slots.maxlen), links, self._count, self._first_stamp, self._size

    # ------------------------------------------------------------- checking
    def _check_stamp(self, stamp: float) -> None:
        last = self.newest_stamp
        if last is not None and not stamp - last >= MIN_SCAN_GAP:
            raise ValueError(
                f"{self.name}: stamp {stamp!r} is not after the previous scan's {last!r} by at least "
                f"{MIN_SCAN_GAP:g} s; scans must arrive in time order, with stamps in seconds"
            )

    def _checked_poses(self, poses: Mapping[str, Sequence[float]] | None) -> dict[str, Pose2D]:
        pose_map = validate_poses(poses)
        if self.sensor_frame in pose_map:
            raise ValueError(
                f"{self.name}: a pose in the sensor's own frame {self.sensor_frame!r} makes no sense "
                f"(it is always (0, 0, 0)); give the sensor's pose in the other frames, such as {list(self.frames)}"
            )
        return pose_map

    def _checked_ranges(self, ranges: np.ndarray | Sequence[float]) -> np.ndarray:
        r = np.asarray(ranges)
        if r.dtype.kind not in "fiu":
            raise TypeError(f"{self.name}: ranges must be real numbers, got dtype {r.dtype}")
        if r.shape != (self.geometry.n_points,):
            raise ValueError(
                f"{self.name}: expected {self.geometry.n_points} ranges (one per beam), got shape {r.shape}"
            )
        r = r.astype(np.float64, copy=True)
        if not r.min() >= 0.0:  # NaN and negative readings (NaN propagates through min)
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

    def _measured_size(self, stamp: float) -> int | None:
        """Automatic bank size once a scan at ``stamp`` completes the rate measurement (the reference's rule),
        else ``None``; raises, before the scan is stored, when it exceeds ``MAX_BANK_SIZE``."""
        if self._first_stamp is None:
            return None
        count, elapsed, cfg = self._count + 1, stamp - self._first_stamp, self.config
        if elapsed < cfg.rate_window and count < cfg.rate_messages:
            return None
        rate = (count - 1) / elapsed
        if rate * cfg.bank_span > MAX_BANK_SIZE - 1:
            raise ValueError(
                f"{self.name}: the measured message rate of {rate:.6g} Hz would need more than "
                f"MAX_BANK_SIZE = {MAX_BANK_SIZE} scans for bank_span = {cfg.bank_span} s; check that the "
                "stamps are in seconds, or give bank_size"
            )
        return bank_size_for_rate(rate, cfg.bank_span)

    def _resize(self, size: int) -> None:
        """Keep the last ``size`` scans from now on."""
        self._size = size
        self._slots = deque(self._slots, maxlen=self._size)
        if COMPILED:
            self._links = self._ring(self._size)
            first = self._count - len(self._slots)
            for i, slot in enumerate(self._slots):
                self._keep_links(first + i, slot.parent)

    def _ring(self, size: int) -> np.ndarray:
        """Rows of parents of the bank's scans for the compiled reports, scan ``i`` in row ``i % size``."""
        return np.full((size, self.geometry.n_points + 1), NO_PARENT, dtype=np.intp)

    def _keep_links(self, index: int, parent: np.ndarray) -> None:
        """Enter the parents of scan number ``index`` in its row of the ring, padded with ``NO_PARENT``."""
        row = self._links[index % self._links.shape[0]]
        row[: parent.shape[0]] = parent
        row[parent.shape[0] :] = NO_PARENT

    # -------------------------------------------------------------- tracking
    def _history(self, stamp: float) -> History:
        """The two newest scans' links and motion, for predictive seeding of a scan at ``stamp``."""
        previous, older = self._slots[-1], self._slots[-2]
        scale = (stamp - previous.stamp) / (previous.stamp - older.stamp)
        back = NOT_MOVED if previous.motion is None else np.array(previous.motion)
        return History(previous.parent, older.segments, back, scale)

    @staticmethod
    def _motion(older: dict[str, Pose2D], newer: dict[str, Pose2D]) -> Pose2D | None:
        """The newer sensor pose in the older sensor frame, from a world frame both scans have."""
        for frame in WORLD_FRAMES:
            if frame in older and frame in newer:
                rel = relative_pose(older[frame], newer[frame])
                return rel if max(abs(rel[0]), abs(rel[1]), abs(rel[2])) > _STILL else None
        return None

    # ------------------------------------------------------------- reporting
    def _report(self) -> MovingObjectArray:
        slots = self._slots
        newest, oldest = slots[-1], slots[0]
        new_seg, old_seg = newest.segments, oldest.segments
        cfg, confidence_fn = self.config, self.confidence
        dt = newest.stamp - oldest.stamp
        names, world, transform_ok, new_index, old_index = self._frame_plan(tuple(newest.poses), tuple(oldest.poses))
        moved = self._motion(oldest.poses, newest.poses) if cfg.shadow_suppression else None
        new_poses, old_poses = newest.pose_rows(new_index), oldest.pose_rows(old_index)
        motion = (np.array(moved or _STILL_POSE), moved is not None)
        if COMPILED:
            data = (
                new_seg.table, old_seg.table, new_seg.ranges, old_seg.ranges, self._unit[1], self._unit[2],
                new_poses, old_poses, world, dt, *motion, *self._thresholds,
            )
            ring = (self._links, (self._count - 1) % self._links.shape[0])
            if type(confidence_fn) is PaperConfidence:  # tracking, rows, Eq. 1 and the threshold in one call
                terms = PaperConfidence.terms(cfg, dt, transform_ok)
                table, confidence = scored_rows(*terms, cfg.th_conf_min, *ring, *data)
                if len(table) and self._sweeps(newest, oldest):
                    table, still_moving = self._at_stamps(table, newest, oldest, new_poses, world, dt)
                    table, confidence = table[still_moving], confidence[still_moving]
                if not len(table):
                    return self._empty(newest.stamp, names, transform_ok)
                return self._array(table, names, newest.stamp, oldest.stamp, transform_ok, confidence)
            runs, old_runs = followed_runs(*ring, new_seg.count)
            table = report_rows(*data[:2], runs, old_runs, *data[2:])
        else:
            parents = [slots[i].parent for i in range(len(slots) - 1, 0, -1)]
            old_runs = follow(parents, np.arange(new_seg.count))
            runs = (old_runs != NO_PARENT).nonzero()[0]
            # Plain Python reads list items several times faster than array items.
            (new_table, new_r), (old_table, old_r) = new_seg.lists, old_seg.lists
            table = report_rows(
                new_table, old_table, runs.tolist(), old_runs[runs].tolist(), new_r, old_r, self._cos, self._sin,
                new_poses.tolist(), old_poses.tolist(), world, dt, *motion, *self._thresholds,
            )
        if len(table) and self._sweeps(newest, oldest):
            table, still_moving = self._at_stamps(table, newest, oldest, new_poses, world, dt)
            table = table[still_moving]
        if not len(table):
            return self._empty(newest.stamp, names, transform_ok)
        batch = getattr(confidence_fn, "batch", None)
        if batch is None:
            return self._with_user_confidence(table, names, newest.stamp, oldest.stamp, transform_ok)
        columns = table.T
        confidence = batch(columns[rep.WIDTH], columns[rep.WIDTH_OLD], columns[rep.DISTANCE], cfg, dt, transform_ok)
        if not isinstance(confidence_fn, _OWN_CONFIDENCES):
            confidence = self._checked_confidence(confidence, len(table))
        reported = confidence >= cfg.th_conf_min
        if not reported.all():
            table, confidence = table[reported], confidence[reported]
            if not len(table):
                return self._empty(newest.stamp, names, transform_ok)
        return self._array(table, names, newest.stamp, oldest.stamp, transform_ok, confidence)

    def _array(
        self,
        table: np.ndarray,
        names: tuple[str, ...],
        stamp: float,
        stamp_old: float,
        transform_ok: bool,
        confidence: np.ndarray | None = None,
    ) -> MovingObjectArray:
        """The MovingObjectArray of the objects whose rows (see :mod:`detector.reporting`) make ``table``."""
        frames = TableFrames(table, names, FIXED_COLUMNS, FRAME_COLUMNS)
        columns = table.T  # a row of the transpose is a column of the table, and the cheapest view to make
        return MovingObjectArray(
            stamp=stamp,
            stamp_old=stamp_old,
            origin=self.name,
            sensor_frame=self.sensor_frame,
            frames=frames,
            seen_width=columns[rep.WIDTH],
            angle_begin=columns[rep.ANGLE_BEGIN],
            angle_end=columns[rep.ANGLE_END],
            distance_at_angle_begin=columns[rep.RANGE_AT_BEGIN],
            distance_at_angle_end=columns[rep.RANGE_AT_END],
            distance=columns[rep.DISTANCE],
            closest_distance=columns[rep.CLOSEST_RANGE],
            angle_for_closest_distance=columns[rep.CLOSEST_ANGLE],
            confidence=np.zeros(table.shape[0]) if confidence is None else confidence,
            width_old=columns[rep.WIDTH_OLD],
            positions_old=table[:, rep.OLD_X : rep.OLD_Y + 1],
            beams=table[:, rep.BEAM_BEGIN : rep.BEAM_END + 1].astype(np.intp),
            transform_ok=transform_ok,
        )

    def _sweeps(self, newest: _Slot, oldest: _Slot) -> bool:
        """Whether the report takes the objects' states from their beams' times to the stamps."""
        return self.config.sweep_compensation and (newest.time_increment != 0 or oldest.time_increment != 0)

    def _at_stamps(
        self, table: np.ndarray, newest: _Slot, oldest: _Slot, new_poses: np.ndarray, world: int, dt: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """``table`` with the objects' states taken to the scans' stamps (:func:`reporting.at_stamps`), and
        which of its rows still move."""
        g = self.geometry
        settings = (world, dt, self.config.th_speed_min, g.angle_min, g.angle_increment, g.n_points, g.sees_360)
        if COMPILED:
            return at_stamps(table.copy(), newest.time_increment, oldest.time_increment, new_poses, *settings)
        # Plain Python reads list items several times faster than array items.
        increments = (newest.time_increment, oldest.time_increment)
        rows, still = at_stamps(table.tolist(), *increments, new_poses.tolist(), *settings)
        return np.array(rows), still

    def _with_user_confidence(
        self, table: np.ndarray, names: tuple[str, ...], stamp: float, stamp_old: float, transform_ok: bool
    ) -> MovingObjectArray:
        """Objects scored one by one by a user's confidence function, then filtered."""
        array = self._array(table, names, stamp, stamp_old, transform_ok)
        dt = stamp - stamp_old
        values = [self.confidence(o, self.config, dt, float(w), transform_ok) for o, w in zip(array, array.width_old)]
        confidence = self._checked_confidence(values, len(array))
        array = array.with_confidence(confidence)
        reported = confidence >= self.config.th_conf_min
        return array if reported.all() else array.select(reported)

    def _frame_plan(self, new_frames: tuple[str, ...], old_frames: tuple[str, ...]) -> _FramePlan:
        """Frames posed at both ends (the sensor's first), the index of the world frame among the
        posed ones (-1: none), whether every requested frame is there, and where the posed frames
        sit among each end's poses (``None``: all of them, in order); cached per frame set."""
        key = (new_frames, old_frames)
        plan = self._plans.get(key)
        if plan is None:
            posed = [f for f in new_frames if f in old_frames]
            names = (self.sensor_frame, *posed)
            world = next((names.index(f) - 1 for f in WORLD_FRAMES if f in names), -1)
            new_index = None if tuple(posed) == new_frames else [new_frames.index(f) for f in posed]
            old_index = None if tuple(posed) == old_frames else [old_frames.index(f) for f in posed]
            plan = self._plans[key] = (names, world, all(f in names for f in self.frames), new_index, old_index)
        return plan

    def _nothing_seen(
        self, stamp: float, new_poses: Mapping[str, Pose2D], old_poses: Mapping[str, Pose2D]
    ) -> MovingObjectArray:
        """No objects at ``stamp``, in the frames a report from scans with these poses would have."""
        names, _, transform_ok, _, _ = self._frame_plan(tuple(new_poses), tuple(old_poses))
        return self._empty(stamp, names, transform_ok)

    def _empty(self, stamp: float, names: tuple[str, ...], transform_ok: bool) -> MovingObjectArray:
        """No objects at ``stamp``, in the frames ``names`` (the sensor's first); with the track layer's
        (empty) track columns when it is on."""
        empty = self._no_objects.get(names)
        if empty is None:
            empty = MovingObjectArray.empty(0.0, self.name, self.sensor_frame, names[1:])
            if self.track_layer is not None:
                empty = empty._replace(track_ids=_NO_IDS, position_covariances=_NO_COVARIANCES,
                                       velocity_covariances=_NO_COVARIANCES)
            self._no_objects[names] = empty
        return empty._replace(stamp=stamp, stamp_old=stamp, transform_ok=transform_ok)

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
    if abs(angle_min) > 2.0 * math.pi:  # farther out, beam angles lose their precision
        raise ValueError(f"angle_min must lie within a turn of 0, [-2 pi, 2 pi] rad, got {angle_min}")
    return ScanGeometry(float(angle_min), float(angle_increment), int(n_points))


def _checked_time_increment(value: Any, n_points: int) -> float:
    """A time between beams (s): a finite number whose sweep over ``n_points`` beams lasts at most 1 s."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise TypeError(f"time_increment must be a number of seconds, got {value!r}")
    if not (math.isfinite(value) and abs(value) * n_points <= 1.0):
        raise ValueError(
            f"time_increment must be a finite number (s) whose sweep over the {n_points} beams lasts at most 1 s "
            f"(LaserScan's time_increment, not its scan_time), got {value!r}"
        )
    return float(value)


def _checked_stamp(stamp: float) -> float:
    if isinstance(stamp, bool) or not isinstance(stamp, (int, float, np.integer, np.floating)):
        raise TypeError(f"stamp must be a number of seconds, got {stamp!r}")
    value = float(stamp)
    if not abs(value) <= STAMP_LIMIT:
        raise ValueError(f"stamp must be a finite number of seconds within +-{STAMP_LIMIT:g}, got {stamp!r}")
    return value


def _checked_angle(name: str, value: Any) -> float:
    """A LaserScan's angle field as a float, or a clear error."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a number of radians, got {value!r}")
    return float(value)
