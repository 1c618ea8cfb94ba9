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

from detector import track_kernels as tk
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

    def __len__(self) -> int:
        return int(self.ids.shape[0])


class Tracker:
    """Tracks of objects in one world frame; see the module's docstring."""

    def __init__(self, config: TrackConfig = TrackConfig()) -> None:
        if not isinstance(config, TrackConfig):
            raise TypeError(f"config must be a TrackConfig, got {type(config).__name__}")
        self.config = config
        self.stamp: float | None = None
        self._next_id = 0
        self._x = np.zeros((0, STATE))
        self._p = np.zeros((0, STATE, STATE))
        self._ids = np.zeros(0, dtype=np.int64)
        self._hits = np.zeros(0, dtype=np.int64)
        self._last_seen = np.zeros(0)
        self._moving = np.zeros(0, dtype=bool)
        self._walker = np.zeros(0, dtype=bool)

    def __len__(self) -> int:
        return int(self._ids.shape[0])

    def moving_at(self, stamp: float, also: np.ndarray | None = None) -> np.ndarray:
        """Where the tracks that moved at the last update (and those ``also`` selects, a mask over the last
        update's tracks) are at ``stamp`` (M, 2), at constant velocity."""
        if self.stamp is None:
            return np.zeros((0, 2))
        x = self._x[self._moving if also is None else self._moving | also]
        return x[:, :2] + x[:, 2:] * (stamp - self.stamp)

    def update(self, stamp: float, positions: np.ndarray, noise: np.ndarray | None = None,
               delays: np.ndarray | None = None, starts: np.ndarray | None = None,
               walkers: np.ndarray | None = None) -> TrackArray:
        """Predict every track to ``stamp``, pair them with the measured ``positions`` (K, 2) and update.

        ``noise``: each measurement's position standard deviation (K,), m, or
        its position covariance (K, 2, 2), m^2; the config's
        ``measurement_noise`` when None. ``delays``: when each position was
        measured, in seconds after ``stamp`` (K,) (a spinning sensor's beams);
        None: at ``stamp``. ``starts``: which measurements may start a track
        when no track takes them (K,) bool; the others update only confirmed
        tracks; None: all. ``walkers``: which measurements are of walkers (K,)
        bool, whose tracks keep moving down to ``still_sigmas``; None: none.
        The tracks report their states at ``stamp``.
        """
        stamp, z, r = self._checked(stamp, positions, noise)
        tau = np.zeros(len(z)) if delays is None else np.asarray(delays, dtype=float).reshape(-1)
        if tau.shape != (len(z),) or not np.isfinite(tau).all():
            raise ValueError(f"delays must be {len(z)} finite times (s), got {delays!r}")
        may_start = np.ones(len(z), dtype=bool) if starts is None else np.asarray(starts)
        if may_start.shape != (len(z),) or may_start.dtype != bool:
            raise ValueError(f"starts must be {len(z)} booleans, got {starts!r}")
        walking = np.zeros(len(z), dtype=bool) if walkers is None else np.asarray(walkers)
        if walking.shape != (len(z),) or walking.dtype != bool:
            raise ValueError(f"walkers must be {len(z)} booleans, got {walkers!r}")
        if self.stamp is not None:
            self._predict(stamp - self.stamp)
        self.stamp = stamp
        tracks, paired = self._assign(z, r, tau, may_start)
        measurement = np.full(len(self), -1, dtype=np.int64)
        if len(tracks):
            self._correct(tracks, z[paired], r[paired], tau[paired])
            measurement[tracks] = paired
            self._walker[tracks] |= walking[paired]
        self._hits[measurement >= 0] += 1
        self._last_seen[measurement >= 0] = stamp
        left = may_start.copy()
        left[paired] = False
        unpaired = np.flatnonzero(left)
        measurement = np.concatenate((measurement, unpaired))
        self._start(z[unpaired], r[unpaired], stamp, walking[unpaired])
        keep = self._survivors(stamp)
        self._x, self._p, self._ids = self._x[keep], self._p[keep], self._ids[keep]
        self._hits, self._last_seen, self._moving = self._hits[keep], self._last_seen[keep], self._moving[keep]
        self._walker = self._walker[keep]
        return self._report(measurement[keep])

    # ------------------------------------------------------------ internals
    def _checked(self, stamp: float, positions: np.ndarray, noise: np.ndarray | None
                 ) -> tuple[float, np.ndarray, np.ndarray]:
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
        if not np.isfinite(z).all():
            raise ValueError("positions must be finite")
        if noise is None:
            return stamp, z, np.full(len(z), self.config.measurement_noise**2)[:, None, None] * np.eye(2)
        r = np.asarray(noise, dtype=float)
        if r.shape == (len(z),):
            if not (np.isfinite(r).all() and (r > 0).all()):
                raise ValueError(f"noise must be {len(z)} positive finite standard deviations, got {noise!r}")
            return stamp, z, (r**2)[:, None, None] * np.eye(2)
        if r.shape != (len(z), 2, 2) or not np.isfinite(r).all():
            raise ValueError(f"noise must be {len(z)} standard deviations or ({len(z)}, 2, 2) covariances, "
                             f"got shape {r.shape}")
        # symmetric, and both eigenvalues positive: a positive diagonal entry and determinant
        scale = np.abs(r[:, 0, 0]) + np.abs(r[:, 1, 1])
        if not ((np.abs(r[:, 0, 1] - r[:, 1, 0]) <= 1e-12 * scale).all() and (r[:, 0, 0] > 0).all()
                and (r[:, 0, 0] * r[:, 1, 1] > r[:, 0, 1] ** 2).all()):
            raise ValueError("noise covariances must be symmetric and positive definite")
        return stamp, z, r

    def _predict(self, dt: float) -> None:
        """x <- F x, P <- F P F^T + Q for F = [[I, dt I], [0, I]] and white-noise acceleration Q."""
        (tk.predict if COMPILED else tk.predict_arrays)(self._x, self._p, dt, self.config.acceleration_noise)

    def _assign(self, z: np.ndarray, r: np.ndarray, tau: np.ndarray, may_start: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
        """Gated global assignment of measurements to tracks: the paired tracks and their measurements.
        A measurement that may not start a track updates only a confirmed one."""
        none = np.zeros(0, dtype=np.int64)
        if len(self) == 0 or len(z) == 0:
            return none, none
        # each measurement sees a track where it is ``tau`` after the stamp: H = [I, tau I]
        costs = tk.gate_costs if COMPILED else tk.gate_costs_arrays
        m2 = costs(self._x, self._p, z, r, tau, self.config.gate, self.config.max_gate_distance)
        allowed = np.isfinite(m2)
        allowed[np.ix_(self._hits < self.config.confirm_hits, ~may_start)] = False
        if not allowed.any():
            return none, none
        cost = np.where(allowed, m2, 1e9)
        rows, cols = linear_sum_assignment(cost)
        good = allowed[rows, cols]
        return rows[good].astype(np.int64), cols[good].astype(np.int64)

    def _correct(self, tracks: np.ndarray, z: np.ndarray, r: np.ndarray, tau: np.ndarray) -> None:
        """Kalman updates of ``tracks`` by their measurements, taken ``tau`` after the stamp (Joseph form)."""
        (tk.kalman_update if COMPILED else tk.kalman_update_arrays)(self._x, self._p, tracks, z, r, tau)

    def _start(self, z: np.ndarray, r: np.ndarray, stamp: float, walkers: np.ndarray) -> None:
        n = len(z)
        x = np.zeros((n, STATE))
        x[:, :2] = z
        p = np.zeros((n, STATE, STATE))
        p[:, :2, :2] = r
        p[:, 2, 2] = p[:, 3, 3] = self.config.initial_speed**2
        self._x = np.concatenate((self._x, x))
        self._p = np.concatenate((self._p, p))
        self._ids = np.concatenate((self._ids, np.arange(self._next_id, self._next_id + n, dtype=np.int64)))
        self._next_id += n
        self._hits = np.concatenate((self._hits, np.ones(n, dtype=np.int64)))
        self._last_seen = np.concatenate((self._last_seen, np.full(n, stamp)))
        self._moving = np.concatenate((self._moving, np.zeros(n, dtype=bool)))
        self._walker = np.concatenate((self._walker, walkers))

    def _survivors(self, stamp: float) -> np.ndarray:
        """Tracks seen recently enough, and not a weaker duplicate of another: within ``merge_distance`` of
        a living track with more updates (the older on a tie) moving alike (velocities within ``merge_speed``)."""
        c = self.config
        return (tk.survivors if COMPILED else tk.survivors_arrays)(
            self._x, self._hits, self._ids, stamp - self._last_seen, c.confirm_hits, c.max_coast, c.tentative_coast,
            c.merge_distance, c.merge_speed,
        )

    def _report(self, measurement: np.ndarray) -> TrackArray:
        velocity_cov = self._p[:, 2:, 2:]
        velocities = self._x[:, 2:]
        speed, sigma = (tk.speeds if COMPILED else tk.speeds_arrays)(self._x, self._p)
        confirmed = self._hits >= self.config.confirm_hits
        c = self.config
        sigmas = np.where(self._moving & self._walker, c.still_sigmas, c.moving_sigmas)
        moving = confirmed & (speed > c.min_speed) & (speed > sigmas * sigma)
        self._moving = moving
        return TrackArray(
            stamp=float(self.stamp), ids=self._ids.copy(), positions=self._x[:, :2].copy(),
            velocities=velocities.copy(), position_covariances=self._p[:, :2, :2].copy(),
            velocity_covariances=velocity_cov.copy(), speed_sigmas=sigma, confirmed=confirmed, moving=moving,
            measurement=measurement, hits=self._hits.copy(),
        )


def moving_confidence(tracks: TrackArray, min_speed: float) -> np.ndarray:
    """Probability that each track's speed exceeds ``min_speed``, its speed taken as Gaussian."""
    speed = np.hypot(tracks.velocities[:, 0], tracks.velocities[:, 1])
    return ndtr((speed - min_speed) / np.maximum(tracks.speed_sigmas, 1e-9))


__all__ = ["TrackArray", "TrackConfig", "Tracker", "moving_confidence"]
