"""The beams of a 2D range sensor: where each one points."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ScanGeometry:
    """Beam angles of a sensor: ``angle_min + i * angle_increment`` for ``n_points`` beams."""

    angle_min: float
    angle_increment: float
    n_points: int

    @functools.cached_property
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


__all__ = ["ScanGeometry"]
