"""The track layer's measurement of a scan in two compiled calls around the static memory, with whole-array twins.

:meth:`detector.track_layer.TrackLayer.measure` is

1. :func:`candidates`: the scan's returns (sensor frame and world frame),
   their segments, which of them are kept (enough returns for their range,
   no wider than ``max_width``, over less than half a turn), which may start
   a track (``strong``) or make a measurement alone (``lone``), and which lie
   where a moving track is about to be (``guarded``);
2. the static memory's update and test of those returns (its own kernels);
3. :func:`measured`: the kept segments' shapes and centres, their
   uncertainty along hidden or flat sides, and the measurements, legs
   paired (:func:`detector.track_kernels.measurements`).

Each has a twin of whole-array numpy operations with the same arguments and
results (``*_arrays``), which the track layer runs without numba; a test
checks that both give the same measurements.
"""

from __future__ import annotations

import math

import numpy as np

from detector import track_kernels as tk
from detector.compile import njit

CANDIDATE_SETTINGS = ("range_min", "range_max", "cluster_distance", "cluster_distance_max", "spacing", "step",
                      "max_width", "min_beams", "min_object_width", "track_beams", "moving_guard")
"""The order of :func:`candidates`' ``settings``: ``spacing`` is the breakpoint's growth per beam and metre of
range (the beam step over the sine of the grazing angle), ``step`` the beam step (rad), ``min_object_width``
0 for none."""

SHAPE_SETTINGS = ("step", "radius_max", "leg_width", "range_min", "occluded_noise", "pair_distance",
                  "person_noise", "leg_noise", "object_noise")
"""The order of :func:`measured`'s ``settings``."""


@njit
def candidates(
    ranges: np.ndarray, cos: np.ndarray, sin: np.ndarray, motion: np.ndarray, time_increment: float,
    ahead: np.ndarray, pose: tuple, wraps: bool, settings: tuple,
) -> tuple:
    """Step 1 for a scan's ``ranges`` seen from ``pose`` (x, y, cos yaw, sin yaw); ``ahead`` (M, 2): where
    the moving tracks are predicted (world frame).

    Returns, per return: its beam (modulo the beams), its point in the
    sensor frame and in the world frame, its segment; per segment: its size,
    mean point (sensor frame), first, last and nearest return, width, and
    whether it is kept, strong, lone and guarded.
    """
    range_min, range_max, distance_min, distance_max, spacing, step = settings[:6]
    max_width, min_beams, min_object_width, track_beams, moving_guard = settings[6:]
    n = ranges.shape[0]
    unfolded, points = tk.scan_returns(ranges, cos, sin, range_min, range_max, wraps, motion, time_increment)
    m = unfolded.shape[0]
    beam = unfolded % n  # on a full circle the beams past the seam count on from n
    labels, size, mean, first, last, closest = tk.segments(points, ranges[beam], unfolded, distance_min, distance_max,
                                                           spacing)
    x, y, c, s = pose
    world = np.empty((m, 2))
    for j in range(m):
        world[j, 0] = c * points[j, 0] - s * points[j, 1] + x
        world[j, 1] = s * points[j, 0] + c * points[j, 1] + y
    count = size.shape[0]
    width = np.empty(count)
    keep, strong = np.empty(count, dtype=np.bool_), np.empty(count, dtype=np.bool_)
    lone, guarded = np.empty(count, dtype=np.bool_), np.zeros(count, dtype=np.bool_)
    for k in range(count):
        f, e = first[k], last[k]
        width[k] = math.hypot(points[e, 0] - points[f, 0], points[e, 1] - points[f, 1])
        half_turn = ((beam[e] - beam[f]) % n + 1) * step  # over more than half a turn: around the sensor
        need = min_beams
        if min_object_width > 0.0:
            spanned = min_object_width / (max(math.hypot(mean[k, 0], mean[k, 1]), 1e-9) * step)
            need = min(max(float(math.ceil(spanned)), 1.0), min_beams)
        keep[k] = size[k] >= min(need, track_beams) and width[k] <= max_width and half_turn <= math.pi
        strong[k], lone[k] = size[k] >= need, size[k] >= min_beams
        if moving_guard > 0.0:
            wx, wy = c * mean[k, 0] - s * mean[k, 1] + x, s * mean[k, 0] + c * mean[k, 1] + y
            for a in range(ahead.shape[0]):
                if math.hypot(wx - ahead[a, 0], wy - ahead[a, 1]) <= moving_guard:
                    guarded[k] = True
                    break
    return beam, points, world, labels, size, mean, first, last, closest, width, keep, strong, lone, guarded


def candidates_arrays(
    ranges: np.ndarray, cos: np.ndarray, sin: np.ndarray, motion: np.ndarray, time_increment: float,
    ahead: np.ndarray, pose: tuple, wraps: bool, settings: tuple,
) -> tuple:
    """:func:`candidates` with whole-array operations."""
    range_min, range_max, distance_min, distance_max, spacing, step = settings[:6]
    max_width, min_beams, min_object_width, track_beams, moving_guard = settings[6:]
    n = ranges.shape[0]
    beam, points = tk.scan_returns_arrays(ranges, cos, sin, range_min, range_max, wraps, motion, time_increment)
    labels, size, mean, first, last, closest = tk.segments_arrays(
        points, ranges[beam % n], beam, distance_min, distance_max, spacing)
    beam = beam % n
    x, y, c, s = pose
    rotation = np.array([[c, -s], [s, c]])
    world = points @ rotation.T + (x, y)
    width = np.hypot(*(points[last] - points[first]).T)
    half_turn = ((beam[last] - beam[first]) % n + 1) * step
    need = np.full(len(size), float(min_beams))
    if min_object_width > 0.0:
        spanned = min_object_width / (np.maximum(np.hypot(*mean.T), 1e-9) * step)
        need = np.clip(np.ceil(spanned), 1, min_beams)
    keep = (size >= np.minimum(need, track_beams)) & (width <= max_width) & (half_turn <= math.pi)
    guarded = np.zeros(len(size), dtype=bool)
    if moving_guard > 0.0 and len(ahead) and len(size):
        centroids = mean @ rotation.T + (x, y)
        d = np.hypot(*(centroids[:, None, :] - ahead[None, :, :]).transpose(2, 0, 1))
        guarded = d.min(axis=1) <= moving_guard
    return (beam, points, world, labels, size, mean, first, last, closest, width, keep, size >= need,
            size >= min_beams, guarded)


@njit
def measured(
    points: np.ndarray, beam: np.ndarray, ranges: np.ndarray, directions: np.ndarray, mean: np.ndarray,
    first: np.ndarray, last: np.ndarray, closest: np.ndarray, width: np.ndarray, keep: np.ndarray,
    strong: np.ndarray, lone: np.ndarray, pose: tuple, wraps: bool, legs_paired: bool, settings: tuple,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Step 3 for the segments ``keep`` selects of :func:`candidates`' results, seen from ``pose``: the fields
    of :class:`detector.track_layer.Measurements` (world frame)."""
    step, radius_max, leg_width, range_min, occluded_noise = settings[:5]
    pair_distance, person_noise, leg_noise, object_noise = settings[5:]
    n = ranges.shape[0]
    kept = np.nonzero(keep)[0]
    f, e = first[kept], last[kept]
    shapes, hidden, depth = tk.shapes(points, mean[kept], f, e, beam, ranges, n, wraps, step, radius_max, leg_width,
                                      range_min)
    x, y, c, s = pose
    k = kept.shape[0]
    centres, ends, along = np.empty((k, 2)), np.empty((k, 2), dtype=np.intp), np.zeros((k, 2, 2))
    for q in range(k):
        sx, sy = shapes[q, 0], shapes[q, 1]
        wx, wy = c * sx - s * sy, s * sx + c * sy  # the centre's bearing, world axes
        centres[q, 0], centres[q, 1] = wx + x, wy + y
        ends[q, 0], ends[q, 1] = beam[f[q]], beam[e[q]]
        dx, dy = points[e[q], 0] - points[f[q], 0], points[e[q], 1] - points[f[q], 1]
        chord_x, chord_y = c * dx - s * dy, s * dx + c * dy
        sigma = occluded_noise if hidden[q] else 0.0
        # along the chord: a hidden end; along the bearing: the depth a partly hidden round object may have
        _add_along(along[q], chord_x, chord_y, sigma)
        _add_along(along[q], wx, wy, depth[q])
    closest_beam = np.empty(k, dtype=np.intp)
    for q in range(k):
        closest_beam[q] = beam[closest[kept[q]]]
    return tk.measurements(centres, width[kept], ends, closest_beam, ranges, directions, along, strong[kept],
                           lone[kept], legs_paired, leg_width, pair_distance, person_noise, leg_noise, object_noise)


@njit
def _add_along(out: np.ndarray, ux: float, uy: float, sigma: float) -> None:
    """Add to ``out`` (2, 2) the covariance of ``sigma`` (m) along the direction (ux, uy), none across."""
    norm = max(math.hypot(ux, uy), 1e-9)
    ux, uy = ux / norm, uy / norm
    v = sigma * sigma
    out[0, 0] += v * ux * ux
    out[0, 1] += v * ux * uy
    out[1, 0] += v * uy * ux
    out[1, 1] += v * uy * uy


def measured_arrays(
    points: np.ndarray, beam: np.ndarray, ranges: np.ndarray, directions: np.ndarray, mean: np.ndarray,
    first: np.ndarray, last: np.ndarray, closest: np.ndarray, width: np.ndarray, keep: np.ndarray,
    strong: np.ndarray, lone: np.ndarray, pose: tuple, wraps: bool, legs_paired: bool, settings: tuple,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`measured` with whole-array operations."""
    step, radius_max, leg_width, range_min, occluded_noise = settings[:5]
    pair_distance, person_noise, leg_noise, object_noise = settings[5:]
    f, e = first[keep], last[keep]
    shapes, hidden, depth = tk.shapes_arrays(points, mean[keep], f, e, beam, ranges, ranges.shape[0], wraps, step,
                                             radius_max, leg_width, range_min)
    x, y, c, s = pose
    rotation = np.array([[c, -s], [s, c]])
    bearing = shapes @ rotation.T
    chord = (points[e] - points[f]) @ rotation.T
    along = _along(chord, np.where(hidden, occluded_noise, 0.0)) + _along(bearing, depth)
    ends = np.stack((beam[f], beam[e]), axis=1)
    return tk.measurements_arrays(bearing + (x, y), width[keep], ends, beam[closest[keep]], ranges, directions, along,
                                  strong[keep], lone[keep], legs_paired, leg_width, pair_distance, person_noise,
                                  leg_noise, object_noise)


def _along(chord: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """(K, 2, 2) covariances of ``sigma`` (m) along each chord (K, 2), none across."""
    u = chord / np.maximum(np.hypot(chord[:, 0], chord[:, 1]), 1e-9)[:, None]
    return (sigma**2)[:, None, None] * (u[:, :, None] * u[:, None, :])


__all__ = ["CANDIDATE_SETTINGS", "SHAPE_SETTINGS", "candidates", "candidates_arrays", "measured", "measured_arrays"]
