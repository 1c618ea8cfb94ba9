"""Tracks over scans: a constant-velocity Kalman filter per object, gating, global assignment and track bookkeeping.

:class:`Tracker` takes each scan's measured positions in a world frame
(``odom``, else ``map``) and keeps one track per object it has seen:

- each track's state is its position and velocity, predicted between scans
  by a constant-velocity model driven by white-noise acceleration;
- a measurement may update a track only inside its gate (a Mahalanobis
  distance on the predicted position's covariance plus the measurement's);
- measurements and tracks are paired by a global assignment minimising
  the summed squared Mahalanobis distances (``scipy.optimize.linear_sum_assignment``);
- a track is *confirmed* after ``confirm_hits`` updates, *coasts* (predicted
  only) through missed scans and is deleted after ``max_coast`` seconds
  unseen (a tentative one after ``tentative_coast``); unpaired measurements
  start tentative tracks; ids are never reused;
- of two tracks closer than ``merge_distance`` and moving alike, the one with
  fewer updates is deleted;
- a track *moves* when its speed exceeds both ``min_speed`` and
  ``moving_sigmas`` standard deviations of its speed estimate; a walker's
  track (one that a measurement of a walker started or updated) keeps
  moving while it exceeds ``min_speed`` and ``still_sigmas`` of them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.special import ndtr

from detector import tracker_kernels as tkk
from detector.compile import COMPILED
from detector.track_config import TrackConfig

STATE = 4
"""A track's state: x, y, vx, vy."""


@dataclass(frozen=True)
class TrackArray:
    """The tracks after one scan, as columns (T rows), in the tracker's world frame."""

    stamp: float
    ids: np.ndarray
    """(T,) int64, stable over the tracks' lives and never reused."""
    positions: np.ndarray
    """(T, 2) m."""
    velocities: np.ndarray
    """(T, 2) m/s."""
    position_covariances: np.ndarray
    """(T, 2, 2) m^2."""
    velocity_covariances: np.ndarray
    """(T, 2, 2) (m/s)^2."""
    speed_sigmas: np.ndarray
    """(T,) standard deviation of each track's speed, along its velocity (m/s)."""
    confirmed: np.ndarray
    """(T,) bool."""
    moving: np.ndarray
    """(T,) bool: confirmed, and faster than the speed thresholds."""
    measurement: np.ndarray
    """(T,) int64: index of the measurement that updated the track in this scan, -1 when it coasted."""
    hits: np.ndarray
    """(T,) int64: updates so far."""
    widths: np.ndarray
    """(T,) the width of the measurement that last updated (or started) each track, m."""
    walkers: np.ndarray
    """(T,) bool: a measurement of a walker started or updated the track."""

    def __len__(self) -> int:
        return int(self.ids.shape[0])


class Tracker:
    """Tracks of objects in one world frame; see the module's docstring.

    The tracks live in the first ``len(self)`` rows of buffers that grow as
    needed, in the order of their ids; a scan's step is the two calls of
    :mod:`detector.tracker_kernels` around the global assignment.
    """

    def __init__(self, config: TrackConfig = TrackConfig()) -> None:
        if not isinstance(config, TrackConfig):
            raise TypeError(f"config must be a TrackConfig, got {type(config).__name__}")
        self.config = config
        self.stamp: float | None = None
        self._count = 0
        self._next_id = 0
        self._x = np.zeros((0, STATE))
        self._p = np.zeros((0, STATE, STATE))
        self._ids = np.zeros(0, dtype=np.int64)
        self._hits = np.zeros(0, dtype=np.int64)
        self._last_seen = np.zeros(0)
        self._moving = np.zeros(0, dtype=bool)
        self._walker = np.zeros(0, dtype=bool)
        self._width = np.zeros(0)
        self._reserve(16)
        c = config
        self._settings = tuple(float(v) for v in (
            c.initial_speed, c.max_coast, c.tentative_coast, c.merge_distance, c.merge_speed, c.min_speed,
            c.moving_sigmas, c.still_sigmas))

    def __len__(self) -> int:
        return self._count

    def moving_at(self, stamp: float, also: np.ndarray | None = None) -> np.ndarray:
        """Where the tracks that moved at the last update (and those ``also`` selects, a mask over the last
        update's tracks) are at ``stamp`` (M, 2), at constant velocity."""
        if self.stamp is None:
            return np.zeros((0, 2))
        moving = self._moving[:self._count]
        x = self._x[:self._count][moving if also is None else moving | also]
        return x[:, :2] + x[:, 2:] * (stamp - self.stamp)

    def update(self, stamp: float, positions: np.ndarray, noise: np.ndarray | None = None,
               delays: np.ndarray | None = None, starts: np.ndarray | None = None,
               walkers: np.ndarray | None = None, widths: np.ndarray | None = None) -> TrackArray:
        """Predict every track to ``stamp``, pair them with the measured ``positions`` (K, 2) and update.

        ``noise``: each measurement's position standard deviation (K,), m, or
        its position covariance (K, 2, 2), m^2; the config's
        ``measurement_noise`` when None. ``delays``: when each position was
        measured, in seconds after ``stamp`` (K,) (a spinning sensor's beams);
        None: at ``stamp``. ``starts``: which measurements may start a track
        when no track takes them (K,) bool; the others update only confirmed
        tracks; None: all. ``walkers``: which measurements are of walkers (K,)
        bool, whose tracks keep moving down to ``still_sigmas``; None: none.
        ``widths``: each measurement's width (K,), m, which its track reports
        until it is updated again; None: 0. The tracks report their states at
        ``stamp``.
        """
        stamp, z, r = self._checked(stamp, positions, noise)
        k = len(z)
        tau = _reals("delays", delays, k, "finite times (s)")
        seen_widths = _reals("widths", widths, k, "finite widths (m)")
        may_start = _booleans("starts", starts, k, True)
        walking = _booleans("walkers", walkers, k, False)
        count, c = self._count, self.config
        self._reserve(count + k)
        costs = tkk.predicted_costs if COMPILED else tkk.predicted_costs_arrays
        cost = costs(self._x, self._p, count, 0.0 if self.stamp is None else stamp - self.stamp,
                     c.acceleration_noise, z, r, tau, c.gate, c.max_gate_distance, self._hits, c.confirm_hits,
                     may_start)
        self.stamp = stamp
        rows, cols = linear_sum_assignment(cost) if cost.size else (_NONE, _NONE)
        step = tkk.tracker_step if COMPILED else tkk.tracker_step_arrays
        self._count, self._next_id, floats, ints, flags = step(
            self._x, self._p, self._ids, self._hits, self._last_seen, self._moving, self._walker, self._width,
            count, self._next_id, rows, cols, cost, z, r, tau, may_start, walking, seen_widths, stamp,
            c.confirm_hits, self._settings,
        )
        return _track_array(stamp, floats, ints, flags)

    # ------------------------------------------------------------ internals
    def _reserve(self, rows: int) -> None:
        """Room for ``rows`` tracks in the buffers (at least doubling them), keeping the tracks they hold."""
        capacity = self._x.shape[0]
        if rows <= capacity:
            return
        size = max(rows, 2 * capacity)
        for name in _BUFFERS:
            old = getattr(self, name)
            buffer = np.zeros((size, *old.shape[1:]), dtype=old.dtype)
            buffer[:self._count] = old[:self._count]
            setattr(self, name, buffer)

    def _checked(self, stamp: float, positions: np.ndarray, noise: np.ndarray | None
                 ) -> tuple[float, np.ndarray, np.ndarray]:
        """The stamp as a float, the positions (K, 2) and their covariances (K, 2, 2), or the error."""
        if isinstance(stamp, bool) or not isinstance(stamp, (int, float, np.floating, np.integer)):
            raise TypeError(f"stamp must be a number (s), got {stamp!r}")
        stamp = float(stamp)
        if not math.isfinite(stamp):
            raise ValueError(f"stamp must be finite, got {stamp}")
        if self.stamp is not None and stamp <= self.stamp:
            raise ValueError(f"stamp {stamp} is not after the previous one ({self.stamp})")
        z = np.asarray(positions, dtype=float)
        if z.ndim != 2 or z.shape[1] != 2:
            raise ValueError(f"positions must have shape (K, 2), got {z.shape}")
        r = self._covariances(z, noise)
        problem = (tkk.measurement_problem if COMPILED else tkk.measurement_problem_arrays)(z, r)
        if problem:
            raise ValueError(_PROBLEMS[problem])
        return stamp, z, r

    def _covariances(self, z: np.ndarray, noise: np.ndarray | None) -> np.ndarray:
        """The covariances (K, 2, 2) that ``noise`` gives the positions ``z`` (K, 2), checked but for being
        finite, symmetric and positive definite."""
        k = len(z)
        if noise is None:
            return np.full(k, self.config.measurement_noise**2)[:, None, None] * np.eye(2)
        r = np.asarray(noise, dtype=float)
        if r.shape == (k,):
            if np.isfinite(z).all() and not (np.isfinite(r).all() and (r > 0).all()):
                raise ValueError(f"noise must be {k} positive finite standard deviations, got {noise!r}")
            return (r**2)[:, None, None] * np.eye(2)
        if r.shape != (k, 2, 2):
            raise ValueError(f"noise must be {k} standard deviations or ({k}, 2, 2) covariances, got shape {r.shape}")
        return r


def _reals(name: str, values: np.ndarray | None, k: int, what: str) -> np.ndarray:
    """``values`` as ``k`` finite floats (zeros when None); a ``ValueError`` naming ``name`` otherwise."""
    if values is None:
        return np.zeros(k)
    out = np.asarray(values, dtype=float).reshape(-1)
    if out.shape != (k,) or not np.isfinite(out).all():
        raise ValueError(f"{name} must be {k} {what}, got {values!r}")
    return out


def _booleans(name: str, values: np.ndarray | None, k: int, default: bool) -> np.ndarray:
    """``values`` as ``k`` booleans (all ``default`` when None); a ``ValueError`` naming ``name`` otherwise."""
    if values is None:
        return np.full(k, default)
    out = np.asarray(values)
    if out.shape != (k,) or out.dtype != bool:
        raise ValueError(f"{name} must be {k} booleans, got {values!r}")
    return out


def _track_array(stamp: float, floats: np.ndarray, ints: np.ndarray, flags: np.ndarray) -> TrackArray:
    """The TrackArray whose columns are those of :func:`detector.tracker_kernels.tracker_step`'s tables."""
    t = len(floats)
    return TrackArray(
        stamp=stamp, ids=ints[:, 0], positions=floats[:, 0:2], velocities=floats[:, 2:4],
        position_covariances=floats[:, 4:8].reshape(t, 2, 2), velocity_covariances=floats[:, 8:12].reshape(t, 2, 2),
        speed_sigmas=floats[:, 12], confirmed=flags[:, 0], moving=flags[:, 1], measurement=ints[:, 1],
        hits=ints[:, 2], widths=floats[:, 13], walkers=flags[:, 2],
    )


_PROBLEMS = {1: "positions must be finite", 2: "noise covariances must be finite",
             3: "noise covariances must be symmetric and positive definite"}
"""The messages of :func:`detector.tracker_kernels.measurement_problem`'s answers."""
_NONE = np.zeros(0, dtype=np.int64)
_BUFFERS = ("_x", "_p", "_ids", "_hits", "_last_seen", "_moving", "_walker", "_width")
"""The tracker's buffers, a row per track."""


def moving_confidence(tracks: TrackArray, min_speed: float) -> np.ndarray:
    """Probability that each track's speed exceeds ``min_speed``, its speed taken as Gaussian."""
    speed = np.hypot(tracks.velocities[:, 0], tracks.velocities[:, 1])
    return ndtr((speed - min_speed) / np.maximum(tracks.speed_sigmas, 1e-9))


__all__ = ["TrackArray", "TrackConfig", "Tracker", "moving_confidence"]
