"""The sensor's own motion from its scans, for recordings without odometry: point-to-line ICP.

:func:`match_scans` aligns one scan's points with the lines through a
reference scan's neighbouring points (PL-ICP, Censi 2008), and with its posts
(small objects standing out in front, matched point to point), associating
each point with the reference beams around its bearing, so no search tree is
needed; residuals are weighted by Huber's function, so that moving people
and clutter pull little. An optional Gaussian prior on the pose fills in
what the scene leaves free. :class:`ScanOdometry` chains the matches of
scans with a local map of key scans into the sensor's pose in an
``odom``-like frame, predicting at constant velocity, which is also the
prior, and leaving out objects that move along with the sensor.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from detector.frames import Pose2D
from detector.segmentation import ScanGeometry
from detector.transforms import compose, invert
from detector.validation import check_bool, check_int, check_number


SHRINK_STEPS = 10
HISTORY = 100
"""Recent scans kept to find objects moving with the sensor."""


@dataclass(frozen=True)
class MatchConfig:
    """Settings of the point-to-line ICP; distances in metres."""

    max_iterations: int = 30
    max_distance: float = 0.5
    """Points farther than this from their reference point are left out of a step."""
    min_distance: float = 0.1
    """The association distance shrinks from ``max_distance`` to this over the iterations."""
    neighbour_gap: float = 0.3
    """Two neighbouring reference points farther apart than this do not make a line."""
    window: int = 3
    """Reference beams looked at on each side of a point's bearing."""
    huber: float = 0.02
    """Residuals beyond this are weighted down (Huber); beyond three times the median and the step's association
    distance both, left out (a few posts fixing what a wall leaves free are not outvoted by the wall)."""
    min_pairs: int = 4
    """Fewer associated points than this: the match fails."""
    tolerance: float = 1e-4
    """Settled when a step moves less than this (m, and rad); at the last iteration, ten times this."""
    min_constraint: float = 0.02
    """Without a prior, a match must constrain every direction of the pose: the smallest eigenvalue of its
    information per point (rotation taken at 1 m) must be at least this; a corridor leaves one direction free.
    With a prior, a direction constrained less takes the prior's value instead of failing the match."""
    point_sigma: float = 0.03
    """Standard deviation of a point's distance to its line (m): weighs the points against a prior."""
    prior_gate: float = 4.0
    """A match with a prior fails where its pose lies farther than this many of the prior's standard
    deviations from the prior (the square root of the sum of the three squared normalised differences)."""

    def __post_init__(self) -> None:
        check_int("max_iterations", self.max_iterations, 1, 1000)
        check_number("max_distance", self.max_distance, 0.0, 100.0, low_open=True)
        check_number("min_distance", self.min_distance, 0.0, self.max_distance, low_open=True)
        check_number("neighbour_gap", self.neighbour_gap, 0.0, 100.0, low_open=True)
        check_int("window", self.window, 1, 100)
        check_number("huber", self.huber, 0.0, 100.0, low_open=True)
        check_int("min_pairs", self.min_pairs, 3)
        check_number("tolerance", self.tolerance, 0.0, 1.0, low_open=True)
        check_number("min_constraint", self.min_constraint, 0.0, 1.0)
        check_number("point_sigma", self.point_sigma, 0.0, 10.0, low_open=True)
        check_number("prior_gate", self.prior_gate, 0.0, math.inf, low_open=True, allow_inf=True)


FEW_PAIRS = "too few pairs"
UNSETTLED = "not settled"
FREE_DIRECTION = "a direction left free"
FAR_FROM_PRIOR = "far from the prior"


@dataclass(frozen=True)
class MatchResult:
    """The current scan's pose in the reference scan's frame, and how well the scans agreed."""

    pose: Pose2D
    pairs: int
    """Points associated with a reference line or point in the last step."""
    rms: float
    """Root mean square point-to-line distance of those points (m)."""
    iterations: int
    converged: bool
    """The steps settled, with enough points, constraining every direction of the pose (or with a prior)
    not too far from the prior."""
    failure: str = ""
    """Why the match did not converge: ``FEW_PAIRS``, ``UNSETTLED``, ``FREE_DIRECTION`` or ``FAR_FROM_PRIOR``."""
    constrained: bool = True
    """The points alone constrain every direction (``min_constraint``); False where a prior filled one in."""


def match_scans(
    reference: np.ndarray, current: np.ndarray, geometry: ScanGeometry, initial: Pose2D = (0.0, 0.0, 0.0),
    config: MatchConfig = MatchConfig(), prior_sigma: tuple[float, float, float] | None = None,
) -> MatchResult:
    """Align the ``current`` scan's ranges with the ``reference`` scan's; both (n,) of one geometry.

    Returns the current sensor pose in the reference sensor frame, starting
    the search at ``initial``. A match with too few associated points is
    returned with ``converged`` False and the last pose reached.

    ``prior_sigma``: standard deviations (m, m, rad) of ``initial`` taken as
    a Gaussian prior on the pose: a direction the scene leaves free keeps the
    prior's value, and a match farther than ``config.prior_gate`` from it
    fails. None: no prior, and a direction left free fails the match.
    """
    ref = _Reference.of(_checked(reference, geometry, "reference"), geometry, config)
    return _match(ref, _checked(current, geometry, "current"), initial, config, _prior_information(prior_sigma))


def _prior_information(sigma: tuple[float, float, float] | None) -> np.ndarray | None:
    """The prior's (3,) diagonal information, or None; the sigmas are checked."""
    if sigma is None:
        return None
    values = tuple(sigma)
    if len(values) != 3:
        raise ValueError(f"prior_sigma must be three standard deviations (m, m, rad), got {sigma!r}")
    for name, value in zip(("prior_sigma x", "prior_sigma y", "prior_sigma yaw"), values):
        check_number(name, value, 0.0, math.inf, low_open=True, allow_inf=True)
    return 1.0 / np.square(np.array(values, dtype=float))


def _match(
    ref: _Reference, current: np.ndarray, initial: Pose2D, config: MatchConfig, prior: np.ndarray | None = None,
) -> MatchResult:
    """:func:`match_scans` against a reference whose lines are already fitted; ``prior``: its information."""
    cur = _points(ref.geometry, current)
    cur = cur[np.isfinite(cur[:, 0])]
    start = np.array(initial, dtype=float)
    x, y, yaw = start
    pairs, rms, shrunk = 0, math.inf, 0
    scale = 1.0 / config.point_sigma**2
    for iteration in range(1, config.max_iterations + 1):
        # The association gate shrinks over SHRINK_STEPS iterations; a match nearly settled (steps
        # under ten times the tolerance) at a wider gate goes straight to the narrowest, and only
        # there may it stop.
        shrunk += 1
        narrowest = shrunk >= SHRINK_STEPS
        gate = config.max_distance + (config.min_distance - config.max_distance) * min(1.0, shrunk / SHRINK_STEPS)
        c, s = math.cos(yaw), math.sin(yaw)
        moved = cur @ np.array([[c, s], [-s, c]]) + (x, y)
        chosen, keep = ref.associate(moved, config.window, gate)
        pairs = int(keep.sum())
        if pairs < config.min_pairs:
            return MatchResult(_pose(x, y, yaw), pairs, rms, iteration, False, FEW_PAIRS)
        rows, n = ref.rows(chosen[keep])
        q, p = cur[keep][rows], ref.points[chosen[keep]][rows]
        moved = moved[keep][rows]
        residual = np.einsum("ij,ij->i", n, moved - p)
        # Huber weights, and nothing from points far beyond the typical residual (things that moved)
        size = np.abs(residual)
        weight = np.minimum(1.0, config.huber / np.maximum(size, 1e-12))
        middle = len(size) // 2
        weight[size > max(3.0 * float(np.partition(size, middle)[middle]), gate)] = 0.0
        # d(moved)/d(yaw) = R'(yaw) q
        dq = np.stack((-s * q[:, 0] - c * q[:, 1], c * q[:, 0] - s * q[:, 1]), axis=1)
        jacobian = np.column_stack((n, np.einsum("ij,ij->i", n, dq)))
        wj = jacobian * weight[:, None]
        information = wj.T @ jacobian
        gradient = -(wj.T @ residual)
        if prior is None:
            step = _solve(information, gradient)
        else:
            offset = np.array((x, y, yaw)) - start
            step = _solve(scale * information + np.diag(prior), scale * gradient - prior * offset)
        x, y, yaw = x + step[0], y + step[1], yaw + step[2]
        rms = math.sqrt(float(residual @ residual) / len(residual))
        if narrowest and np.all(np.abs(step) < config.tolerance):
            break
        if np.all(np.abs(step) < 10.0 * config.tolerance):
            shrunk = SHRINK_STEPS - 1
    pose = _pose(x, y, yaw)
    constrained = float(np.linalg.eigvalsh(information)[0]) / pairs >= config.min_constraint
    failure = ""
    if not np.all(np.abs(step) < 10.0 * config.tolerance):
        failure = UNSETTLED
    elif prior is None and not constrained:
        failure = FREE_DIRECTION
    elif prior is not None and _prior_distance(np.array(pose) - start, prior) > config.prior_gate:
        failure = FAR_FROM_PRIOR
    return MatchResult(pose, pairs, rms, iteration, not failure, failure, constrained)


def _prior_distance(offset: np.ndarray, prior: np.ndarray) -> float:
    """How many of the prior's standard deviations ``offset`` (x, y, yaw) lies from it."""
    offset[2] = math.remainder(float(offset[2]), 2 * math.pi)
    return math.sqrt(float(prior @ np.square(offset)))


class ScanOdometry:
    """The sensor's pose in its own odometry frame (its first scan at the origin), from scan matches.

    Each scan is matched with a local map, the lines and posts of the last
    ``map_keys`` key scans in the frame of the last, starting from the
    constant-velocity prediction, which is also the match's Gaussian prior
    (``motion_sigma``: its standard deviations per scan, m, m, rad; all inf:
    no prior), so that a direction the scene leaves free (a corridor, a few
    posts) takes the predicted motion, and a match far from the prediction
    is refused. A scan becomes the key once the sensor has moved
    ``key_distance`` (m) or turned ``key_angle`` (rad) from the last key, so
    that a sensor standing still does not drift from match to match. Small objects
    moving along with the sensor (a person it follows), which would hold the
    estimate back, are left out (``co_moving_distance``, ``co_moving_width``;
    ``co_moving`` counts the returns left out).

    Where a match fails (``failures`` counts them by reason in
    ``failure_reasons``), the scan gets the predicted pose (``predicted``
    True after :meth:`update`, and ``predictions`` counts it), the velocity
    fading linearly to standing still ``coast_time`` (s) after the last
    match; the scan becomes the key at that pose. With ``predict`` False,
    :meth:`update` returns None there instead, and the motion restarts from
    standing still. Scan times come from :meth:`update`'s ``stamp``, else
    ``scan_period`` (s) apart.
    """

    def __init__(
        self, geometry: ScanGeometry, config: MatchConfig = MatchConfig(), key_distance: float = 0.1,
        key_angle: float = math.radians(5.0), *, motion_sigma: tuple[float, float, float] = (0.05, 0.05, 0.05),
        predict: bool = True, coast_time: float = 1.0, scan_period: float = 0.1, co_moving_distance: float = 0.3,
        co_moving_width: float = 1.0, map_keys: int = 3,
    ) -> None:
        check_number("key_distance", key_distance, 0.0, 100.0)
        check_number("key_angle", key_angle, 0.0, math.pi)
        check_bool("predict", predict)
        check_number("coast_time", coast_time, 0.0, 3600.0)
        check_number("scan_period", scan_period, 0.0, 3600.0, low_open=True)
        check_number("co_moving_distance", co_moving_distance, 0.0, math.inf, low_open=True, allow_inf=True)
        check_number("co_moving_width", co_moving_width, 0.0, 100.0, low_open=True)
        check_int("map_keys", map_keys, 1, 20)
        self.geometry = geometry
        self.config = config
        self.key_distance, self.key_angle = float(key_distance), float(key_angle)
        prior = _prior_information(motion_sigma)
        self._prior = None if prior is not None and not np.any(prior) else prior
        self.predict, self.coast_time, self.scan_period = predict, float(coast_time), float(scan_period)
        self.co_moving_distance, self.co_moving_width = float(co_moving_distance), float(co_moving_width)
        self.co_moving = 0
        self._history: deque[tuple[Pose2D, np.ndarray]] = deque(maxlen=HISTORY)
        self.pose: Pose2D = (0.0, 0.0, 0.0)
        self.matches = 0
        self.failures = 0
        self.failure_reasons: dict[str, int] = {}
        self.predictions = 0
        self.predicted = False
        self._key: _Reference | None = None
        self._keys: deque[tuple[Pose2D, np.ndarray, np.ndarray]] = deque(maxlen=map_keys)
        self._key_pose: Pose2D = (0.0, 0.0, 0.0)
        self._velocity: Pose2D = (0.0, 0.0, 0.0)
        """Motion per second in the sensor's frame at the last pose."""
        self._stamp = 0.0
        self._matched_stamp = 0.0

    def update(self, ranges: np.ndarray, stamp: float | None = None) -> Pose2D | None:
        """Add the next scan's ranges (taken at ``stamp``, s); returns the sensor's pose in the odometry frame,
        the prediction where the match failed (``predicted``), or None there when not ``predict``."""
        ranges = _checked(ranges, self.geometry, "ranges")
        if stamp is not None:
            check_number("stamp", stamp, -math.inf, math.inf)
        now = self._stamp + self.scan_period if stamp is None else float(stamp)
        self.predicted = False
        if self._key is None:
            self._stamp = self._matched_stamp = now
            self._new_key(ranges)
            return self.pose
        dt = now - self._stamp
        self.matches += 1
        predicted = compose(self.pose, self._motion(dt))
        ranges = self._without_co_moving(ranges, predicted)
        guess = compose(invert(self._key_pose), predicted)
        result = _match(self._key, ranges, guess, self.config, self._prior)
        self._stamp = now
        if not result.converged:
            self.failures += 1
            self.failure_reasons[result.failure] = self.failure_reasons.get(result.failure, 0) + 1
            if not self.predict:
                self._velocity = (0.0, 0.0, 0.0)
                self._new_key(ranges)
                return None
            self.predictions += 1
            self.predicted = True
            self.pose = predicted
            self._new_key(ranges)
            return self.pose
        pose = compose(self._key_pose, result.pose)
        if dt > 0:
            self._velocity = _scaled(compose(invert(self.pose), pose), 1.0 / dt)
        self.pose, self._matched_stamp = pose, now
        x, y, yaw = result.pose
        if math.hypot(x, y) >= self.key_distance or abs(yaw) >= self.key_angle:
            self._new_key(ranges)
        return self.pose

    def _without_co_moving(self, ranges: np.ndarray, predicted: Pose2D) -> np.ndarray:
        """``ranges`` without the returns of small objects moving with the sensor (a person it follows).

        Such an object stays where it was in the sensor's frame while the
        sensor travels; matched, it would pull the motion towards standing
        still. Compared with the last earlier scan taken ``co_moving_distance``
        or more away, a segment no longer than ``co_moving_width`` whose
        points mostly lie within half that distance of one of that scan's
        points (same frame, nearby beams) is left out (NaN).
        """
        points = _points(self.geometry, ranges)
        history = self._history
        history.append((predicted, points))
        if not math.isfinite(self.co_moving_distance):
            return ranges
        while len(history) > 1 and _distance(history[1][0], predicted) >= self.co_moving_distance:
            history.popleft()
        if _distance(history[0][0], predicted) < self.co_moving_distance:
            return ranges
        still = _co_moving(ranges, points, history[0][1], self.config.window, self.co_moving_distance / 2,
                           self.co_moving_width, self.config.neighbour_gap, self.geometry.sees_360)
        self.co_moving += int(still.sum())
        return np.where(still, np.nan, ranges)

    def _motion(self, dt: float) -> Pose2D:
        """The predicted motion over ``dt`` (s) from the last pose, in its frame."""
        return _scaled(self._velocity, dt * self._fade(self._stamp))

    def _fade(self, now: float) -> float:
        """The share of the last matched velocity kept at ``now``: 1 down to 0 over ``coast_time``."""
        if self.coast_time <= 0:
            return 0.0 if now > self._matched_stamp else 1.0
        return max(0.0, 1.0 - (now - self._matched_stamp) / self.coast_time)

    def _new_key(self, ranges: np.ndarray) -> None:
        """Make ``ranges`` the key scan at the current pose; the reference is it and the ``map_keys`` - 1 keys
        before it (their lines and posts), in its frame."""
        self._keys.append((self.pose, *_landmarks(ranges, self.geometry, self.config)))
        home = invert(self.pose)
        points, normals = [], []
        for pose, key_points, key_normals in self._keys:
            x, y, yaw = compose(home, pose)
            turn = np.array([[math.cos(yaw), math.sin(yaw)], [-math.sin(yaw), math.cos(yaw)]])
            points.append(key_points @ turn + (x, y))
            normals.append(key_normals @ turn)
        self._key = _Reference.filed(
            self.geometry, np.concatenate(points), np.concatenate(normals), self.config.window, len(self._keys),
        )
        self._key_pose = self.pose


def _distance(a: Pose2D, b: Pose2D) -> float:
    return math.hypot(a[0] - b[0], a[1] - b[1])


def _co_moving(
    ranges: np.ndarray, points: np.ndarray, earlier: np.ndarray, window: int, tolerance: float, width: float,
    gap: float, wraps: bool,
) -> np.ndarray:
    """Which beams of ``points`` belong to an object moving with the sensor.

    Such an object is a segment (returns each within ``gap`` of the one
    before) no longer than ``width``, standing out in front of what is beside
    it (the farther of the two beams beyond either end sees nothing, or
    something farther by more than ``gap``), whose points mostly lie within
    ``tolerance`` of a point of ``earlier`` (same sensor frame) within
    ``window`` beams. A wall along the sensor's path looks the same from
    everywhere on it too, but it does not stand out: a beam beside a piece of
    it sees the rest of it, nearer.
    """
    n = len(points)
    beams = np.arange(n)[:, None] + np.arange(-window, window + 1)
    beams = beams % n if wraps else np.clip(beams, 0, n - 1)
    with np.errstate(invalid="ignore"):
        near = (np.hypot(*(earlier[beams] - points[:, None, :]).transpose(2, 0, 1)) <= tolerance).any(axis=1)
    index = np.flatnonzero(np.isfinite(points[:, 0]))
    result = np.zeros(n, dtype=bool)
    if not len(index):
        return result
    found = points[index]
    breaks = np.concatenate(([True], np.hypot(*(found[1:] - found[:-1]).T) > gap))
    segment = np.cumsum(breaks) - 1
    first = np.flatnonzero(breaks)
    last = np.concatenate((first[1:], [len(found)])) - 1
    # beside: the farther of the two beams beyond each end, so that one dropout there does not hide the rest
    distance = _distances(ranges, points)
    before, after = index[first] - 1, index[last] + 1
    outside = (before < 1) | (after >= n - 1)
    beside_before = np.maximum(distance[before % n], distance[(before - 1) % n])
    beside_after = np.maximum(distance[after % n], distance[(after + 1) % n])
    with np.errstate(invalid="ignore"):
        stands_out = (beside_before > distance[index[first]] + gap) & (beside_after > distance[index[last]] + gap)
    if not wraps:
        stands_out &= ~outside
    short = np.hypot(*(found[last] - found[first]).T) <= width
    staying = 2 * np.bincount(segment, weights=near[index]) > np.bincount(segment)
    result[index] = (short & stands_out & staying)[segment]
    return result


def _distances(ranges: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Each beam's distance to its return; +inf where it saw nothing in range, -inf where it has no reading."""
    has = np.isfinite(points[:, 0])
    return np.where(has, np.hypot(points[:, 0], points[:, 1]), np.where(ranges == np.inf, np.inf, -np.inf))


def _scaled(motion: Pose2D, factor: float) -> Pose2D:
    return (motion[0] * factor, motion[1] * factor, motion[2] * factor)


def _solve(information: np.ndarray, gradient: np.ndarray) -> np.ndarray:
    """The Gauss-Newton step; least squares where the information is singular (a direction left free)."""
    try:
        return np.linalg.solve(information, gradient)
    except np.linalg.LinAlgError:
        return np.linalg.lstsq(information, gradient, rcond=None)[0]


def _pose(x: float, y: float, yaw: float) -> Pose2D:
    return (float(x), float(y), math.remainder(float(yaw), 2 * math.pi))


def _points(geometry: ScanGeometry, ranges: np.ndarray) -> np.ndarray:
    """(n, 2) points of every beam (NaN where there is no return)."""
    angles = geometry.angles()
    r = np.where(np.isfinite(ranges) & (ranges > 0), ranges, np.nan)
    return np.stack((r * np.cos(angles), r * np.sin(angles)), axis=1)


def _checked(ranges: np.ndarray, geometry: ScanGeometry, name: str) -> np.ndarray:
    r = np.asarray(ranges, dtype=float)
    if r.shape != (geometry.n_points,):
        raise ValueError(f"{name} must have shape ({geometry.n_points},), got {r.shape}")
    return r


def _posts(ranges: np.ndarray, points: np.ndarray, gap: float, wraps: bool) -> np.ndarray:
    """Which beams see a small object standing out in front of what is beside it (a post, a trunk).

    A post is one return, or two neighbouring returns within ``gap`` of each
    other, whose beams on either side see nothing within their range (+inf)
    or something farther from the sensor by more than ``gap``. A wall seen at
    a grazing angle, or an edge behind a nearer object, is no post: a beam
    beside it sees nearer. A beam without a reading (NaN, a dropout) could
    have seen anything, and so could the beams beyond the ends of a view
    short of a full turn: no post beside them.
    """
    has = np.isfinite(points[:, 0])
    distance = _distances(ranges, points)
    following = np.roll(points, -1, axis=0)
    with np.errstate(invalid="ignore"):
        joined = has & np.roll(has, -1) & (np.hypot(*(following - points).T) <= gap)  # beam i and i + 1
        far_after = has & (np.roll(distance, -1) > distance + gap)  # no return counts as infinitely far
        far_before = has & (np.roll(distance, 1) > distance + gap)
    if not wraps:
        joined[-1] = far_after[-1] = far_before[0] = False
    single = far_before & far_after
    left = far_before & joined & np.roll(far_after, -1)  # the first of a pair
    right = np.roll(left, 1)
    if not wraps:
        right[0] = False
    return single | left | right


def _lines(points: np.ndarray, gap: float, half: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Per reference beam, its point and the unit normal of the line fitted through its neighbours.

    The line is the principal axis of the points within ``half`` beams on
    each side that lie within ``gap`` of the beam's point (at least three);
    beams without one (no return, or isolated) have a NaN normal.
    """
    offsets = np.arange(-half, half + 1)
    neighbours = points[(np.arange(len(points))[:, None] + offsets) % len(points)]
    near = np.hypot(*(neighbours - points[:, None, :]).transpose(2, 0, 1)) <= gap
    count = near.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(near[..., None], neighbours, 0.0).sum(axis=1) / count[:, None]
        d = np.where(near[..., None], neighbours - mean[:, None, :], 0.0)
        sxx, syy, sxy = (d[..., 0] ** 2).sum(1), (d[..., 1] ** 2).sum(1), (d[..., 0] * d[..., 1]).sum(1)
    axis = 0.5 * np.arctan2(2.0 * sxy, sxx - syy)
    normal = np.stack((-np.sin(axis), np.cos(axis)), axis=1)
    normal[count < 3] = np.nan
    return points, normal


@dataclass(frozen=True)
class _Reference:
    """Reference points ready for matching: each with its line's normal (NaN: a post), filed by bearing.

    ``table`` holds, for each beam of the geometry, the indices of up to
    ``layers`` points in its direction (nearest first; -1: none), and, for a
    view short of a full turn, ``2 window + 1`` beams of none on either side,
    so that every candidate beam of a bearing (clipped to one beam beyond the
    window past either end) indexes it unchecked; ``xs`` and ``ys`` hold
    those points' coordinates (inf: none).
    """

    geometry: ScanGeometry
    points: np.ndarray
    normals: np.ndarray
    table: np.ndarray
    xs: np.ndarray
    ys: np.ndarray
    pad: int

    @classmethod
    def of(cls, ranges: np.ndarray, geometry: ScanGeometry, config: MatchConfig) -> _Reference:
        """One scan's lines and posts."""
        return cls.filed(geometry, *_landmarks(ranges, geometry, config), config.window, 1)

    @classmethod
    def filed(
        cls, geometry: ScanGeometry, points: np.ndarray, normals: np.ndarray, window: int, layers: int,
    ) -> _Reference:
        """``points`` (m, 2) with their ``normals``, in the frame of the sensor of ``geometry``, filed by bearing."""
        n = geometry.n_points
        index = np.rint((np.arctan2(points[:, 1], points[:, 0]) - geometry.angle_min) / geometry.angle_increment)
        index = index.astype(np.int64)
        if geometry.sees_360:
            index %= n
        inside = (index >= 0) & (index < n)
        points, normals, index = points[inside], normals[inside], index[inside]
        order = np.lexsort((np.hypot(points[:, 0], points[:, 1]), index))
        filed = index[order]
        rank = np.arange(len(filed)) - np.searchsorted(filed, filed)
        kept = rank < layers
        pad = 0 if geometry.sees_360 else 2 * window + 1
        table = np.full((n + 2 * pad, layers), -1, dtype=np.int64)
        table[filed[kept] + pad, rank[kept]] = order[kept]
        present = table >= 0
        xs = np.where(present, points[table, 0], np.inf) if len(points) else np.full(table.shape, np.inf)
        ys = np.where(present, points[table, 1], np.inf) if len(points) else np.full(table.shape, np.inf)
        return cls(geometry, points, normals, table, xs, ys, pad)

    def rows(self, chosen: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The residual rows of pairs with the reference points ``chosen``: each row's pair, and its direction.

        A point on a line gives one row along its normal; a post two, along x and y.
        """
        normals = self.normals[chosen]
        line = np.isfinite(normals[:, 0])
        point = np.flatnonzero(~line)
        rows = np.concatenate((np.flatnonzero(line), point, point))
        axes = np.zeros((2 * len(point), 2))
        axes[: len(point), 0] = 1.0
        axes[len(point):, 1] = 1.0
        return rows, np.concatenate((normals[line], axes))

    def associate(self, moved: np.ndarray, window: int, gate: float) -> tuple[np.ndarray, np.ndarray]:
        """For each moved point, the nearest reference point filed among the beams around its bearing (its
        index), and whether it lies within ``gate``."""
        geometry, n = self.geometry, self.geometry.n_points
        bearing = np.arctan2(moved[:, 1], moved[:, 0])
        index = np.rint((bearing - geometry.angle_min) / geometry.angle_increment).astype(np.int64)
        offsets = np.arange(-window, window + 1)
        if self.pad:
            # a bearing beyond the view by more than the window sees only padding
            slots = np.minimum(np.maximum(index, -window - 1), n + window)[:, None] + offsets + self.pad
        else:
            slots = (index[:, None] + offsets) % n
        count, width = len(moved), slots.shape[1] * self.table.shape[1]
        dx = self.xs[slots].reshape(count, width) - moved[:, 0, None]
        dy = self.ys[slots].reshape(count, width) - moved[:, 1, None]
        with np.errstate(invalid="ignore"):  # inf - inf where a moved point is itself far out
            squared = dx * dx + dy * dy
        best = np.argmin(np.where(np.isnan(squared), np.inf, squared), axis=1)
        rows = np.arange(count)
        keep = squared[rows, best] <= gate * gate
        chosen = self.table[slots].reshape(count, width)[rows, best]
        return np.maximum(chosen, 0), keep


def _landmarks(ranges: np.ndarray, geometry: ScanGeometry, config: MatchConfig) -> tuple[np.ndarray, np.ndarray]:
    """A scan's points on lines and its posts (sensor frame), and their normals (NaN for a post)."""
    points, normals = _lines(_points(geometry, ranges), config.neighbour_gap)
    valid = np.isfinite(normals[:, 0]) | _posts(ranges, points, config.neighbour_gap, geometry.sees_360)
    return points[valid], normals[valid]


__all__ = [
    "FAR_FROM_PRIOR", "FEW_PAIRS", "FREE_DIRECTION", "UNSETTLED", "MatchConfig", "MatchResult", "ScanOdometry",
    "match_scans",
]
