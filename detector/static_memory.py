"""A memory of what does not move: a world-frame grid of returns that builds up over seconds and fades.

Every scan's returns, placed in a world frame (``odom``, else ``map``), add
to the cells they fall in; a cell's evidence fades with time constant
``fade``. A cell hit in most scans for ``static_after`` seconds is static:
walls, furniture, parked things, and a person who stood still that long
(who becomes free to move again once the evidence fades). A segment whose
returns fall mostly in static cells is static, however its visible ends come
and go; this is what keeps pieces of walls from being reported as moving
while the robot drives and turns.

The grid covers a square of ``extent`` metres around the sensor and moves
with it in whole cells; evidence fades lazily (each cell remembers when it
was last hit), so a scan costs in proportion to its returns, not to the grid.
"""

from __future__ import annotations

import math

import numpy as np

from detector.compile import COMPILED, njit
from detector.track_config import StaticMemoryConfig


NEIGHBOURS = np.array([(i, j) for i in (-1, 0, 1) for j in (-1, 0, 1)])


class StaticMemory:
    """The grid; see the module's docstring."""

    def __init__(self, config: StaticMemoryConfig = StaticMemoryConfig()) -> None:
        self.config = config
        self.cells = int(round(config.extent / config.resolution))
        self._evidence = np.zeros((self.cells, self.cells))
        self._last = np.full((self.cells, self.cells), -np.inf)
        self._origin: tuple[int, int] | None = None  # the world cell (ix, iy) that is the grid's cell (0, 0)
        self._stamp: float | None = None
        self._rate = 10.0
        self._threshold = config.threshold(self._rate)

    def update(self, stamp: float, sensor: tuple[float, float], points: np.ndarray) -> None:
        """Add one scan's returns ``points`` (N, 2), in the world frame, seen from ``sensor`` (x, y) at ``stamp``."""
        points = np.asarray(points, dtype=float).reshape(-1, 2)
        if self._stamp is not None:
            if stamp <= self._stamp:
                raise ValueError(f"stamp {stamp} is not after the previous one ({self._stamp})")
            self._rate = 0.9 * self._rate + 0.1 / (stamp - self._stamp)
            self._threshold = self.config.threshold(self._rate)
        self._stamp = float(stamp)
        self._follow(float(sensor[0]), float(sensor[1]))
        hit = _hit if COMPILED else _hit_arrays
        hit(self._evidence, self._last, points, self._origin[0], self._origin[1], self.config.resolution,
            self._stamp, self.config.fade)

    def static(self, points: np.ndarray) -> np.ndarray:
        """Whether each point (N, 2), world frame, falls in or next to a static cell (False outside the grid).

        The neighbours count since sensor noise spreads a surface's returns
        over the cells on either side of a cell boundary.
        """
        points = np.asarray(points, dtype=float).reshape(-1, 2)
        out = np.zeros(len(points), dtype=bool)
        if self._stamp is None:
            return out
        static = _static if COMPILED else _static_arrays
        static(self._evidence, self._last, points, self._origin[0], self._origin[1], self.config.resolution,
               self._stamp, self.config.fade, self._threshold - 1e-9, out)
        return out

    def segment_is_static(self, points: np.ndarray) -> bool:
        """Whether a segment's returns (N, 2) lie mostly in static cells."""
        mask = self.static(points)
        return bool(mask.size and mask.mean() >= self.config.static_share)

    # ------------------------------------------------------------ internals
    def _follow(self, x: float, y: float) -> None:
        """Keep the sensor at (x, y) within the middle half of the grid, moving the grid in whole cells."""
        resolution, half = self.config.resolution, self.cells // 2
        cell = (math.floor(x / resolution), math.floor(y / resolution))
        if self._origin is None:
            self._origin = (cell[0] - half, cell[1] - half)
            return
        offset = (cell[0] - (self._origin[0] + half), cell[1] - (self._origin[1] + half))
        if abs(offset[0]) <= self.cells // 4 and abs(offset[1]) <= self.cells // 4:
            return
        self._evidence = _shifted(self._evidence, offset, 0.0)
        self._last = _shifted(self._last, offset, -np.inf)
        self._origin = (self._origin[0] + offset[0], self._origin[1] + offset[1])


@njit
def _faded(evidence: np.ndarray, last: np.ndarray, i: int, j: int, stamp: float, fade: float) -> float:
    """The evidence of cell (i, j) at ``stamp``."""
    age = stamp - last[i, j]
    return evidence[i, j] * math.exp(-age / fade) if age < math.inf else 0.0


@njit
def _hit(evidence: np.ndarray, last: np.ndarray, points: np.ndarray, x0: int, y0: int, resolution: float,
         stamp: float, fade: float) -> None:
    """One hit at ``stamp`` for each cell some of the world ``points`` fall in (several points: one hit)."""
    n = evidence.shape[0]
    for k in range(points.shape[0]):
        x, y = points[k, 0], points[k, 1]
        if not (math.isfinite(x) and math.isfinite(y)):
            continue
        i, j = int(math.floor(x / resolution)) - x0, int(math.floor(y / resolution)) - y0
        if 0 <= i < n and 0 <= j < n and last[i, j] != stamp:
            evidence[i, j] = _faded(evidence, last, i, j, stamp, fade) + 1.0
            last[i, j] = stamp


@njit
def _static(evidence: np.ndarray, last: np.ndarray, points: np.ndarray, x0: int, y0: int, resolution: float,
            stamp: float, fade: float, threshold: float, out: np.ndarray) -> None:
    """``out[k]``: whether point ``k`` falls in the grid in or next to a cell whose evidence reaches ``threshold``."""
    n = evidence.shape[0]
    for k in range(points.shape[0]):
        i, j = int(math.floor(points[k, 0] / resolution)) - x0, int(math.floor(points[k, 1] / resolution)) - y0
        if not (0 <= i < n and 0 <= j < n):
            continue
        best = 0.0
        for a in range(max(i - 1, 0), min(i + 2, n)):
            for b in range(max(j - 1, 0), min(j + 2, n)):
                best = max(best, _faded(evidence, last, a, b, stamp, fade))
        out[k] = best >= threshold


def _hit_arrays(evidence: np.ndarray, last: np.ndarray, points: np.ndarray, x0: int, y0: int, resolution: float,
                stamp: float, fade: float) -> None:
    """:func:`_hit` with whole-array operations (the path without numba)."""
    i, j = _cells(points[np.isfinite(points).all(axis=1)], x0, y0, resolution)
    n = evidence.shape[0]
    inside = (i >= 0) & (i < n) & (j >= 0) & (j < n)
    i, j = i[inside], j[inside]
    # a cell hit by several points gets one hit: repeated indices assign the same value
    age = stamp - last[i, j]
    evidence[i, j] = np.where(np.isfinite(age), evidence[i, j] * np.exp(-age / fade), 0.0) + 1.0
    last[i, j] = stamp


def _static_arrays(evidence: np.ndarray, last: np.ndarray, points: np.ndarray, x0: int, y0: int,
                   resolution: float, stamp: float, fade: float, threshold: float, out: np.ndarray) -> None:
    """:func:`_static` with whole-array operations (the path without numba)."""
    n = evidence.shape[0]
    i, j = _cells(points, x0, y0, resolution)
    inside = (i >= 0) & (i < n) & (j >= 0) & (j < n)
    rows = np.clip(i[inside, None] + NEIGHBOURS[:, 0], 0, n - 1)
    cols = np.clip(j[inside, None] + NEIGHBOURS[:, 1], 0, n - 1)
    age = stamp - last[rows, cols]
    faded = np.where(np.isfinite(age), evidence[rows, cols] * np.exp(-age / fade), 0.0)
    out[inside] = faded.max(axis=1) >= threshold


def _cells(points: np.ndarray, x0: int, y0: int, resolution: float) -> tuple[np.ndarray, np.ndarray]:
    """The grid cell (i, j) of each point (N, 2)."""
    cells = np.floor(points / resolution).astype(np.int64)
    return cells[:, 0] - x0, cells[:, 1] - y0


def _shifted(grid: np.ndarray, shift: tuple[int, int], fill: float) -> np.ndarray:
    """The grid seen from an origin ``shift`` cells on: cell (i, j) becomes old (i + dx, j + dy)."""
    out = np.full_like(grid, fill)
    n = grid.shape[0]
    dx, dy = shift
    if abs(dx) >= n or abs(dy) >= n:
        return out
    src_x, dst_x = slice(max(dx, 0), n + min(dx, 0)), slice(max(-dx, 0), n + min(-dx, 0))
    src_y, dst_y = slice(max(dy, 0), n + min(dy, 0)), slice(max(-dy, 0), n + min(-dy, 0))
    out[dst_x, dst_y] = grid[src_x, src_y]
    return out


__all__ = ["StaticMemory", "StaticMemoryConfig"]
