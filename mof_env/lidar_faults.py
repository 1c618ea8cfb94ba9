"""How a real lidar fails: weak returns lost with range, incidence and the surface, mixed edge returns, quantisation.

:func:`apply_faults` turns the exact ranges of a scan into what a driver
would publish, given for each beam the incidence angle on the surface it
hit and that surface's :class:`Surface`:

- a return is detected when its intensity, ``reflectivity * cos(incidence)
  / range**2``, beats the sensor's threshold, which varies from beam to beam
  (log-normal): a white surface at normal incidence returns half the time
  at ``detection_range``; dark surfaces (and a glossy one seen off its
  normal, which mirrors the beam away) return nothing much nearer;
- where the range steps by more than ``edge_jump`` between two beams, the
  farther beam's footprint straddles the edge and, with ``mixed_probability``,
  reports a range in between (a mixed return; against nothing behind the edge,
  within twice ``edge_jump`` of it);
- ranges are rounded to ``resolution``;
- beams without a return, or outside ``[range_min, range_max]``, are encoded
  as the driver does (``no_return``: ``inf``, ``nan``, ``zero`` or
  ``max``, the last meaning ``range_max`` plus one resolution step).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy.special import ndtr

from detector.compile import COMPILED, njit
from detector.validation import check_choice, check_number

NoReturn = Literal["inf", "nan", "zero", "max"]
NO_RETURN_CODES = ("inf", "nan", "zero", "max")


@dataclass(frozen=True)
class Surface:
    """How a material returns a lidar's beam: diffuse reflectivity (0-1) and glossiness (0 matte - 1 mirror)."""

    reflectivity: float
    glossiness: float = 0.0

    def __post_init__(self) -> None:
        check_number("surface.reflectivity", self.reflectivity, 0.0, 1.0)
        check_number("surface.glossiness", self.glossiness, 0.0, 1.0)


SURFACES: dict[str, Surface] = {
    "white_wall": Surface(0.85),
    "concrete": Surface(0.4),
    "wood": Surface(0.5),
    "dark_fabric": Surface(0.06),
    "trousers": Surface(0.15),
    "skin": Surface(0.35),
    "metal": Surface(0.6, 0.7),
    "glass": Surface(0.05, 0.95),
}
"""Named surfaces (reflectivities at near-infrared wavelengths, rounded)."""


def surface(name: str) -> Surface:
    """The named surface; an error lists the names."""
    check_choice("surface", name, sorted(SURFACES))
    return SURFACES[name]


SURFACE_KINDS = ("walls", "obstacles", "persons")
"""What a simulated beam can hit, in the order of :meth:`SceneSurfaces.table`'s rows."""


@dataclass(frozen=True)
class SceneSurfaces:
    """The surfaces (names of :data:`SURFACES`) of the walls, the discs and boxes, and the persons' legs and torsos."""

    walls: str = "white_wall"
    obstacles: str = "wood"
    persons: str = "trousers"

    def __post_init__(self) -> None:
        for kind in SURFACE_KINDS:
            check_choice(f"surfaces.{kind}", getattr(self, kind), sorted(SURFACES))

    def table(self) -> tuple[np.ndarray, np.ndarray]:
        """Reflectivities and glossinesses (3,) of walls, obstacles and persons."""
        chosen = [SURFACES[getattr(self, kind)] for kind in SURFACE_KINDS]
        return np.array([s.reflectivity for s in chosen]), np.array([s.glossiness for s in chosen])


@dataclass(frozen=True)
class LidarFaults:
    """The failure model's settings; lengths in metres."""

    detection_range: float = 12.0
    """A white surface (reflectivity 1) at normal incidence is detected half the time at this range."""
    detection_spread: float = 0.5
    """Spread of the detection threshold from beam to beam (natural log of intensity)."""
    glossy_exponent: float = 40.0
    """A glossy surface's mirror part returns ``cos(incidence) ** glossy_exponent`` of its light."""
    edge_jump: float = 0.3
    """A range step larger than this between neighbouring beams is an edge."""
    mixed_probability: float = 0.1
    """Chance that the farther beam at an edge reports a mixed range (0.1: the shared recordings' share of mixed
    returns at range jumps, 0.5-4.5 %, in the simulator's scenes)."""
    resolution: float = 0.001
    """Ranges are multiples of this."""
    no_return: NoReturn = "inf"
    """How beams without a valid return are published."""

    def __post_init__(self) -> None:
        check_number("faults.detection_range", self.detection_range, 0.0, 1000.0, low_open=True)
        check_number("faults.detection_spread", self.detection_spread, 0.0, 10.0, low_open=True)
        check_number("faults.glossy_exponent", self.glossy_exponent, 1.0, 1000.0)
        check_number("faults.edge_jump", self.edge_jump, 0.0, 100.0, low_open=True)
        check_number("faults.mixed_probability", self.mixed_probability, 0.0, 1.0)
        check_number("faults.resolution", self.resolution, 0.0, 1.0)
        check_choice("faults.no_return", self.no_return, NO_RETURN_CODES)

    def return_probability(self, ranges: np.ndarray, incidence: np.ndarray, reflectivity: np.ndarray,
                           glossiness: np.ndarray) -> np.ndarray:
        """Chance that each beam's return is detected (0 where nothing was hit)."""
        r = np.asarray(ranges, dtype=float)
        cosine = np.clip(np.cos(np.asarray(incidence, dtype=float)), 0.0, 1.0)
        gloss = np.asarray(glossiness, dtype=float)
        seen = np.asarray(reflectivity, dtype=float)
        if gloss.any():
            seen = seen * ((1.0 - gloss) + gloss * cosine ** (self.glossy_exponent - 1))
        with np.errstate(divide="ignore", invalid="ignore"):
            margin = np.log(seen * cosine) - 2.0 * np.log(r / self.detection_range)
        # Nothing hit (inf), no range (0) and undefined margins (NaN) never return.
        margin = np.where(np.isfinite(r) & (r > 0) & (margin == margin), margin, -np.inf)
        return ndtr(margin / self.detection_spread)


def apply_faults(
    ranges: np.ndarray, incidence: np.ndarray, reflectivity: np.ndarray, glossiness: np.ndarray,
    faults: LidarFaults, rng: np.random.Generator, range_min: float, range_max: float,
) -> np.ndarray:
    """What the driver publishes for exact ``ranges`` (inf: nothing hit), one scan of (n,) beams."""
    r = np.asarray(ranges, dtype=float).copy()
    detected = rng.random(r.shape) < faults.return_probability(r, incidence, reflectivity, glossiness)
    r, detected = _mixed_returns(r, detected, faults, rng)
    if faults.resolution > 0:
        r = np.round(r / faults.resolution) * faults.resolution
    valid = detected & np.isfinite(r) & (r >= range_min) & (r <= range_max)
    return np.where(valid, r, no_return_value(faults.no_return, range_max, faults.resolution))


def no_return_value(code: NoReturn, range_max: float, resolution: float) -> float:
    """The range a driver publishes for a beam without a valid return."""
    return {"inf": math.inf, "nan": math.nan, "zero": 0.0, "max": range_max + max(resolution, 1e-3)}[code]


def _mixed_returns(r: np.ndarray, detected: np.ndarray, faults: LidarFaults,
                   rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """At each edge, the farther beam reports a range between both sides (detected as the near one is)."""
    if faults.mixed_probability == 0 or r.size < 2:
        return r, detected
    chance = rng.random(r.size - 1)
    edges = mixed_edges_loop if COMPILED else mixed_edges_arrays
    far_index, near_index, near, background = edges(r, chance, faults.mixed_probability, faults.edge_jump)
    out, seen = r.copy(), detected.copy()
    out[far_index] = near + rng.random(far_index.size) * (background - near)
    seen[far_index] = detected[near_index]
    return out, seen


def mixed_edges_arrays(
    r: np.ndarray, chance: np.ndarray, probability: float, jump: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The edges whose farther beam reports a mixed return (``chance`` below ``probability``, one draw per pair of
    neighbours): the farther and the nearer beam's indices, the near range and the background's (the far range, or
    twice ``jump`` behind the edge where nothing is behind it)."""
    near, far = np.minimum(r[:-1], r[1:]), np.maximum(r[:-1], r[1:])
    with np.errstate(invalid="ignore"):
        edge = np.isfinite(near) & (far - near > jump) & (chance < probability)
    second_is_far = r[1:] >= r[:-1]
    pairs = np.arange(r.size - 1)
    far_index = np.where(second_is_far, pairs + 1, pairs)[edge]
    near_index = np.where(second_is_far, pairs, pairs + 1)[edge]
    near, far = near[edge], far[edge]
    return far_index, near_index, near, np.where(np.isfinite(far), far, near + 2.0 * jump)


@njit
def mixed_edges_loop(
    r: np.ndarray, chance: np.ndarray, probability: float, jump: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`mixed_edges_arrays` as one loop over the pairs of neighbouring beams (what numba compiles)."""
    n = r.shape[0] - 1
    far_index, near_index = np.empty(n, dtype=np.intp), np.empty(n, dtype=np.intp)
    near, background = np.empty(n), np.empty(n)
    count = 0
    for i in range(n):
        a, b = r[i], r[i + 1]
        if np.isnan(a) or np.isnan(b):  # np.minimum's NaN: never an edge
            continue
        low, high = (a, b) if a <= b else (b, a)
        if np.isfinite(low) and high - low > jump and chance[i] < probability:
            far_index[count], near_index[count] = (i + 1, i) if b >= a else (i, i + 1)
            near[count] = low
            background[count] = high if np.isfinite(high) else low + 2.0 * jump
            count += 1
    return far_index[:count], near_index[:count], near[:count], background[:count]


__all__ = [
    "LidarFaults", "NO_RETURN_CODES", "SURFACES", "SURFACE_KINDS", "SceneSurfaces", "Surface", "apply_faults",
    "mixed_edges_arrays", "mixed_edges_loop", "no_return_value", "surface",
]
