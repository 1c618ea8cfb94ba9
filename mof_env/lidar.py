"""A 2D lidar (RPLIDAR-like by default): LaserScan-like scans with noise, dropouts and a mounting pose.

Two models: ``clean`` returns every beam that hits something in range (with
Gaussian noise and optional uniform dropouts), ``realistic`` fails as real
lidars do (:mod:`mof_env.lidar_faults`): weak returns lost with range,
incidence and the surface hit, mixed returns at edges, quantised ranges and
invalid beams published as the driver would (inf, NaN, 0 or past
``range_max``). The lidar cuts the scene at its mounting ``height``: below
a person's ``leg_height`` it sees the two legs, above it the torso.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, ClassVar, Literal

import numpy as np

from detector.compile import COMPILED, njit
from mof_env.geometry import Pose
from mof_env.lidar_faults import LidarFaults, SceneSurfaces, apply_faults
from mof_env.maps import StaticMap
from mof_env.obstacles import DynamicShapes
from mof_env.raycasting import RayCaster
from mof_env.records import ArrayRecord
from detector.validation import check_bool, check_choice, check_int, check_mount, check_number

LidarModel = Literal["clean", "realistic"]
LIDAR_MODELS = ("clean", "realistic")
WALL, OBSTACLE, PERSON = 0, 1, 2
"""Rows of :meth:`SceneSurfaces.table`: what a beam hit."""


@dataclass(frozen=True)
class LidarConfig:
    """Beams at ``angle_min + i * 2 pi / n_beams`` (360 deg) or spread over ``fov`` (rad) when smaller."""

    enabled: bool = True
    n_beams: int = 360
    fov: float = 2 * math.pi
    angle_min: float = -math.pi
    range_min: float = 0.15
    range_max: float = 8.0
    rate: float = 11.0
    """Scans per second (Hz)."""
    noise_std: float = 0.01
    """Gaussian range noise (m)."""
    dropout: float = 0.0
    """Probability that a beam returns nothing."""
    mount: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Sensor pose (x, y, yaw) in ``base_link``."""
    rotating: bool = False
    """Sweep the beams as a spinning lidar does, one turn per ``1 / rate`` s: beam ``i`` is taken
    ``i * time_increment`` after the scan's stamp, from the robot's pose then and of the world as it is then
    (to a slice's time: see ``sweep_slices``). False takes every beam at the stamp."""
    sweep_slices: int = 24
    """With ``rotating``: the sweep is cast in this many slices of consecutive beams (at most one per beam),
    each at the time of its middle beam (within a slice, a shape at speed v is off by at most v * slice time / 2)."""
    height: float = 0.3
    """Mounting height above the floor (m): below a person's leg height the beams cut its legs."""
    model: LidarModel = "clean"
    """``clean``: every beam that hits something in range returns it; ``realistic``: beams fail as ``faults`` say."""
    faults: LidarFaults = LidarFaults()
    """The failure model of ``realistic`` (mapping of :class:`mof_env.lidar_faults.LidarFaults` fields)."""
    surfaces: SceneSurfaces = SceneSurfaces()
    """What walls, obstacles and persons are made of, for ``realistic`` (names of ``lidar_faults.SURFACES``)."""

    NESTED: ClassVar[dict[str, type]] = {"faults": LidarFaults, "surfaces": SceneSurfaces}

    @classmethod
    def clean(cls) -> LidarConfig:
        """The clean lidar: every beam hitting something within range returns, with 1 cm noise."""
        return cls()

    @classmethod
    def realistic(cls) -> LidarConfig:
        """The RPLIDAR-like geometry with the realistic failure model (the scenarios' default)."""
        return cls(model="realistic")

    @classmethod
    def urg_04lx(cls) -> LidarConfig:
        """The Hokuyo URG-04LX of the shared recordings: 726 beams over 4.45 rad, 0.02-5.6 m, 10 Hz, realistic
        failures with invalid beams published as NaN."""
        return cls(
            n_beams=726, fov=725 * 0.006136, angle_min=-2.3562, range_min=0.02, range_max=5.6, rate=10.0,
            noise_std=0.01, model="realistic", faults=LidarFaults(no_return="nan"),
        )

    def __post_init__(self) -> None:
        check_bool("lidar.enabled", self.enabled)
        check_int("lidar.n_beams", self.n_beams, 3, 100_000)
        check_number("lidar.fov", self.fov, 0.0, 2 * math.pi, low_open=True)
        check_number("lidar.angle_min", self.angle_min, -2 * math.pi, 2 * math.pi)
        check_number("lidar.range_min", self.range_min, 0.0, 1000.0)
        check_number("lidar.range_max", self.range_max, 0.0, 1000.0, low_open=True)
        if self.range_max <= self.range_min:
            raise ValueError(f"lidar.range_max ({self.range_max}) must exceed lidar.range_min ({self.range_min})")
        check_number("lidar.rate", self.rate, 0.0, 1000.0, low_open=True)
        check_number("lidar.noise_std", self.noise_std, 0.0, 10.0)
        check_number("lidar.dropout", self.dropout, 0.0, 1.0)
        check_mount("lidar.mount", self.mount, 3)
        check_bool("lidar.rotating", self.rotating)
        check_int("lidar.sweep_slices", self.sweep_slices, 1, 100_000)
        check_number("lidar.height", self.height, 0.0, 10.0)
        check_choice("lidar.model", self.model, LIDAR_MODELS)
        if not isinstance(self.faults, LidarFaults):
            raise TypeError(f"lidar.faults must be a LidarFaults or a mapping of its fields, got {self.faults!r}")
        if not isinstance(self.surfaces, SceneSurfaces):
            raise TypeError(f"lidar.surfaces must be a SceneSurfaces or a mapping of its fields, got {self.surfaces!r}")

    @property
    def full_circle(self) -> bool:
        return math.isclose(self.fov, 2 * math.pi)

    @property
    def angle_increment(self) -> float:
        return self.fov / self.n_beams if self.full_circle else self.fov / (self.n_beams - 1)

    @property
    def angles(self) -> np.ndarray:
        """Beam angles in the sensor frame (rad)."""
        return self.angle_min + self.angle_increment * np.arange(self.n_beams)

    @property
    def time_increment(self) -> float:
        """Time (s) between two beams: ``angle_increment`` at one turn per ``1 / rate`` s; 0 unless ``rotating``."""
        return self.angle_increment / (2 * math.pi * self.rate) if self.rotating else 0.0

    @property
    def sweep_time(self) -> float:
        """Time (s) from a scan's first beam to its last: how much later than its stamp a scan is complete."""
        return self.time_increment * (self.n_beams - 1)

    @property
    def slices(self) -> tuple[tuple[int, int], ...]:
        """The beams [first, end) cast together: all of them, or ``sweep_slices`` runs when ``rotating``."""
        if not self.rotating:
            return ((0, self.n_beams),)
        edges = np.linspace(0, self.n_beams, min(self.sweep_slices, self.n_beams) + 1).round().astype(int).tolist()
        return tuple(zip(edges[:-1], edges[1:]))


@dataclass(frozen=True, eq=False)
class Scan(ArrayRecord):
    """One scan: ``ranges`` (m, +inf for no return) at ``angle_min + i * angle_increment`` in the sensor frame."""

    stamp: float
    ranges: np.ndarray
    angle_min: float
    angle_increment: float
    range_min: float
    range_max: float
    pose: Pose
    """Sensor pose in the map at ``stamp`` (truth)."""
    time_increment: float = 0.0
    """Time (s) from one beam to the next; beam ``i`` was taken at ``stamp + i * time_increment``."""


class Lidar:
    """Produces :class:`Scan` s of the world by vectorised ray casting: at one instant, or swept slice by slice."""

    def __init__(self, config: LidarConfig, static_map: StaticMap) -> None:
        self.config = config
        angles = config.angles
        self.caster = RayCaster(static_map, angles, config.range_max)
        self.slices = config.slices
        self._slice_casters = (
            [RayCaster(static_map, angles[a:b], config.range_max) for a, b in self.slices]
            if config.rotating else [self.caster]
        )
        self._angle_increment = config.angle_increment
        self._no_noise, self._no_dropouts = np.zeros(0), np.zeros(0, dtype=bool)
        self.realistic = config.model == "realistic"
        self._reflectivity, self._glossiness = config.surfaces.table()
        # Beams next to each other across the scan's ends, for surface directions: only in a full circle.
        self._wraps = config.full_circle

    def scan(self, stamp: float, pose: Pose, shapes: DynamicShapes, rng: np.random.Generator) -> Scan:
        """A scan with every beam taken at ``stamp`` from the sensor pose ``pose`` (map frame)."""
        cut = shapes.cut_at(self.config.height)
        if not self.realistic:
            static, dynamic, _ = self.caster.cast(pose, cut)
            return self._finished(stamp, pose, static, dynamic, rng, 0.0)
        static, dynamic, incidence, kind = self._cast_surfaces(self.caster, pose, cut, self._wraps)
        return self._finished(stamp, pose, static, dynamic, rng, 0.0, incidence, kind)

    def slice_times(self, stamp: float) -> list[float]:
        """When each slice of a sweep starting at ``stamp`` is cast: at its middle beam's time."""
        dt = self.config.time_increment
        return [stamp + 0.5 * (a + b - 1) * dt for a, b in self.slices]

    def sweep(self, stamp: float, pose: Pose) -> Sweep:
        """A sweep starting at ``stamp`` from the sensor pose ``pose``, to be cast slice by slice."""
        n = self.config.n_beams
        surfaces = (np.empty(n), np.empty(n, dtype=np.intp)) if self.realistic else (None, None)
        return Sweep(stamp, pose, self.slice_times(stamp), np.empty(n), np.empty(n), *surfaces)

    def cast_slice(self, sweep: Sweep, pose: Pose, shapes: DynamicShapes) -> None:
        """Cast the next slice of ``sweep`` from the sensor pose ``pose`` among ``shapes``, both at its time."""
        k = sweep.cast
        a, b = self.slices[k]
        cut = shapes.cut_at(self.config.height)
        if sweep.incidence is None or sweep.kind is None:
            static, dynamic, _ = self._slice_casters[k].cast(pose, cut)
        else:
            wraps = self._wraps and len(self.slices) == 1
            static, dynamic, incidence, kind = self._cast_surfaces(self._slice_casters[k], pose, cut, wraps)
            sweep.incidence[a:b], sweep.kind[a:b] = incidence, kind
        sweep.static[a:b], sweep.dynamic[a:b] = static, dynamic
        sweep.cast = k + 1

    def cast_due(
        self, sweep: Sweep, until: float, pose_at: Callable[[float], Pose], shapes_at: Callable[[float], DynamicShapes]
    ) -> bool:
        """Cast the slices of ``sweep`` due by ``until``, each from ``pose_at(t)`` among ``shapes_at(t)`` at its
        time ``t``; whether the sweep is complete."""
        while sweep.next_time <= until + 1e-9:
            t = sweep.next_time
            self.cast_slice(sweep, pose_at(t), shapes_at(t))
        return sweep.complete

    def finish(self, sweep: Sweep, rng: np.random.Generator) -> Scan:
        """The scan of a sweep whose slices are all cast (stamp and pose: its first beam's)."""
        if not sweep.complete:
            raise RuntimeError(f"the sweep has {len(sweep.times) - sweep.cast} slices left to cast")
        return self._finished(
            sweep.stamp, sweep.pose, sweep.static, sweep.dynamic, rng, self.config.time_increment,
            sweep.incidence, sweep.kind,
        )

    def _cast_surfaces(
        self, caster: RayCaster, pose: Pose, shapes: DynamicShapes, wraps: bool
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Static and moving ranges, and per beam the incidence angle (rad) on what it hit and what that is
        (``WALL``, ``OBSTACLE`` or ``PERSON``)."""
        n_circles = shapes.circle_radii.shape[0]
        indexed = DynamicShapes(
            shapes.circle_centres, shapes.circle_radii, np.arange(n_circles, dtype=np.intp),
            shapes.box_centres, shapes.box_headings, shapes.box_half_sizes,
            -2 - np.arange(shapes.box_ids.shape[0], dtype=np.intp),
        )
        static, dynamic, hit = caster.cast(pose, indexed, with_ids=True)
        assert hit is not None
        surfaces = hit_surfaces_loop if COMPILED else hit_surfaces_arrays
        cosine, kind = surfaces(
            float(pose[0]), float(pose[1]), caster.directions(pose[2]), static, dynamic, hit, shapes.circle_centres,
            shapes.circle_radii, shapes.circle_persons(), wraps,
        )
        return static, dynamic, np.arccos(cosine), kind

    def _finished(
        self, stamp: float, pose: Pose, static: np.ndarray, dynamic: np.ndarray, rng: np.random.Generator,
        time_increment: float, incidence: np.ndarray | None = None, kind: np.ndarray | None = None,
    ) -> Scan:
        c = self.config
        # The draws of rng.normal(0, noise_std, n), then of the dropouts, in this order.
        noise = rng.standard_normal(c.n_beams) if c.noise_std > 0 else self._no_noise
        dropped = rng.random(c.n_beams) < c.dropout if c.dropout > 0 else self._no_dropouts
        if incidence is None or kind is None:
            finish = finish_ranges_loop if COMPILED else finish_ranges_arrays
            ranges = finish(static, dynamic, noise, c.noise_std, dropped, c.range_min, c.range_max)
        else:
            exact = finish_ranges_arrays(static, dynamic, noise, c.noise_std, dropped, -math.inf, math.inf)
            ranges = apply_faults(
                exact, incidence, self._reflectivity[kind], self._glossiness[kind], c.faults, rng,
                c.range_min, c.range_max,
            )
        return Scan(stamp, ranges, c.angle_min, self._angle_increment, c.range_min, c.range_max, pose, time_increment)


def hit_surfaces_arrays(
    ox: float, oy: float, directions: np.ndarray, static: np.ndarray, dynamic: np.ndarray, hit: np.ndarray,
    circle_centres: np.ndarray, circle_radii: np.ndarray, circle_persons: np.ndarray, wraps: bool,
) -> tuple[np.ndarray, np.ndarray]:
    """Per beam, the cosine of the incidence angle on the surface hit and its kind (``WALL``, ``OBSTACLE``,
    ``PERSON``), with whole-array operations.

    The sensor sits at (``ox``, ``oy``); ``directions`` (2, n) are the beams
    in the map; ``hit``: the index of the circle hit (>= 0), of a box (<= -2),
    or -1; ``circle_persons``: per circle, whether it is a person's (empty:
    none is). On a circle the incidence is exact, from its normal at the hit
    point; on walls and box faces it comes from the direction to the nearer
    of the two neighbouring hit points (exact on a straight surface;
    ``wraps``: the first and last beams are neighbours). A beam hitting
    nothing, or alone on its surface, gets cosine 1.
    """
    moving = dynamic < static
    r = np.where(moving, dynamic, static)
    kind = np.where(moving, OBSTACLE, WALL)
    on_circle = moving & (hit >= 0)
    circle = np.where(on_circle, hit, 0)
    if circle_persons.shape[0]:
        kind = np.where(on_circle & circle_persons[circle], PERSON, kind)
    reach = np.where(np.isfinite(r), r, np.nan)
    px, py = ox + directions[0] * reach, oy + directions[1] * reach
    cosine = _across_surface(px, py, directions, wraps)
    if on_circle.any():
        beams = np.flatnonzero(on_circle)
        ids = hit[beams]
        nx = (px[beams] - circle_centres[ids, 0]) / circle_radii[ids]
        ny = (py[beams] - circle_centres[ids, 1]) / circle_radii[ids]
        cosine[beams] = np.clip(-(nx * directions[0, beams] + ny * directions[1, beams]), 0.0, 1.0)
    return cosine, kind


def _across_surface(px: np.ndarray, py: np.ndarray, directions: np.ndarray, wraps: bool) -> np.ndarray:
    """|cos(incidence)| per beam: the beam's component across the segment to its nearer neighbouring hit point."""
    none = np.full(1, np.nan)
    bx = np.concatenate((px[-1:] if wraps else none, px[:-1])) - px
    by = np.concatenate((py[-1:] if wraps else none, py[:-1])) - py
    ax = np.concatenate((px[1:], px[:1] if wraps else none)) - px
    ay = np.concatenate((py[1:], py[:1] if wraps else none)) - py
    d_before, d_after = np.sqrt(bx * bx + by * by), np.sqrt(ax * ax + ay * ay)
    use_after = (d_after < d_before) | np.isnan(d_before)  # NaN: no hit point on that side
    tx, ty = np.where(use_after, ax, bx), np.where(use_after, ay, by)
    length = np.where(use_after, d_after, d_before)
    with np.errstate(invalid="ignore", divide="ignore"):
        cosine = np.abs(tx * directions[1] - ty * directions[0]) / length
    return np.where(np.isfinite(cosine), np.minimum(cosine, 1.0), 1.0)


@njit
def hit_surfaces_loop(
    ox: float, oy: float, directions: np.ndarray, static: np.ndarray, dynamic: np.ndarray, hit: np.ndarray,
    circle_centres: np.ndarray, circle_radii: np.ndarray, circle_persons: np.ndarray, wraps: bool,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`hit_surfaces_arrays` as loops over the beams (what numba compiles)."""
    n = static.shape[0]
    px, py = np.empty(n), np.empty(n)
    for i in range(n):
        r = dynamic[i] if dynamic[i] < static[i] else static[i]
        reach = r if np.isfinite(r) else np.nan
        px[i], py[i] = ox + directions[0, i] * reach, oy + directions[1, i] * reach
    cosine, kind = np.empty(n), np.empty(n, dtype=np.intp)
    for i in range(n):
        ex, ey = directions[0, i], directions[1, i]
        moving = dynamic[i] < static[i]
        kind[i] = OBSTACLE if moving else WALL
        if moving and hit[i] >= 0:
            k = hit[i]
            if circle_persons.shape[0] > 0 and circle_persons[k]:
                kind[i] = PERSON
            nx = (px[i] - circle_centres[k, 0]) / circle_radii[k]
            ny = (py[i] - circle_centres[k, 1]) / circle_radii[k]
            cosine[i] = min(max(-(nx * ex + ny * ey), 0.0), 1.0)
            continue
        before = i - 1 if i > 0 else (n - 1 if wraps else -1)
        after = i + 1 if i < n - 1 else (0 if wraps else -1)
        bx = px[before] - px[i] if before >= 0 else np.nan
        by = py[before] - py[i] if before >= 0 else np.nan
        ax = px[after] - px[i] if after >= 0 else np.nan
        ay = py[after] - py[i] if after >= 0 else np.nan
        d_before, d_after = math.sqrt(bx * bx + by * by), math.sqrt(ax * ax + ay * ay)
        if d_after < d_before or np.isnan(d_before):
            tx, ty, length = ax, ay, d_after
        else:
            tx, ty, length = bx, by, d_before
        c = abs(tx * ey - ty * ex) / length if length > 0.0 else np.nan
        cosine[i] = min(c, 1.0) if np.isfinite(c) else 1.0
    return cosine, kind


@dataclass(eq=False)
class Sweep:
    """A rotating lidar's scan in progress: its stamp and sensor pose, the slices' times and the ranges cast so far."""

    stamp: float
    pose: Pose
    times: list[float]
    static: np.ndarray
    dynamic: np.ndarray
    incidence: np.ndarray | None = None
    """Realistic model: per beam, the incidence angle on what it hit (rad)."""
    kind: np.ndarray | None = None
    """Realistic model: per beam, what it hit (``WALL``, ``OBSTACLE``, ``PERSON``)."""
    cast: int = 0
    """Slices cast so far (in order)."""

    @property
    def next_time(self) -> float:
        """The time of the next slice to cast (+inf when all are)."""
        return self.times[self.cast] if self.cast < len(self.times) else math.inf

    @property
    def complete(self) -> bool:
        return self.cast == len(self.times)


def finish_ranges_arrays(
    static: np.ndarray, dynamic: np.ndarray, noise: np.ndarray, noise_std: float, dropped: np.ndarray,
    range_min: float, range_max: float,
) -> np.ndarray:
    """The nearer of the ``static`` and ``dynamic`` ranges (overwriting ``static``), noisy, dropped, limited.

    ``noise``: standard normal draws (empty: none), scaled by ``noise_std``;
    ``dropped``: booleans, beams returning nothing (empty: none); ranges outside
    [``range_min``, ``range_max``] become +inf.
    """
    ranges = np.minimum(static, dynamic, out=static)
    if noise.shape[0]:
        ranges += noise_std * noise
    if dropped.shape[0]:
        ranges[dropped] = np.inf
    ranges[(ranges < range_min) | (ranges > range_max)] = np.inf
    return ranges


@njit
def finish_ranges_loop(
    static: np.ndarray, dynamic: np.ndarray, noise: np.ndarray, noise_std: float, dropped: np.ndarray,
    range_min: float, range_max: float,
) -> np.ndarray:
    """:func:`finish_ranges_arrays` as one loop over the beams (what numba compiles)."""
    for i in range(static.shape[0]):
        r = static[i] if static[i] <= dynamic[i] or np.isnan(static[i]) else dynamic[i]  # np.minimum's choice
        if noise.shape[0] > 0:
            r = r + noise_std * noise[i]
        if (dropped.shape[0] > 0 and dropped[i]) or r < range_min or r > range_max:
            r = np.inf
        static[i] = r
    return static


__all__ = [
    "LIDAR_MODELS", "Lidar", "LidarConfig", "LidarModel", "OBSTACLE", "PERSON", "Scan", "Sweep", "WALL",
    "finish_ranges_arrays", "finish_ranges_loop", "hit_surfaces_arrays", "hit_surfaces_loop",
]
