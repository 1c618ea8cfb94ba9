"""The tracker's step in two compiled calls around the global assignment, with whole-array twins.

:class:`detector.tracks.Tracker` keeps its tracks in rows of preallocated
buffers (the first ``count`` rows hold them, in the order of their ids).
One scan is

1. :func:`predicted_costs`: predict the tracks to the stamp and price each
   pairing of a track with a measurement (``UNPAIRED`` where it is not
   allowed);
2. ``scipy.optimize.linear_sum_assignment`` of those costs;
3. :func:`tracker_step`: update the paired tracks, start tracks from the
   measurements left over, delete the stale and the duplicates, decide which
   move and write the report's columns.

Each has a twin of whole-array numpy operations with the same arguments and
results (``*_arrays``), which the tracker runs without numba; a test checks
that both give the same tracks.
"""

from __future__ import annotations

import math

import numpy as np

from detector import track_kernels as tk
from detector.compile import njit

UNPAIRED = 1e9
"""The cost of a pairing that is not allowed (above any gated squared Mahalanobis distance)."""

FLOATS = 14
"""Columns of the report's float table: position (2), velocity (2), position covariance (4), velocity
covariance (4), speed sigma, width."""


@njit
def measurement_problem(z: np.ndarray, r: np.ndarray) -> int:
    """What is wrong with measured positions ``z`` (K, 2) and their covariances ``r`` (K, 2, 2): 0 nothing,
    1 a position is not finite, 2 a covariance is not finite, 3 one is not symmetric positive definite."""
    for k in range(z.shape[0]):
        if not (math.isfinite(z[k, 0]) and math.isfinite(z[k, 1])):
            return 1
    for k in range(r.shape[0]):
        a, b, c, d = r[k, 0, 0], r[k, 0, 1], r[k, 1, 0], r[k, 1, 1]
        if not (math.isfinite(a) and math.isfinite(b) and math.isfinite(c) and math.isfinite(d)):
            return 2
    for k in range(r.shape[0]):
        a, b, c, d = r[k, 0, 0], r[k, 0, 1], r[k, 1, 0], r[k, 1, 1]
        # symmetric, and both eigenvalues positive: a positive diagonal entry and determinant
        if not (abs(b - c) <= 1e-12 * (abs(a) + abs(d)) and a > 0 and a * d > b * b):
            return 3
    return 0


def measurement_problem_arrays(z: np.ndarray, r: np.ndarray) -> int:
    """:func:`measurement_problem` with whole-array operations."""
    if not np.isfinite(z).all():
        return 1
    if not np.isfinite(r).all():
        return 2
    a, b, c, d = r[:, 0, 0], r[:, 0, 1], r[:, 1, 0], r[:, 1, 1]
    if not ((np.abs(b - c) <= 1e-12 * (np.abs(a) + np.abs(d))).all() and (a > 0).all() and (a * d > b**2).all()):
        return 3
    return 0


@njit
def predicted_costs(
    x: np.ndarray, p: np.ndarray, count: int, dt: float, q: float, z: np.ndarray, r: np.ndarray, tau: np.ndarray,
    gate: float, max_distance: float, hits: np.ndarray, confirm_hits: int, may_start: np.ndarray,
) -> np.ndarray:
    """Predict the first ``count`` tracks ``dt`` on (:func:`~detector.track_kernels.predict`, in place) and
    return the cost (count, K) of pairing each with each measurement: the squared Mahalanobis distance of
    :func:`~detector.track_kernels.gate_costs`, ``UNPAIRED`` outside the gates and where a measurement that
    may not start a track meets a tentative track (fewer than ``confirm_hits`` updates)."""
    tk.predict(x[:count], p[:count], dt, q)
    cost = tk.gate_costs(x[:count], p[:count], z, r, tau, gate, max_distance)
    for t in range(count):
        for k in range(z.shape[0]):
            if not cost[t, k] < math.inf or (hits[t] < confirm_hits and not may_start[k]):
                cost[t, k] = UNPAIRED
    return cost


def predicted_costs_arrays(
    x: np.ndarray, p: np.ndarray, count: int, dt: float, q: float, z: np.ndarray, r: np.ndarray, tau: np.ndarray,
    gate: float, max_distance: float, hits: np.ndarray, confirm_hits: int, may_start: np.ndarray,
) -> np.ndarray:
    """:func:`predicted_costs` with whole-array operations."""
    tk.predict_arrays(x[:count], p[:count], dt, q)
    m2 = tk.gate_costs_arrays(x[:count], p[:count], z, r, tau, gate, max_distance)
    allowed = np.isfinite(m2) & ~((hits[:count] < confirm_hits)[:, None] & ~may_start[None, :])
    return np.where(allowed, m2, UNPAIRED)


@njit
def tracker_step(
    x: np.ndarray, p: np.ndarray, ids: np.ndarray, hits: np.ndarray, last_seen: np.ndarray, moving: np.ndarray,
    walker: np.ndarray, width: np.ndarray, count: int, next_id: int, rows: np.ndarray, cols: np.ndarray,
    cost: np.ndarray, z: np.ndarray, r: np.ndarray, tau: np.ndarray, may_start: np.ndarray, walking: np.ndarray,
    widths: np.ndarray, stamp: float, confirm_hits: int, settings: tuple,
) -> tuple[int, int, np.ndarray, np.ndarray, np.ndarray]:
    """One scan's update of the tracks in the buffers (``x`` ... ``width``, the first ``count`` rows; room
    for ``count + K`` rows), in place, after the assignment ``rows``/``cols`` of ``cost``.

    Paired tracks get their measurement's Kalman update (taken ``tau`` after
    the stamp), an update more, its width, and become walkers' tracks when it
    is of a walker; unpaired measurements that may start a track start one
    (ids from ``next_id``); then the tracks of
    :func:`~detector.track_kernels.survivors` are kept, in order, and those
    faster than their thresholds move. ``settings``: initial speed, max coast,
    tentative coast, merge distance, merge speed, min speed, moving sigmas and
    still sigmas of :class:`~detector.track_config.TrackConfig`.

    Returns the new count and next id, and the report's columns: floats (T,
    ``FLOATS``), ints (T, 3: id, measurement or -1, updates) and flags (T, 3:
    confirmed, moving, walker's).
    """
    initial_speed, max_coast, tentative_coast, merge_distance, merge_speed, min_speed, moving_sigmas, still_sigmas = (
        settings)
    k_count = z.shape[0]
    measurement = np.full(count + k_count, -1, dtype=np.int64)
    taken = np.zeros(k_count, dtype=np.bool_)
    for i in range(rows.shape[0]):
        t, k = rows[i], cols[i]
        if cost[t, k] < UNPAIRED:
            tk.kalman_update_one(x, p, t, z[k], r[k], tau[k])
            measurement[t], taken[k] = k, True
            walker[t] = walker[t] or walking[k]
            width[t] = widths[k]
            hits[t] += 1
            last_seen[t] = stamp
    total = count
    for k in range(k_count):
        if may_start[k] and not taken[k]:
            x[total] = 0.0
            x[total, 0], x[total, 1] = z[k, 0], z[k, 1]
            p[total] = 0.0
            p[total, :2, :2] = r[k]
            p[total, 2, 2] = p[total, 3, 3] = initial_speed**2
            ids[total], hits[total], last_seen[total] = next_id, 1, stamp
            moving[total], walker[total], width[total] = False, walking[k], widths[k]
            measurement[total] = k
            next_id += 1
            total += 1
    keep = tk.survivors(x[:total], hits[:total], ids[:total], stamp - last_seen[:total], confirm_hits, max_coast,
                        tentative_coast, merge_distance, merge_speed)
    kept = 0
    for t in range(total):
        if keep[t]:
            x[kept], p[kept], ids[kept], hits[kept], last_seen[kept] = x[t], p[t], ids[t], hits[t], last_seen[t]
            moving[kept], walker[kept], width[kept], measurement[kept] = moving[t], walker[t], width[t], measurement[t]
            kept += 1
    speed, sigma = tk.speeds(x[:kept], p[:kept])
    floats = np.empty((kept, FLOATS))
    ints, flags = np.empty((kept, 3), dtype=np.int64), np.empty((kept, 3), dtype=np.bool_)
    for t in range(kept):
        confirmed = hits[t] >= confirm_hits
        sigmas = still_sigmas if moving[t] and walker[t] else moving_sigmas
        moving[t] = confirmed and speed[t] > min_speed and speed[t] > sigmas * sigma[t]
        floats[t, :4] = x[t]
        floats[t, 4:6], floats[t, 6:8] = p[t, 0, :2], p[t, 1, :2]
        floats[t, 8:10], floats[t, 10:12] = p[t, 2, 2:], p[t, 3, 2:]
        floats[t, 12], floats[t, 13] = sigma[t], width[t]
        ints[t, 0], ints[t, 1], ints[t, 2] = ids[t], measurement[t], hits[t]
        flags[t, 0], flags[t, 1], flags[t, 2] = confirmed, moving[t], walker[t]
    return kept, next_id, floats, ints, flags


def tracker_step_arrays(
    x: np.ndarray, p: np.ndarray, ids: np.ndarray, hits: np.ndarray, last_seen: np.ndarray, moving: np.ndarray,
    walker: np.ndarray, width: np.ndarray, count: int, next_id: int, rows: np.ndarray, cols: np.ndarray,
    cost: np.ndarray, z: np.ndarray, r: np.ndarray, tau: np.ndarray, may_start: np.ndarray, walking: np.ndarray,
    widths: np.ndarray, stamp: float, confirm_hits: int, settings: tuple,
) -> tuple[int, int, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`tracker_step` with whole-array operations."""
    initial_speed, max_coast, tentative_coast, merge_distance, merge_speed, min_speed, moving_sigmas, still_sigmas = (
        settings)
    good = cost[rows, cols] < UNPAIRED
    tracks, paired = rows[good], cols[good]
    if len(tracks):
        tk.kalman_update_arrays(x, p, tracks, z[paired], r[paired], tau[paired])
    walker[tracks] |= walking[paired]
    width[tracks] = widths[paired]
    hits[tracks] += 1
    last_seen[tracks] = stamp
    left = may_start.copy()
    left[paired] = False
    unpaired = np.flatnonzero(left)
    total = count + len(unpaired)
    new = slice(count, total)
    x[new], p[new] = 0.0, 0.0
    x[new, :2], p[new, :2, :2] = z[unpaired], r[unpaired]
    p[new, 2, 2] = p[new, 3, 3] = initial_speed**2
    ids[new], hits[new], last_seen[new] = np.arange(next_id, next_id + len(unpaired)), 1, stamp
    moving[new], walker[new], width[new] = False, walking[unpaired], widths[unpaired]
    measurement = np.full(total, -1, dtype=np.int64)
    measurement[tracks], measurement[new] = paired, unpaired
    keep = tk.survivors_arrays(x[:total], hits[:total], ids[:total], stamp - last_seen[:total], confirm_hits, max_coast,
                               tentative_coast, merge_distance, merge_speed)
    kept = np.flatnonzero(keep)
    count = len(kept)
    for buffer in (x, p, ids, hits, last_seen, moving, walker, width):
        buffer[:count] = buffer[kept]
    speed, sigma = tk.speeds_arrays(x[:count], p[:count])
    confirmed = hits[:count] >= confirm_hits
    sigmas = np.where(moving[:count] & walker[:count], still_sigmas, moving_sigmas)
    moving[:count] = confirmed & (speed > min_speed) & (speed > sigmas * sigma)
    floats = np.column_stack((x[:count], p[:count, :2, :2].reshape(count, 4), p[:count, 2:, 2:].reshape(count, 4),
                              sigma, width[:count]))
    ints = np.column_stack((ids[:count], measurement[kept], hits[:count]))
    flags = np.column_stack((confirmed, moving[:count], walker[:count]))
    return count, next_id + len(unpaired), floats, ints, flags


__all__ = [
    "FLOATS", "UNPAIRED", "measurement_problem", "measurement_problem_arrays", "predicted_costs",
    "predicted_costs_arrays", "tracker_step", "tracker_step_arrays",
]
