"""The sensor's own motion from its scans, for recordings without odometry: point-to-line ICP.

:func:`match_scans` aligns one scan's points with the lines through a
reference scan's neighbouring points (PL-ICP, Censi 2008), associating each
point with the reference beams around its bearing, so no search tree is
needed; residuals are weighted by Huber's function, so that moving people
and clutter pull little. :class:`ScanOdometry` chains the matches of
scans with key scans into the sensor's pose in an ``odom``-like frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from detector.frames import Pose2D
from detector.segmentation import ScanGeometry
from detector.transforms import compose, invert
from detector.validation import check_int, check_number


SHRINK_STEPS = 10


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
    """Residuals beyond this are weighted down (Huber); beyond three times the median, and this, left out."""
    min_pairs: int = 20
    """Fewer associated points than this: the match fails."""
    tolerance: float = 1e-4
    """Settled when a step moves less than this (m, and rad); at the last iteration, ten times this."""
    min_constraint: float = 0.02
    """A match constrains every direction of the pose: the smallest eigenvalue of its information per point
    (rotation taken at 1 m) must be at least this; a corridor or a few posts leave one direction free."""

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


@dataclass(frozen=True)
class MatchResult:
    """The current scan's pose in the reference scan's frame, and how well the scans agreed."""

    pose: Pose2D
    pairs: int
    """Points associated with a reference line in the last step."""
    rms: float
    """Root mean square point-to-line distance of those points (m)."""
    iterations: int
    converged: bool
    """The steps settled, with enough points constraining every direction of the pose."""


def match_scans(
    reference: np.ndarray, current: np.ndarray, geometry: ScanGeometry, initial: Pose2D = (0.0, 0.0, 0.0),
    config: MatchConfig = MatchConfig(),
) -> MatchResult:
    """Align the ``current`` scan's ranges with the ``reference`` scan's; both (n,) of one geometry.

    Returns the current sensor pose in the reference sensor frame, starting
    the search at ``initial``. A match with too few associated points is
    returned with ``converged`` False and the last pose reached.
    """
    ref = _Reference.of(_checked(reference, geometry, "reference"), geometry, config)
    return _match(ref, _checked(current, geometry, "current"), initial, config)


def _match(ref: _Reference, current: np.ndarray, initial: Pose2D, config: MatchConfig) -> MatchResult:
    """:func:`match_scans` against a reference whose lines are already fitted."""
    cur = _points(ref.geometry, current)
    cur = cur[np.isfinite(cur[:, 0])]
    x, y, yaw = (float(v) for v in initial)
    pairs, rms, shrunk = 0, math.inf, 0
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
            return MatchResult(_pose(x, y, yaw), pairs, rms, iteration, False)
        chosen = chosen[keep]
        q, moved, p, n = cur[keep], moved[keep], ref.points[chosen], ref.normals[chosen]
        residual = np.einsum("ij,ij->i", n, moved - p)
        # Huber weights, and nothing from points far beyond the typical residual (things that moved)
        size = np.abs(residual)
        weight = np.minimum(1.0, config.huber / np.maximum(size, 1e-12))
        middle = len(size) // 2
        weight[size > max(3.0 * float(np.partition(size, middle)[middle]), config.huber)] = 0.0
        # d(moved)/d(yaw) = R'(yaw) q
        dq = np.stack((-s * q[:, 0] - c * q[:, 1], c * q[:, 0] - s * q[:, 1]), axis=1)
        jacobian = np.column_stack((n, np.einsum("ij,ij->i", n, dq)))
        wj = jacobian * weight[:, None]
        information = wj.T @ jacobian
        step = _solve(information, -(wj.T @ residual))
        x, y, yaw = x + step[0], y + step[1], yaw + step[2]
        rms = math.sqrt(float(residual @ residual) / pairs)
        if narrowest and np.all(np.abs(step) < config.tolerance):
            break
        if np.all(np.abs(step) < 10.0 * config.tolerance):
            shrunk = SHRINK_STEPS - 1
    settled = bool(np.all(np.abs(step) < 10.0 * config.tolerance))
    constrained = float(np.linalg.eigvalsh(information)[0]) / pairs >= config.min_constraint
    return MatchResult(_pose(x, y, yaw), pairs, rms, iteration, settled and constrained)


class ScanOdometry:
    """The sensor's pose in its own odometry frame (its first scan at the origin), from scan matches.

    Each scan is matched with the last key scan, starting from the previous
    motion (constant velocity); a scan becomes the key once the sensor has
    moved ``key_distance`` (m) or turned ``key_angle`` (rad) from the key, so
    that a sensor standing still does not drift from match to match. Where a
    match fails (too few points, or a scene that leaves a direction free),
    the motion of that step is unknown: :meth:`update` returns None for that
    scan, which becomes the key at the last pose (as if the sensor had stood
    still), and ``failures`` counts it.
    """

    def __init__(
        self, geometry: ScanGeometry, config: MatchConfig = MatchConfig(), key_distance: float = 0.1,
        key_angle: float = math.radians(5.0),
    ) -> None:
        check_number("key_distance", key_distance, 0.0, 100.0)
        check_number("key_angle", key_angle, 0.0, math.pi)
        self.geometry = geometry
        self.config = config
        self.key_distance, self.key_angle = float(key_distance), float(key_angle)
        self.pose: Pose2D = (0.0, 0.0, 0.0)
        self.matches = 0
        self.failures = 0
        self._key: _Reference | None = None
        self._key_pose: Pose2D = (0.0, 0.0, 0.0)
        self._motion: Pose2D = (0.0, 0.0, 0.0)

    def update(self, ranges: np.ndarray) -> Pose2D | None:
        """Add the next scan's ranges; returns the sensor's pose in the odometry frame, or None if unknown."""
        ranges = _checked(ranges, self.geometry, "ranges")
        if self._key is None:
            self._new_key(ranges)
            return self.pose
        self.matches += 1
        guess = compose(invert(self._key_pose), compose(self.pose, self._motion))
        result = _match(self._key, ranges, guess, self.config)
        if not result.converged:
            self.failures += 1
            self._motion = (0.0, 0.0, 0.0)
            self._new_key(ranges)
            return None
        pose = compose(self._key_pose, result.pose)
        self._motion, self.pose = compose(invert(self.pose), pose), pose
        x, y, yaw = result.pose
        if math.hypot(x, y) >= self.key_distance or abs(yaw) >= self.key_angle:
            self._new_key(ranges)
        return self.pose

    def _new_key(self, ranges: np.ndarray) -> None:
        self._key, self._key_pose = _Reference.of(ranges, self.geometry, self.config), self.pose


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
    """A reference scan ready for matching: its points, line normals, and both padded for association.

    ``xs`` and ``ys`` hold each beam's point (none where a beam has no
    line) and, for a view short of a full turn, ``2 window + 1`` beams of no
    point on either side, so that every candidate beam of a bearing (clipped
    to one beam beyond the window past either end) indexes them unchecked.
    """

    geometry: ScanGeometry
    points: np.ndarray
    normals: np.ndarray
    xs: np.ndarray
    ys: np.ndarray
    pad: int

    @classmethod
    def of(cls, ranges: np.ndarray, geometry: ScanGeometry, config: MatchConfig) -> _Reference:
        points, normals = _lines(_points(geometry, ranges), config.neighbour_gap)
        valid = np.isfinite(normals[:, 0]) & np.isfinite(points[:, 0])
        pad = 0 if geometry.sees_360 else 2 * config.window + 1
        far = np.full(pad, np.inf)
        xs = np.concatenate((far, np.where(valid, points[:, 0], np.inf), far))
        ys = np.concatenate((far, np.where(valid, points[:, 1], np.inf), far))
        return cls(geometry, points, normals, xs, ys, pad)

    def associate(self, moved: np.ndarray, window: int, gate: float) -> tuple[np.ndarray, np.ndarray]:
        """For each moved point, the nearest reference beam with a line among those around its bearing
        (its index), and whether it lies within ``gate``."""
        geometry, n = self.geometry, self.geometry.n_points
        bearing = np.arctan2(moved[:, 1], moved[:, 0])
        index = np.rint((bearing - geometry.angle_min) / geometry.angle_increment).astype(np.int64)
        offsets = np.arange(-window, window + 1)
        if self.pad:
            # a bearing beyond the view by more than the window sees only padding
            candidates = np.minimum(np.maximum(index, -window - 1), n + window)[:, None] + offsets
            slots = candidates + self.pad
        else:
            candidates = (index[:, None] + offsets) % n
            slots = candidates
        dx = self.xs[slots] - moved[:, 0, None]
        dy = self.ys[slots] - moved[:, 1, None]
        with np.errstate(invalid="ignore"):  # inf - inf where a moved point is itself far out
            squared = dx * dx + dy * dy
        best = np.argmin(np.where(np.isnan(squared), np.inf, squared), axis=1)
        rows = np.arange(len(moved))
        keep = squared[rows, best] <= gate * gate
        chosen = candidates[rows, best]
        return np.minimum(np.maximum(chosen, 0), n - 1), keep


__all__ = ["MatchConfig", "MatchResult", "ScanOdometry", "match_scans"]
