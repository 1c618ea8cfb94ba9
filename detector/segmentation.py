"""Segmentation of one scan into runs: the object candidates of Algorithm 1.

A run is a maximal sequence of consecutive valid beams whose neighbouring
ranges differ by at most ``th_edge_max``. Growing a run from any of its beams
with that rule gives the same run, so tracking looks up the run holding a
seed beam instead of growing it again: each scan is segmented once, when it
arrives.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from detector.compile import COMPILED, njit
from detector.scan_geometry import ScanGeometry


@dataclass(frozen=True)
class Segments:
    """The runs of one scan (all lengths; the bank applies ``th_pts_min``).

    Per beam: ``ranges`` (+inf: no return), ``valid`` and ``labels`` (run
    index, -1 for an invalid beam). Per run, as arrays with one extra sentinel
    entry at the end that fails every tracking test (so that a label of -1
    indexes it): ``length``, ``mean`` (mean range) and ``mid`` (middle beam).
    ``table`` holds each run's :data:`ROW`, one row per run (no sentinel).
    """

    ranges: np.ndarray
    valid: np.ndarray
    labels: np.ndarray
    length: np.ndarray
    mean: np.ndarray
    mid: np.ndarray
    table: np.ndarray

    @property
    def count(self) -> int:
        """Number of runs (without the sentinel)."""
        return int(self.table.shape[0])

    @functools.cached_property
    def lists(self) -> tuple[list[list[float]], list[float]]:
        """``table`` and ``ranges`` as Python lists, which plain Python reads fastest (made once per scan)."""
        return self.table.tolist(), self.ranges.tolist()


ROW = ("begin", "end", "length", "mean", "mid", "sum_x", "sum_y", "range_begin", "range_end")
"""Per-run values: first and last beam (a run wrapping past the last beam has end < begin),
beams, mean range, middle beam, sums of the beams' x and y, and the end beams' ranges."""

_SENTINEL_LENGTH = -(10**9)


def segment(
    ranges: np.ndarray,
    geometry: ScanGeometry,
    unit: np.ndarray,
    *,
    dist_min: float,
    dist_max: float,
    edge_max: float,
) -> Segments:
    """Split ``ranges`` (no return = +inf) into runs; ``unit`` is ``[ones, cos, sin]`` of the beam angles."""
    if COMPILED:
        valid, labels, table, length, mean, mid = _segment_loop(
            ranges, unit[1], unit[2], dist_min, dist_max, edge_max, geometry.sees_360
        )
    else:
        valid, labels, table = _segment_arrays(ranges, geometry, unit, dist_min, dist_max, edge_max)
        count = table.shape[0]
        columns = np.empty((3, count + 1))
        columns[:, :count] = table[:, 2:5].T
        columns[:, count] = (_SENTINEL_LENGTH, np.nan, 0)
        length, mean, mid = columns[0].astype(np.intp), columns[1], columns[2].astype(np.intp)
    return Segments(ranges, valid, labels, length=length, mean=mean, mid=mid, table=table)


def _segment_arrays(
    ranges: np.ndarray, geometry: ScanGeometry, unit: np.ndarray, dist_min: float, dist_max: float, edge_max: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Valid beams, labels and run table, with whole-array operations."""
    n = geometry.n_points
    valid = (ranges >= dist_min) & (ranges <= dist_max)
    with np.errstate(invalid="ignore"):  # inf - inf between two no-returns: no link
        link = np.abs(ranges[1:] - ranges[:-1]) <= edge_max
    link &= valid[1:]
    link &= valid[:-1]
    cut = np.ones(n + 1, dtype=bool)  # cut[i]: no link between beams i-1 and i
    np.logical_not(link, out=cut[1:-1])
    begin = (valid & cut[:-1]).nonzero()[0]
    count = begin.size
    labels = np.full(n, -1, dtype=np.intp)
    if count == 0:
        return valid, labels, np.zeros((0, len(ROW)))
    end = (valid & cut[1:]).nonzero()[0]
    length = end - begin + 1
    labels[valid] = np.arange(count).repeat(length)
    # Sums over [begin_k, begin_k+1) hold run k alone: the beams in between are invalid, zeroed.
    sums = np.add.reduceat(np.where(valid, ranges, 0.0) * unit, begin, axis=1)
    table = np.empty((count, len(ROW)))
    table[:, 0] = begin
    table[:, 1] = end
    table[:, 2] = length
    table[:, 3:4] = sums[0:1].T
    table[:, 5:7] = sums[1:3].T
    table[:, 7] = ranges[begin]
    table[:, 8] = ranges[end]
    if count >= 2 and geometry.sees_360 and valid[0] and valid[-1] and abs(ranges[0] - ranges[-1]) <= edge_max:
        # The run at the low end continues from the high end: merge the last run into the first.
        count -= 1
        labels[begin[count]:] = 0
        first, last = table[0], table[count]
        first[0], first[2], first[7] = last[0], first[2] + last[2], last[7]
        first[3] += last[3]
        first[5:7] += last[5:7]
        table = table[:count]
    table[:, 3] /= table[:, 2]
    table[:, 4] = (table[:, 0] + (table[:, 2] - 1) // 2) % n
    return valid, labels, table


@njit
def _segment_loop(
    ranges: np.ndarray, cos: np.ndarray, sin: np.ndarray, dist_min: float, dist_max: float, edge_max: float,
    wraps: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Valid beams, labels, run table and the per-run columns with their sentinel, in one pass (what numba compiles)."""
    n = ranges.shape[0]
    valid = np.empty(n, dtype=np.bool_)
    labels = np.full(n, -1, dtype=np.intp)
    table = np.empty((n, 9))
    run = -1
    for i in range(n):
        r = ranges[i]
        valid[i] = dist_min <= r <= dist_max
        if not valid[i]:
            continue
        if i > 0 and valid[i - 1] and abs(r - ranges[i - 1]) <= edge_max:
            table[run, 1] = i
            table[run, 2] += 1
            table[run, 3] += r
            table[run, 5] += r * cos[i]
            table[run, 6] += r * sin[i]
            table[run, 8] = r
        else:
            run += 1
            table[run, 0] = i
            table[run, 1] = i
            table[run, 2] = 1
            table[run, 3] = r
            table[run, 4] = 0
            table[run, 5] = r * cos[i]
            table[run, 6] = r * sin[i]
            table[run, 7] = r
            table[run, 8] = r
        labels[i] = run
    count = run + 1
    if count >= 2 and wraps and valid[0] and valid[n - 1] and abs(ranges[0] - ranges[n - 1]) <= edge_max:
        # The run at the low end continues from the high end: merge the last run into the first.
        count -= 1
        last = table[count]
        for i in range(int(last[0]), n):
            labels[i] = 0
        first = table[0]
        first[0], first[2], first[3], first[7] = last[0], first[2] + last[2], first[3] + last[3], last[7]
        first[5] += last[5]
        first[6] += last[6]
    length = np.empty(count + 1, dtype=np.intp)
    mean = np.empty(count + 1)
    mid = np.empty(count + 1, dtype=np.intp)
    for k in range(count):
        row = table[k]
        row[3] /= row[2]
        row[4] = (row[0] + (row[2] - 1) // 2) % n
        length[k], mean[k], mid[k] = int(row[2]), row[3], int(row[4])
    length[count], mean[count], mid[count] = _SENTINEL_LENGTH, np.nan, 0
    return valid, labels, table[:count].copy(), length, mean, mid
