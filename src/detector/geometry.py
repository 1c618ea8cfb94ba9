"""Geometry of tracked runs: positions, seen width, closest point, occlusion and static beams."""

from __future__ import annotations

import numpy as np

from detector.segmentation import Segments


def run_beams(segments: Segments, runs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Beam indices of each run as a padded (K, L_max) matrix, and the mask of real entries."""
    n = segments.ranges.shape[0]
    length = segments.length[runs]
    offsets = np.arange(int(length.max()))
    beams = (segments.begin[runs][:, None] + offsets) % n
    return beams, offsets < length[:, None]


def surface_points(segments: Segments, runs: np.ndarray, unit: np.ndarray) -> np.ndarray:
    """The paper's position: mean range placed at the middle beam's angle, (K, 2)."""
    mid = segments.mid[runs]
    return segments.mean[runs][:, None] * unit[1:, mid].T


def seen_widths(segments: Segments, runs: np.ndarray, step: float) -> np.ndarray:
    """Law of cosines between the end beams, over ``length - 1`` beam gaps."""
    rb = segments.ranges[segments.begin[runs]]
    re = segments.ranges[segments.end[runs]]
    span = (segments.length[runs] - 1) * step
    return np.sqrt(np.maximum(rb * rb + re * re - 2.0 * rb * re * np.cos(span), 0.0))


def centroids(segments: Segments, beams: np.ndarray, mask: np.ndarray, unit: np.ndarray) -> np.ndarray:
    """Mean point of each run's beams, (K, 2)."""
    r = np.where(mask, segments.ranges[beams], 0.0)
    length = mask.sum(axis=1)
    out = np.empty((beams.shape[0], 2))
    out[:, 0] = (r * unit[1, beams]).sum(axis=1) / length
    out[:, 1] = (r * unit[2, beams]).sum(axis=1) / length
    return out


def circle_radii(centroid: np.ndarray, length: np.ndarray, step: float, radius_max: float) -> np.ndarray:
    """Radius of the circle that each run of ``length`` beams with this centroid would be.

    A circle of radius R at distance D subtends a half angle p with
    ``sin p = R/D``; the run's angular extent is about one beam gap wider than
    its end beams' (half a gap each side), so ``p = length * step / 2``.
    """
    sin_p = np.sin(np.minimum(0.5 * step * length, 0.5 * np.pi - 1e-6))
    distance = np.hypot(centroid[:, 0], centroid[:, 1]) / (1.0 - _shortfall(sin_p))
    return np.minimum(distance * sin_p, radius_max)


def centres(centroid: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """Centres (K, 2) of circles of ``radius`` whose visible arcs have these centroids.

    The circle shows an arc of half angle ``t`` with ``cos t = R/D`` about its
    centre; beams sample it about evenly across, which puts the centroid
    ``R/2 (cos t + t/sin t)`` short of the centre, along the bearing.
    """
    c = np.maximum(np.hypot(centroid[:, 0], centroid[:, 1]), 1e-9)
    distance = c + 0.8 * radius
    for _ in range(3):  # fixed point of D = c + R g(t(D)); converges in a few steps
        distance = c + distance * _shortfall(np.minimum(radius / distance, 1.0))
    return centroid * (distance / c)[:, None]


def _shortfall(sin_p: np.ndarray) -> np.ndarray:
    """(D - centroid distance) / D for a circle subtending half angle p (t = pi/2 - p)."""
    t = np.arccos(np.clip(sin_p, 0.0, 1.0))
    return 0.5 * sin_p * (sin_p + t / np.maximum(np.sin(t), 1e-9))


def closest_beams(segments: Segments, beams: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Index of the first beam at the minimum range of each run."""
    ranges = np.where(mask, segments.ranges[beams], np.inf)
    return beams[np.arange(beams.shape[0]), ranges.argmin(axis=1)]


def occluded_ends(segments: Segments, runs: np.ndarray, edge_max: float, wraps: bool) -> np.ndarray:
    """True where a run's end beam borders a nearer return: something in front hides part of it."""
    ranges = segments.ranges
    n = ranges.shape[0]
    begin, end = segments.begin[runs], segments.end[runs]
    before, after = begin - 1, end + 1
    if wraps:
        before, after = before % n, after % n
    r_before = np.where(before >= 0, ranges[np.clip(before, 0, n - 1)], np.inf)
    r_after = np.where(after < n, ranges[np.clip(after, 0, n - 1)], np.inf)
    return (r_before < ranges[begin] - edge_max) | (r_after < ranges[end] - edge_max)


def static_share(
    expected: np.ndarray, observed: np.ndarray, mask: np.ndarray, tolerance: float
) -> np.ndarray:
    """Share of each run's beams whose range in the oldest scan is what a static surface would give.

    ``expected``: the newest beams' ranges as the oldest sensor pose would see
    them; ``observed``: the oldest scan's ranges at those bearings; both (K, L).
    """
    same = np.abs(expected - observed) <= tolerance
    return (same & mask).sum(axis=1) / mask.sum(axis=1)
