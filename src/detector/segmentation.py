"""Segmentation of one scan into runs: the object candidates of Algorithm 1.

A run is a maximal sequence of consecutive valid beams whose neighbouring
ranges differ by at most ``th_edge_max``. Growing a run from any of its beams
with that rule gives the same run, so tracking looks up the run holding a
seed beam instead of growing it again: each scan is segmented once, when it
arrives.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ScanGeometry:
    """Beam angles of a sensor: ``angle_min + i * angle_increment`` for ``n_points`` beams."""

    angle_min: float
    angle_increment: float
    n_points: int

    @property
    def sees_360(self) -> bool:
        """True when the beams cover the full circle, so runs may wrap from the last beam to the first."""
        step = abs(self.angle_increment)
        return self.n_points * step >= 2.0 * math.pi - 0.5 * step

    def angles(self) -> np.ndarray:
        return self.angle_min + self.angle_increment * np.arange(self.n_points)

    def beam_of(self, bearing: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nearest beam index of each bearing (rad), and whether the bearing is in view."""
        steps = (bearing - self.angle_min) / self.angle_increment
        n = self.n_points
        if self.sees_360:
            return np.rint(steps).astype(np.intp) % n, np.ones(bearing.shape, dtype=bool)
        # Bring the bearing within half a turn of the middle of the view first.
        turn = 2.0 * math.pi / abs(self.angle_increment)
        middle = 0.5 * (n - 1)
        steps = steps - np.rint((steps - middle) / turn) * turn
        index = np.rint(steps).astype(np.intp)
        inside = (index >= 0) & (index < n)
        return np.clip(index, 0, n - 1), inside


@dataclass(frozen=True)
class Segments:
    """The runs of one scan (all lengths; the bank applies ``th_pts_min``).

    Per beam: ``ranges`` (+inf: no return), ``valid`` and ``labels`` (run
    index, -1 for an invalid beam). Per run, with one extra sentinel row at
    the end that fails every tracking test (so that a label of -1 indexes
    it): ``begin``, ``end`` (beam indices in scan order; a run wrapping past
    the last beam has ``end < begin``), ``length``, ``mean`` (mean range) and
    ``mid`` (middle beam).
    """

    ranges: np.ndarray
    valid: np.ndarray
    labels: np.ndarray
    begin: np.ndarray
    end: np.ndarray
    length: np.ndarray
    mean: np.ndarray
    mid: np.ndarray

    @property
    def count(self) -> int:
        """Number of runs (without the sentinel)."""
        return int(self.length.shape[0]) - 1


_SENTINEL_LENGTH = -(10**9)


def segment(
    ranges: np.ndarray,
    geometry: ScanGeometry,
    *,
    dist_min: float,
    dist_max: float,
    edge_max: float,
) -> Segments:
    """Split ``ranges`` (no return = +inf) into runs."""
    n = geometry.n_points
    valid = (ranges >= dist_min) & (ranges <= dist_max)
    with np.errstate(invalid="ignore"):  # inf - inf between two no-returns: no link
        link = np.abs(ranges[1:] - ranges[:-1]) <= edge_max
    link &= valid[1:]
    link &= valid[:-1]
    cut = np.ones(n + 1, dtype=bool)  # cut[i]: no link between beams i-1 and i
    np.logical_not(link, out=cut[1:-1])
    begin = (valid & cut[:-1]).nonzero()[0]
    end = (valid & cut[1:]).nonzero()[0]
    count = begin.size
    length = end - begin + 1
    totals = np.add.reduceat(np.where(valid, ranges, 0.0), begin) if count else np.zeros(0)
    labels = np.full(n, -1, dtype=np.intp)
    labels[valid] = np.arange(count).repeat(length)
    if (
        count >= 2
        and geometry.sees_360
        and valid[0]
        and valid[-1]
        and abs(ranges[0] - ranges[-1]) <= edge_max
    ):
        # The run at the low end continues from the high end: merge the last run into the first.
        count -= 1
        labels[begin[count]:] = 0
        begin[0] = begin[count]
        length[0] += length[count]
        totals[0] += totals[count]
    begin_s = _with_sentinel(begin, count, 0)
    end_s = _with_sentinel(end, count, 0)
    length_s = _with_sentinel(length, count, _SENTINEL_LENGTH)
    mean = _with_sentinel(totals / np.maximum(length, 1), count, np.nan)
    mid = (begin_s + (length_s - 1) // 2) % n
    mid[count] = 0
    return Segments(ranges, valid, labels, begin_s, end_s, length_s, mean, mid)


def _with_sentinel(values: np.ndarray, count: int, fill: float) -> np.ndarray:
    """The first ``count`` values followed by one sentinel value."""
    out = np.empty(count + 1, dtype=values.dtype)
    out[:count] = values[:count]
    out[count] = fill
    return out
