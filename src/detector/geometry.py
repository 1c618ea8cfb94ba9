"""Geometry of one tracked object: seen width, centre, closest beam, occlusion and static beams.

These run once per tracked object on Python numbers: for the few objects of a
scan that is cheaper than array operations, whose fixed cost per call is the
larger part here.
"""

from __future__ import annotations

import math

import numpy as np

from detector.segmentation import ScanGeometry


def seen_width(range_begin: float, range_end: float, length: float, step: float) -> float:
    """Law of cosines between a run's end beams, over ``length - 1`` beam gaps of ``step`` rad."""
    span = (length - 1) * step
    squared = range_begin**2 + range_end**2 - 2.0 * range_begin * range_end * math.cos(span)
    return math.sqrt(max(squared, 0.0))


def circle_radius(cx: float, cy: float, length: float, step: float, radius_max: float) -> float:
    """Radius of the circle that a run of ``length`` beams with centroid (cx, cy) would be.

    A circle of radius R at distance D subtends a half angle p with
    ``sin p = R/D``; the run's angular extent is about one beam gap wider than
    its end beams' (half a gap each side), so ``p = length * step / 2``.
    """
    sin_p = math.sin(min(0.5 * step * length, 0.5 * math.pi - 1e-6))
    distance = math.hypot(cx, cy) / (1.0 - _shortfall(sin_p))
    return min(distance * sin_p, radius_max)


def circle_centre(cx: float, cy: float, radius: float) -> tuple[float, float]:
    """Centre of a circle of ``radius`` whose visible arc has its centroid at (cx, cy).

    The circle shows an arc of half angle ``t`` with ``cos t = R/D`` about its
    centre; beams sample it about evenly across, which puts the centroid
    ``R/2 (cos t + t/sin t)`` short of the centre, along the bearing.
    """
    c = max(math.hypot(cx, cy), 1e-9)
    distance = c + 0.8 * radius
    for _ in range(2):  # fixed point of D = c + D * shortfall(R/D): two steps reach millimetres
        distance = c + distance * _shortfall(min(radius / distance, 1.0))
    scale = distance / c
    return cx * scale, cy * scale


def _shortfall(sin_p: float) -> float:
    """(D - centroid distance) / D for a circle subtending half angle p (t = pi/2 - p)."""
    t = math.acos(min(max(sin_p, 0.0), 1.0))
    return 0.5 * sin_p * (sin_p + t / max(math.sin(t), 1e-9))


def closest_beam(ranges: np.ndarray, begin: int, length: int) -> int:
    """The first beam at the smallest range of the run of ``length`` beams from ``begin`` (may wrap)."""
    n = ranges.shape[0]
    if begin + length <= n:
        return begin + int(ranges[begin : begin + length].argmin())
    beams = (begin + np.arange(length)) % n
    return int(beams[ranges[beams].argmin()])


def occluded(ranges: np.ndarray, begin: int, end: int, edge_max: float, wraps: bool) -> bool:
    """Whether a run's end beam borders a nearer return: something in front hides part of it."""
    n = ranges.shape[0]
    before, after = begin - 1, end + 1
    if wraps:
        before, after = before % n, after % n
    if 0 <= before < n and ranges[before] < ranges[begin] - edge_max:
        return True
    return 0 <= after < n and bool(ranges[after] < ranges[end] - edge_max)


def static_share(
    new_ranges: np.ndarray,
    old_scan: np.ndarray,
    beams: np.ndarray | slice,
    unit: np.ndarray,
    moved: np.ndarray | None,
    geometry: ScanGeometry,
    tolerance: float,
) -> float:
    """Share of a run's beams whose ranges a static surface would also give in the oldest scan.

    ``new_ranges`` are the run's ranges at ``beams`` (indices or a slice) in the newest scan;
    ``moved`` is the newest sensor pose in the oldest sensor frame (``None``:
    the sensor stood still), used to look where the oldest scan saw the same points.
    """
    if moved is None:
        expected, observed = new_ranges, old_scan[beams]
    else:
        x = new_ranges * unit[1, beams]
        y = new_ranges * unit[2, beams]
        c, s = math.cos(moved[2]), math.sin(moved[2])
        px, py = c * x - s * y + moved[0], s * x + c * y + moved[1]
        old_beams, inside = geometry.beam_of(np.arctan2(py, px))
        expected = np.hypot(px, py)
        observed = np.where(inside, old_scan[old_beams], np.inf)
    with np.errstate(invalid="ignore"):  # inf - inf: no return in both, not a static surface
        same = np.abs(expected - observed) <= tolerance
    return float(same.mean())
