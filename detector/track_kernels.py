"""The track layer's loops over a scan's returns, its segments and its tracks' filters: compiled with numba,
with whole-array twins.

Each compiled loop (:mod:`detector.compile`) has a twin of whole-array numpy
operations with the same arguments and results, which the track layer runs
without numba (``MOF_NO_NUMBA=1``, or numba not installed); a test checks
that both give the same objects.
"""

from __future__ import annotations

import math

import numpy as np

from detector.compile import njit
from detector.reporting import (
    ANGLE_BEGIN, ANGLE_END, BEAM_BEGIN, BEAM_CLOSEST, BEAM_END, CLOSEST_ANGLE, CLOSEST_RANGE, DISTANCE, FIXED_COLUMNS,
    FRAME_COLUMNS, OLD_X, OLD_Y, RANGE_AT_BEGIN, RANGE_AT_END, WIDTH, WIDTH_OLD, circle_centre, circle_radius,
)

ROUND = 0.15
"""A segment whose centroid lies this share of its width in front of its chord is round (a half circle: 0.32)."""


@njit
def scan_returns(
    ranges: np.ndarray, cos: np.ndarray, sin: np.ndarray, range_min: float, range_max: float, wraps: bool,
    motion: np.ndarray, time_increment: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The returns of a scan: their beams and points (sensor frame), in beam order.

    A return is a finite range within [range_min, range_max]. With a
    ``time_increment``, each point is placed where the sensor, moving at
    ``motion`` (vx, vy, yaw rate, its own frame), was when it took the beam.
    On a full circle (``wraps``) the order starts just after the widest jump
    between neighbouring returns, the seam included, which no segment spans;
    the beams after the seam count on from ``n``.
    """
    n = ranges.shape[0]
    beam = np.empty(n, dtype=np.intp)
    m = 0
    for i in range(n):
        r = ranges[i]
        if math.isfinite(r) and range_min <= r <= range_max:
            beam[m] = i
            m += 1
    points = np.empty((m, 2))
    for j in range(m):
        i = beam[j]
        x, y = ranges[i] * cos[i], ranges[i] * sin[i]
        if time_increment != 0.0:
            delay = time_increment * i
            c, s = math.cos(motion[2] * delay), math.sin(motion[2] * delay)
            x, y = c * x - s * y + motion[0] * delay, s * x + c * y + motion[1] * delay
        points[j, 0], points[j, 1] = x, y
    if not wraps or m < 2:
        return beam[:m].copy(), points
    start, widest = 0, -1.0
    for j in range(m):
        jump = math.hypot(points[j, 0] - points[j - 1, 0], points[j, 1] - points[j - 1, 1])  # j - 1 = -1: the last
        if jump > widest:
            start, widest = j, jump
    ordered, placed = np.empty(m, dtype=np.intp), np.empty((m, 2))
    for k in range(m):
        j = (start + k) % m
        ordered[k] = beam[j] + (n if start + k >= m else 0)
        placed[k, 0], placed[k, 1] = points[j, 0], points[j, 1]
    return ordered, placed


def scan_returns_arrays(
    ranges: np.ndarray, cos: np.ndarray, sin: np.ndarray, range_min: float, range_max: float, wraps: bool,
    motion: np.ndarray, time_increment: float,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`scan_returns` with whole-array operations."""
    with np.errstate(invalid="ignore"):
        beam = np.flatnonzero(np.isfinite(ranges) & (ranges >= range_min) & (ranges <= range_max))
    points = np.stack((ranges[beam] * cos[beam], ranges[beam] * sin[beam]), axis=1)
    if time_increment != 0.0:
        points = swept(points, motion, time_increment * beam)
    if not wraps or len(beam) < 2:
        return beam, points
    return from_widest_gap(beam, points, ranges.shape[0])


@njit
def pair_legs(centres: np.ndarray, legs: np.ndarray, pair_distance: float) -> tuple[np.ndarray, np.ndarray]:
    """Pairs of legs (indices into ``centres`` of the ``legs``), the closest first, each leg in one pair at most."""
    count = legs.shape[0]
    distance, a, b = np.empty(count * count), np.empty(count * count, dtype=np.intp), np.empty(count * count, dtype=np.intp)
    k = 0
    for i in range(count):
        for j in range(i + 1, count):
            d = math.hypot(centres[legs[i], 0] - centres[legs[j], 0], centres[legs[i], 1] - centres[legs[j], 1])
            if d <= pair_distance:
                distance[k], a[k], b[k] = d, legs[i], legs[j]
                k += 1
    used = np.zeros(centres.shape[0], dtype=np.bool_)
    first, second = np.empty(count, dtype=np.intp), np.empty(count, dtype=np.intp)
    pairs = 0
    for p in np.argsort(distance[:k], kind="mergesort"):
        if not (used[a[p]] or used[b[p]]):
            used[a[p]] = used[b[p]] = True
            first[pairs], second[pairs] = a[p], b[p]
            pairs += 1
    return first[:pairs].copy(), second[:pairs].copy()


def pair_legs_arrays(centres: np.ndarray, legs: np.ndarray, pair_distance: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`pair_legs` with whole-array operations (and a loop over the close pairs)."""
    none = np.zeros(0, dtype=np.intp)
    if legs.size < 2:
        return none, none
    d = np.hypot(*(centres[legs, None, :] - centres[None, legs, :]).transpose(2, 0, 1))
    i, j = np.triu_indices(legs.size, 1)
    close = np.flatnonzero(d[i, j] <= pair_distance)
    paired: set[int] = set()
    first, second = [], []
    for k in close[np.argsort(d[i[close], j[close]], kind="stable")].tolist():
        a, b = int(legs[i[k]]), int(legs[j[k]])
        if a not in paired and b not in paired:
            paired.update((a, b))
            first.append(a)
            second.append(b)
    return np.array(first, dtype=np.intp), np.array(second, dtype=np.intp)


@njit
def segments(
    points: np.ndarray, ranges: np.ndarray, beam: np.ndarray, distance_min: float, distance_max: float,
    spacing: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Segments of the returns ``points`` (M, 2), in beam order (beams ``beam``, ranges ``ranges``; on a
    full circle the order may start anywhere, ``beam`` counting on across the seam).

    Consecutive returns ``k`` beams apart start a new segment when farther apart than
    ``ranges * k * spacing`` clipped to [distance_min, distance_max]. Returns each return's label, and
    per segment its size, mean point, first and last return and nearest return.
    """
    m = points.shape[0]
    labels = np.zeros(m, dtype=np.intp)
    label = 0
    for j in range(1, m):
        gap = math.hypot(points[j, 0] - points[j - 1, 0], points[j, 1] - points[j - 1, 1])
        limit = min(max(ranges[j - 1] * (beam[j] - beam[j - 1]) * spacing, distance_min), distance_max)
        if gap > limit:
            label += 1
        labels[j] = label
    count = label + 1 if m else 0
    size = np.zeros(count, dtype=np.intp)
    mean = np.zeros((count, 2))
    first = np.full(count, -1, dtype=np.intp)
    last = np.zeros(count, dtype=np.intp)
    nearest = np.zeros(count, dtype=np.intp)
    for j in range(m):
        k = labels[j]
        if size[k] == 0 or ranges[j] < ranges[nearest[k]]:
            nearest[k] = j
        if first[k] < 0:
            first[k] = j
        size[k] += 1
        mean[k, 0] += points[j, 0]
        mean[k, 1] += points[j, 1]
        last[k] = j
    for k in range(count):
        mean[k, 0] /= size[k]
        mean[k, 1] /= size[k]
    return labels, size, mean, first, last, nearest


def segments_arrays(
    points: np.ndarray, ranges: np.ndarray, beam: np.ndarray, distance_min: float, distance_max: float,
    spacing: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_segments` with whole-array operations (the path without numba)."""
    m = len(points)
    if m == 0:
        none = np.zeros(0, dtype=np.intp)
        return none, none, np.zeros((0, 2)), none, none, none
    limit = np.clip(ranges[:-1] * np.diff(beam) * spacing, distance_min, distance_max)
    labels = np.concatenate(([0], np.cumsum(np.hypot(*np.diff(points, axis=0).T) > limit))).astype(np.intp)
    count = int(labels[-1]) + 1
    size = np.bincount(labels, minlength=count)
    mean = np.stack([np.bincount(labels, weights=points[:, i], minlength=count) for i in (0, 1)], axis=1)
    starts = np.flatnonzero(np.diff(labels, prepend=-1))
    last = np.append(starts[1:] - 1, m - 1)
    order = np.lexsort((ranges, labels))  # by segment, nearest first
    nearest = order[np.flatnonzero(np.diff(labels[order], prepend=-1))]
    return labels, size, mean / size[:, None], starts, last, nearest


def shapes_arrays(
    points: np.ndarray, means: np.ndarray, first: np.ndarray, last: np.ndarray, beam: np.ndarray,
    ranges: np.ndarray, n: int, wraps: bool, step: float, radius_max: float, leg_width: float, range_min: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_shapes` with whole-array operations (the path without numba)."""
    start = points[first]
    chord = points[last] - start
    width = np.maximum(np.hypot(chord[:, 0], chord[:, 1]), 1e-9)
    bulge = (chord[:, 0] * (means[:, 1] - start[:, 1]) - chord[:, 1] * (means[:, 0] - start[:, 0])) / width
    towards_sensor = (chord[:, 0] * -start[:, 1] - chord[:, 1] * -start[:, 0]) / width
    round_ = (width <= leg_width) | (bulge * np.copysign(1.0, towards_sensor) >= ROUND * width)
    spanned = (beam[last] - beam[first]) % n + 1
    sin_p = np.sin(np.minimum(0.5 * step * spanned, 0.5 * math.pi - 1e-6))
    c = np.maximum(np.hypot(means[:, 0], means[:, 1]), 1e-9)
    radius = np.minimum(c / (1.0 - shortfall_arrays(sin_p)) * sin_p, radius_max)
    distance = c + 0.8 * radius
    for _ in range(2):  # circle_centre's fixed point
        distance = c + distance * shortfall_arrays(np.minimum(radius / distance, 1.0))
    circles = means * (distance / c)[:, None]
    hidden = ~round_ & (beyond_hidden_arrays(beam[first], -1, ranges, n, wraps, range_min)
                        | beyond_hidden_arrays(beam[last], 1, ranges, n, wraps, range_min))
    depth = np.where(hidden, np.hypot(*(circles - means).T), 0.0)
    return np.where(round_[:, None], circles, means), hidden, depth


def shortfall_arrays(sin_p: np.ndarray) -> np.ndarray:
    """:func:`detector.reporting.shortfall` of arrays."""
    t = np.arccos(np.clip(sin_p, 0.0, 1.0))
    return 0.5 * sin_p * (sin_p + t / np.maximum(np.sin(t), 1e-9))


def beyond_hidden_arrays(end: np.ndarray, step: int, ranges: np.ndarray, n: int, wraps: bool,
                          range_min: float) -> np.ndarray:
    """:func:`_beyond_hidden` of arrays."""
    beyond = end + step
    outside = np.zeros(len(end), dtype=bool) if wraps else (beyond < 0) | (beyond >= n)
    r = ranges[beyond % n]
    with np.errstate(invalid="ignore"):
        return outside | ~(np.isfinite(r) & (r >= range_min) & (r >= ranges[end]))


def from_widest_gap(beam: np.ndarray, points: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """A full circle's returns in beam order from just after the widest jump between neighbouring returns
    (the seam included); the beams past the seam counted on from ``n``."""
    jump = np.hypot(*(points - np.roll(points, 1, axis=0)).T)  # jump[j]: from return j-1 to return j
    start = int(np.argmax(jump))
    order = np.roll(np.arange(len(beam)), -start)
    return np.where(order < start, beam[order] + n, beam[order]), points[order]


def swept(points: np.ndarray, motion: np.ndarray, delay: np.ndarray) -> np.ndarray:
    """Sensor-frame points (N, 2) taken ``delay`` (N,) s after the stamp by a sensor moving at ``motion``
    (vx, vy, yaw rate, its own frame), in the sensor frame at the stamp."""
    turn = motion[2] * delay
    c, s = np.cos(turn), np.sin(turn)
    x, y = points[:, 0], points[:, 1]
    return np.stack((c * x - s * y + motion[0] * delay, s * x + c * y + motion[1] * delay), axis=1)


@njit
def shapes(
    points: np.ndarray, means: np.ndarray, first: np.ndarray, last: np.ndarray, beam: np.ndarray,
    ranges: np.ndarray, n: int, wraps: bool, step: float, radius_max: float, leg_width: float, range_min: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each segment's centre (sensor frame), whether it is flat with a hidden end, and how deep its centre
    may then lie.

    Legs, and segments whose returns bulge toward the sensor as a circle's do
    (their mean at least ``ROUND`` of their width in front of the chord between
    their ends), are circles: their centre is that of the circle of the radius
    their angular extent gives (the beams they span, dropouts included; at most
    ``radius_max``) whose visible arc has their mean as its centroid. Other
    segments are flat (walls and pieces of them), centred on their mean; their
    end is hidden when the beam beyond it has no return, a nearer one, or lies
    outside the view; such a segment may be a round object partly hidden, whose
    centre lies deeper by ``depth``, the push of the circle model (else 0).
    """
    k = first.shape[0]
    centres = means.copy()
    hidden = np.zeros(k, dtype=np.bool_)
    depth = np.zeros(k)
    for s in range(k):
        fx, fy = points[first[s], 0], points[first[s], 1]
        cx, cy = points[last[s], 0] - fx, points[last[s], 1] - fy
        width = max(math.hypot(cx, cy), 1e-9)
        mx, my = means[s, 0], means[s, 1]
        bulge = (cx * (my - fy) - cy * (mx - fx)) / width  # signed distance from the chord's line
        towards_sensor = (cx * -fy - cy * -fx) / width
        spanned = (beam[last[s]] - beam[first[s]]) % n + 1
        ox, oy = circle_centre(mx, my, circle_radius(mx, my, spanned, step, radius_max))
        if width <= leg_width or bulge * math.copysign(1.0, towards_sensor) >= ROUND * width:
            centres[s, 0], centres[s, 1] = ox, oy
        else:
            hidden[s] = (beyond_hidden(beam[first[s]], -1, ranges, n, wraps, range_min)
                         or beyond_hidden(beam[last[s]], 1, ranges, n, wraps, range_min))
            if hidden[s]:  # a round object partly hidden may look flat: its centre may lie this much deeper
                depth[s] = math.hypot(ox - mx, oy - my)
    return centres, hidden, depth


@njit
def beyond_hidden(end: int, step: int, ranges: np.ndarray, n: int, wraps: bool, range_min: float) -> bool:
    """Whether the beam past a segment's end has no return or a nearer one, or lies outside the view."""
    beyond = end + step
    if wraps:
        beyond %= n
    elif beyond < 0 or beyond >= n:
        return True
    r = ranges[beyond]
    return not (math.isfinite(r) and r >= range_min and r >= ranges[end])


@njit
def gate_costs(
    x: np.ndarray, p: np.ndarray, z: np.ndarray, r: np.ndarray, tau: np.ndarray, gate: float, max_distance: float,
) -> np.ndarray:
    """Squared Mahalanobis distances (T, K) of measurements ``z`` (K, 2) with covariances ``r`` from tracks of
    state ``x`` (T, 4) and covariance ``p``, each measurement seeing its track ``tau`` after the stamp
    (H = [I, tau I]); ``inf`` outside the gates (``gate`` and ``max_distance`` m)."""
    t_count, k_count = x.shape[0], z.shape[0]
    cost = np.full((t_count, k_count), np.inf)
    for t in range(t_count):
        for k in range(k_count):
            q = tau[k]
            dx = z[k, 0] - (x[t, 0] + q * x[t, 2])
            dy = z[k, 1] - (x[t, 1] + q * x[t, 3])
            if math.hypot(dx, dy) > max_distance:
                continue
            a = p[t, 0, 0] + q * (p[t, 0, 2] + p[t, 2, 0]) + q * q * p[t, 2, 2] + r[k, 0, 0]
            b = p[t, 0, 1] + q * (p[t, 0, 3] + p[t, 2, 1]) + q * q * p[t, 2, 3] + r[k, 0, 1]
            c = p[t, 1, 0] + q * (p[t, 1, 2] + p[t, 3, 0]) + q * q * p[t, 3, 2] + r[k, 1, 0]
            d = p[t, 1, 1] + q * (p[t, 1, 3] + p[t, 3, 1]) + q * q * p[t, 3, 3] + r[k, 1, 1]
            m2 = (d * dx * dx - (b + c) * dx * dy + a * dy * dy) / (a * d - b * c)
            if m2 <= gate * gate:
                cost[t, k] = m2
    return cost


def gate_costs_arrays(
    x: np.ndarray, p: np.ndarray, z: np.ndarray, r: np.ndarray, tau: np.ndarray, gate: float, max_distance: float,
) -> np.ndarray:
    """:func:`gate_costs` with whole-array operations."""
    h = observation(tau)
    d = z[None, :, :] - np.einsum("kij,tj->tki", h, x)  # (T, K, 2)
    s = np.einsum("kij,tjl,kml->tkim", h, p, h) + r[None, :, :, :]
    m2 = np.einsum("tki,tkij,tkj->tk", d, inverse2(s), d)
    allowed = (m2 <= gate**2) & (np.hypot(d[..., 0], d[..., 1]) <= max_distance)
    return np.where(allowed, m2, np.inf)


@njit
def kalman_update_one(x: np.ndarray, p: np.ndarray, t: int, z: np.ndarray, r: np.ndarray, tau: float) -> None:
    """The Kalman update, in place, of track ``t`` by a measurement ``z`` (2,) of covariance ``r`` taken ``tau``
    after the stamp (H = [I, tau I]; Joseph form), in scalar loops (numba would hand each small matrix
    product to BLAS, at a cost of its own)."""
    pt = p[t].copy()
    ph = np.empty((4, 2))  # P H^T
    for i in range(4):
        for j in range(2):
            ph[i, j] = pt[i, j] + tau * pt[i, j + 2]
    s00, s01 = ph[0, 0] + tau * ph[2, 0] + r[0, 0], ph[0, 1] + tau * ph[2, 1] + r[0, 1]
    s10, s11 = ph[1, 0] + tau * ph[3, 0] + r[1, 0], ph[1, 1] + tau * ph[3, 1] + r[1, 1]
    det = s00 * s11 - s01 * s10
    gain = np.empty((4, 2))
    for i in range(4):
        gain[i, 0] = (ph[i, 0] * s11 - ph[i, 1] * s10) / det
        gain[i, 1] = (ph[i, 1] * s00 - ph[i, 0] * s01) / det
    y0, y1 = z[0] - (x[t, 0] + tau * x[t, 2]), z[1] - (x[t, 1] + tau * x[t, 3])
    for i in range(4):
        x[t, i] += gain[i, 0] * y0 + gain[i, 1] * y1
    joseph = np.eye(4)  # I - K H
    for i in range(4):
        for j in range(2):
            joseph[i, j] -= gain[i, j]
            joseph[i, j + 2] -= gain[i, j] * tau
    jp = np.zeros((4, 4))
    for i in range(4):
        for m in range(4):
            for n in range(4):
                jp[i, n] += joseph[i, m] * pt[m, n]
    for i in range(4):
        kr0, kr1 = gain[i, 0] * r[0, 0] + gain[i, 1] * r[1, 0], gain[i, 0] * r[0, 1] + gain[i, 1] * r[1, 1]
        for k in range(4):
            jpj = 0.0
            for n in range(4):
                jpj += jp[i, n] * joseph[k, n]
            p[t, i, k] = jpj + (kr0 * gain[k, 0] + kr1 * gain[k, 1])


def kalman_update_arrays(x: np.ndarray, p: np.ndarray, tracks: np.ndarray, z: np.ndarray, r: np.ndarray,
                         tau: np.ndarray) -> None:
    """:func:`kalman_update_one` of each of ``tracks`` by its measurement, with whole-array operations."""
    pt = p[tracks]
    h = observation(tau)
    ht = h.transpose(0, 2, 1)
    gain = pt @ ht @ inverse2(h @ pt @ ht + r)
    x[tracks] += (gain @ (z - (h @ x[tracks][:, :, None])[:, :, 0])[:, :, None])[:, :, 0]
    joseph = np.eye(4) - gain @ h
    p[tracks] = joseph @ pt @ joseph.transpose(0, 2, 1) + gain @ r @ gain.transpose(0, 2, 1)


def observation(tau: np.ndarray) -> np.ndarray:
    """H = [I, tau I] (K, 2, 4) of measurements taken ``tau`` after the stamp."""
    h = np.zeros((len(tau), 2, 4))
    h[:, 0, 0] = h[:, 1, 1] = 1.0
    h[:, 0, 2] = h[:, 1, 3] = tau
    return h


def inverse2(m: np.ndarray) -> np.ndarray:
    """Inverses of (..., 2, 2) matrices, in closed form."""
    a, b, c, d = m[..., 0, 0], m[..., 0, 1], m[..., 1, 0], m[..., 1, 1]
    out = np.stack((np.stack((d, -b), axis=-1), np.stack((-c, a), axis=-1)), axis=-2)
    return out / (a * d - b * c)[..., None, None]


@njit
def report_rows(
    p_world: np.ndarray, v_world: np.ndarray, measurement: np.ndarray, beams: np.ndarray, closest: np.ndarray,
    width: np.ndarray, ranges: np.ndarray, angle_min: float, increment: float, sees_360: bool,
    directions: np.ndarray, posed: bool, new_pose: np.ndarray, old_pose: np.ndarray, dt: float,
    new_rows: np.ndarray, old_rows: np.ndarray,
) -> np.ndarray:
    """The rows of :func:`detector.track_report.track_rows` for tracks at ``p_world`` moving at ``v_world``,
    in one loop; ``posed``: the world frame has the poses ``new_pose`` and ``old_pose`` (x, y, yaw), else
    the world is the sensor frame; ``new_rows``/``old_rows`` start with the sensor frame's identity row."""
    k, n, frames = p_world.shape[0], ranges.shape[0], new_rows.shape[0]
    table = np.zeros((k, FIXED_COLUMNS + FRAME_COLUMNS * frames))
    cn, sn = math.cos(new_pose[2]), math.sin(new_pose[2])
    co, so = math.cos(old_pose[2]), math.sin(old_pose[2])
    for i in range(k):
        wx, wy = p_world[i, 0], p_world[i, 1]
        ox, oy = wx - v_world[i, 0] * dt, wy - v_world[i, 1] * dt
        px, py, vx, vy = wx, wy, v_world[i, 0], v_world[i, 1]
        if posed:
            dx, dy = wx - new_pose[0], wy - new_pose[1]
            px, py = cn * dx + sn * dy, -sn * dx + cn * dy
            vx, vy = cn * v_world[i, 0] + sn * v_world[i, 1], -sn * v_world[i, 0] + cn * v_world[i, 1]
            dx, dy = ox - old_pose[0], oy - old_pose[1]
            ox, oy = co * dx + so * dy, -so * dx + co * dy
        distance = math.hypot(px, py)
        m = measurement[i]
        if m >= 0:
            first, last, near = beams[m, 0], beams[m, 1], closest[m]
            at_first, at_last, at_near = ranges[first], ranges[last], ranges[near]
            cx, cy = at_near * directions[near, 0], at_near * directions[near, 1]
        else:
            first = _beam_of(math.atan2(py, px), angle_min, increment, n, sees_360)
            last = near = first
            at_first = at_last = at_near = max(distance - 0.5 * width[i], 0.0)
            shrink = 0.5 * width[i] / max(distance, 1e-9)
            cx, cy = px - shrink * px, py - shrink * py
        row = table[i]
        row[WIDTH] = row[WIDTH_OLD] = width[i]
        row[DISTANCE] = distance
        row[BEAM_BEGIN], row[BEAM_END], row[BEAM_CLOSEST] = first, last, near
        row[OLD_X], row[OLD_Y] = ox, oy
        row[ANGLE_BEGIN] = angle_min + increment * first
        row[ANGLE_END] = angle_min + increment * last
        row[CLOSEST_ANGLE] = angle_min + increment * near
        row[RANGE_AT_BEGIN], row[RANGE_AT_END], row[CLOSEST_RANGE] = at_first, at_last, at_near
        for f in range(frames):
            x, y, c, s = new_rows[f, 0], new_rows[f, 1], new_rows[f, 2], new_rows[f, 3]
            col = FIXED_COLUMNS + FRAME_COLUMNS * f
            nx, ny = x + c * px - s * py, y + s * px + c * py
            row[col], row[col + 1] = nx, ny
            if dt > 0:
                xo, yo, c_old, s_old = old_rows[f, 0], old_rows[f, 1], old_rows[f, 2], old_rows[f, 3]
                row[col + 2] = (nx - (xo + c_old * ox - s_old * oy)) / dt
                row[col + 3] = (ny - (yo + s_old * ox + c_old * oy)) / dt
            else:
                row[col + 2], row[col + 3] = c * vx - s * vy, s * vx + c * vy
            row[col + 4], row[col + 5] = x + c * cx - s * cy, y + s * cx + c * cy
    return table


@njit
def _beam_of(bearing: float, angle_min: float, increment: float, n: int, sees_360: bool) -> int:
    """:meth:`detector.scan_geometry.ScanGeometry.beam_of` of one bearing (the nearest beam in view)."""
    steps = (bearing - angle_min) / increment
    if sees_360:
        return int(np.rint(steps)) % n
    turn = 2.0 * math.pi / abs(increment)
    steps -= np.rint((steps - 0.5 * (n - 1)) / turn) * turn
    return min(max(int(np.rint(steps)), 0), n - 1)


@njit
def measurements(
    centres: np.ndarray, widths: np.ndarray, ends: np.ndarray, closest: np.ndarray, ranges: np.ndarray,
    directions: np.ndarray, along: np.ndarray, strong: np.ndarray, lone: np.ndarray, legs_paired: bool,
    leg_width: float, pair_distance: float, person_noise: float, leg_noise: float, object_noise: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The track layer's measurements of a scan's segments in one call: positions, noise, legs, beams, closest,
    widths and starts of :class:`detector.track_layer.Measurements`: one per pair of legs (the closest pairs
    first), then one per segment left over that is ``strong`` and may pass ``lone``."""
    count, n = centres.shape[0], ranges.shape[0]
    is_leg = np.zeros(count, dtype=np.bool_)
    if legs_paired:
        for j in range(count):
            is_leg[j] = widths[j] <= leg_width
    first, second = pair_legs(centres, np.nonzero(is_leg)[0], pair_distance)
    alone = strong & lone  # a weak segment counts only as one of a pair of legs
    for p in range(first.shape[0]):
        alone[first[p]] = alone[second[p]] = False
    single = np.nonzero(alone)[0]
    pairs = first.shape[0]
    k = pairs + single.shape[0]
    positions, noise = np.empty((k, 2)), np.zeros((k, 2, 2))
    legs, beams = np.empty(k, dtype=np.int64), np.empty((k, 2), dtype=np.intp)
    near, width, starts = np.empty(k, dtype=np.intp), np.empty(k), np.empty(k, dtype=np.bool_)
    for p in range(pairs):
        a, b = first[p], second[p]
        if (ends[b, 0] - ends[a, 0]) % n > (ends[a, 0] - ends[b, 0]) % n:  # from the leg met first, the short way
            a, b = b, a
        positions[p, 0] = 0.5 * (centres[a, 0] + centres[b, 0])
        positions[p, 1] = 0.5 * (centres[a, 1] + centres[b, 1])
        noise[p, 0, 0] = noise[p, 1, 1] = person_noise**2
        legs[p] = 2
        beams[p, 0], beams[p, 1] = ends[a, 0], ends[b, 1]
        near[p] = closest[a] if ranges[closest[a]] <= ranges[closest[b]] else closest[b]
        u, v = beams[p, 1], beams[p, 0]
        width[p] = math.hypot(ranges[u] * directions[u, 0] - ranges[v] * directions[v, 0],
                              ranges[u] * directions[u, 1] - ranges[v] * directions[v, 1])
        starts[p] = strong[a] or strong[b]
    for q in range(single.shape[0]):
        j, p = single[q], pairs + q
        positions[p, 0], positions[p, 1] = centres[j, 0], centres[j, 1]
        sigma = leg_noise if is_leg[j] else object_noise
        for r in range(2):
            for c in range(2):
                noise[p, r, c] = along[j, r, c] + (sigma**2 if r == c else 0.0)
        legs[p] = 1 if is_leg[j] else 0
        beams[p, 0], beams[p, 1] = ends[j, 0], ends[j, 1]
        near[p], width[p], starts[p] = closest[j], widths[j], strong[j]
    return positions, noise, legs, beams, near, width, starts


def measurements_arrays(
    centres: np.ndarray, widths: np.ndarray, ends: np.ndarray, closest: np.ndarray, ranges: np.ndarray,
    directions: np.ndarray, along: np.ndarray, strong: np.ndarray, lone: np.ndarray, legs_paired: bool,
    leg_width: float, pair_distance: float, person_noise: float, leg_noise: float, object_noise: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`measurements` with whole-array operations."""
    n = ranges.shape[0]
    is_leg = widths <= leg_width if legs_paired else np.zeros(len(widths), dtype=bool)
    first, second = pair_legs_arrays(centres, np.flatnonzero(is_leg), pair_distance)
    alone = np.ones(len(centres), dtype=bool)
    alone[first], alone[second] = False, False
    single = np.flatnonzero(alone & strong & lone)  # a weak segment counts only as one of a pair of legs
    # a pair runs from the leg met first to the other, the shorter way round the scan
    swap = (ends[second, 0] - ends[first, 0]) % n > (ends[first, 0] - ends[second, 0]) % n
    a, b = np.where(swap, second, first), np.where(swap, first, second)
    pair_beams = np.stack((ends[a, 0], ends[b, 1]), axis=1)
    nearer = np.where(ranges[closest[a]] <= ranges[closest[b]], closest[a], closest[b])
    span = ranges[pair_beams[:, 1], None] * directions[pair_beams[:, 1]] - (
        ranges[pair_beams[:, 0], None] * directions[pair_beams[:, 0]])
    leg = is_leg[single]
    sigma = np.concatenate((np.full(len(a), person_noise), np.where(leg, leg_noise, object_noise)))
    noise = (sigma**2)[:, None, None] * np.eye(2)
    noise[len(a):] += along[single]
    return (
        np.concatenate((0.5 * (centres[a] + centres[b]), centres[single])),
        noise,
        np.concatenate((np.full(len(a), 2), leg.astype(np.int64))),
        np.concatenate((pair_beams, ends[single])),
        np.concatenate((nearer, closest[single])),
        np.concatenate((np.hypot(span[:, 0], span[:, 1]), widths[single])),
        np.concatenate((strong[a] | strong[b], strong[single])),
    )


@njit
def predict(x: np.ndarray, p: np.ndarray, dt: float, q: float) -> None:
    """x <- F x, P <- F P F^T + Q in place, for F = [[I, dt I], [0, I]] and white-noise acceleration ``q``."""
    a, b, c = q * dt**3 / 3, q * dt**2 / 2, q * dt
    for t in range(x.shape[0]):
        x[t, 0] += dt * x[t, 2]
        x[t, 1] += dt * x[t, 3]
        m = p[t]
        for j in range(4):
            m[0, j] += dt * m[2, j]
            m[1, j] += dt * m[3, j]
        for i in range(4):
            m[i, 0] += dt * m[i, 2]
            m[i, 1] += dt * m[i, 3]
        m[0, 0] += a
        m[1, 1] += a
        m[0, 2] += b
        m[2, 0] += b
        m[1, 3] += b
        m[3, 1] += b
        m[2, 2] += c
        m[3, 3] += c


def predict_arrays(x: np.ndarray, p: np.ndarray, dt: float, q: float) -> None:
    """:func:`predict` with whole-array operations."""
    x[:, :2] += dt * x[:, 2:]
    p[:, :2, :] += dt * p[:, 2:, :]  # F P
    p[:, :, :2] += dt * p[:, :, 2:]  # (F P) F^T
    a, b, c = q * dt**3 / 3, q * dt**2 / 2, q * dt
    p += np.array([[a, 0.0, b, 0.0], [0.0, a, 0.0, b], [b, 0.0, c, 0.0], [0.0, b, 0.0, c]])


@njit
def survivors(x: np.ndarray, hits: np.ndarray, ids: np.ndarray, unseen: np.ndarray, confirm_hits: int,
              max_coast: float, tentative_coast: float, merge_distance: float, merge_speed: float) -> np.ndarray:
    """Tracks seen recently enough (``max_coast``, ``tentative_coast`` before confirmation) and not within
    ``merge_distance`` of a living track with more updates (the older on a tie) moving alike (velocities
    within ``merge_speed``)."""
    count = x.shape[0]
    alive = np.empty(count, dtype=np.bool_)
    for t in range(count):
        alive[t] = unseen[t] <= (max_coast if hits[t] >= confirm_hits else tentative_coast)
    keep = alive.copy()
    if merge_distance <= 0:
        return keep
    for t in range(count):
        if not alive[t]:
            continue
        for u in range(count):
            stronger = hits[u] > hits[t] or (hits[u] == hits[t] and ids[u] < ids[t])
            if u != t and alive[u] and stronger and math.hypot(x[t, 0] - x[u, 0], x[t, 1] - x[u, 1]) < merge_distance \
                    and math.hypot(x[t, 2] - x[u, 2], x[t, 3] - x[u, 3]) < merge_speed:
                keep[t] = False
                break
    return keep


def survivors_arrays(x: np.ndarray, hits: np.ndarray, ids: np.ndarray, unseen: np.ndarray, confirm_hits: int,
                     max_coast: float, tentative_coast: float, merge_distance: float, merge_speed: float
                     ) -> np.ndarray:
    """:func:`survivors` with whole-array operations."""
    alive = unseen <= np.where(hits >= confirm_hits, max_coast, tentative_coast)
    if merge_distance <= 0 or len(x) < 2:
        return alive
    difference = x[:, None, :] - x[None, :, :]
    d = np.hypot(difference[..., 0], difference[..., 1])
    alike = np.hypot(difference[..., 2], difference[..., 3]) < merge_speed
    stronger = (hits[None, :] > hits[:, None]) | ((hits[None, :] == hits[:, None]) & (ids[None, :] < ids[:, None]))
    return alive & ~((d < merge_distance) & alike & stronger & alive[None, :]).any(axis=1)


@njit
def speeds(x: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each track's speed and the standard deviation of its speed along its velocity."""
    count = x.shape[0]
    speed, sigma = np.empty(count), np.empty(count)
    for t in range(count):
        vx, vy = x[t, 2], x[t, 3]
        speed[t] = math.hypot(vx, vy)
        scale = max(speed[t], 1e-12)
        ux, uy = vx / scale, vy / scale
        sigma[t] = math.sqrt(ux * (p[t, 2, 2] * ux + p[t, 2, 3] * uy) + uy * (p[t, 3, 2] * ux + p[t, 3, 3] * uy))
    return speed, sigma


def speeds_arrays(x: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`speeds` with whole-array operations."""
    velocities = x[:, 2:]
    speed = np.hypot(velocities[:, 0], velocities[:, 1])
    direction = velocities / np.maximum(speed, 1e-12)[:, None]
    return speed, np.sqrt(np.einsum("ti,tij,tj->t", direction, p[:, 2:, 2:], direction))


__all__ = [
    "gate_costs", "gate_costs_arrays", "inverse2", "kalman_update_arrays", "kalman_update_one", "measurements",
    "measurements_arrays", "observation", "pair_legs", "pair_legs_arrays", "predict", "predict_arrays",
    "report_rows", "scan_returns", "scan_returns_arrays", "segments", "segments_arrays", "shapes", "shapes_arrays",
    "speeds", "speeds_arrays", "survivors", "survivors_arrays",
]
