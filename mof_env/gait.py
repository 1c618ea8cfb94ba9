"""Where a walking person's feet are: a two-legged gait driven by the body's motion, for many people at once.

A person's body (the point between the hips) moves as its behaviour says;
its legs follow. Each leg alternates stance, its foot planted where it
touched down, and swing, the foot carried to the next touchdown point. The
legs are half a gait cycle apart. Cadence and step length follow the walking
speed through the *walk ratio* (step length over cadence), which stays
nearly constant across speeds for adults (Sekiya and Nagasaki 1998: about
0.0065 m per step/min): cadence ``C = sqrt(60 v / W)`` steps per minute and
step length ``W C``, so 1.0 m/s gives 96 steps/min of 0.62 m and 1.5 m/s
118 steps/min of 0.76 m.

A foot touches down half a stance ahead of the body's position at
touchdown (predicted along its velocity) and beside its path by half the
hip width, so the body passes over it at mid-stance. Below ``stop_speed``
the gait finishes the step under way, the last foot landing beside the
other, and the person stands; a standing person whose feet are more than
``restep_distance`` from where its body now puts them (after turning on the
spot, or being pushed) steps them back under it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from detector.compile import njit
from detector.validation import check_number

SIDES = np.array([1.0, -1.0])
"""Leg 0 is the left (+y of the body's heading), leg 1 the right."""


@dataclass(frozen=True)
class GaitConfig:
    """A person's legs and how they step; lengths in metres, speeds in m/s."""

    leg_radius: float = 0.06
    """Radius of a leg where a lidar at shin height cuts it."""
    hip_width: float = 0.2
    """Distance between the two feet's paths (centre to centre)."""
    walk_ratio: float = 0.0065
    """Step length over cadence (m per step/min)."""
    stance_fraction: float = 0.6
    """Share of a gait cycle each foot is planted (both are planted in the remaining double support)."""
    stop_speed: float = 0.1
    """Below this body speed the person stops stepping (after the step under way)."""
    restep_distance: float = 0.15
    """A standing person steps a foot that is this far from where the body puts it."""
    restep_speed: float = 0.5
    """The walking speed whose cadence those corrective steps take."""

    def __post_init__(self) -> None:
        check_number("gait.leg_radius", self.leg_radius, 0.0, 0.5, low_open=True)
        check_number("gait.hip_width", self.hip_width, 2 * self.leg_radius, 1.0)
        check_number("gait.walk_ratio", self.walk_ratio, 0.0, 0.1, low_open=True)
        check_number("gait.stance_fraction", self.stance_fraction, 0.5, 1.0, low_open=True)
        check_number("gait.stop_speed", self.stop_speed, 0.0, 1.0, low_open=True)
        check_number("gait.restep_distance", self.restep_distance, 0.0, 1.0, low_open=True)
        check_number("gait.restep_speed", self.restep_speed, self.stop_speed, 5.0, low_open=True)

    def cadence(self, speed: np.ndarray | float) -> np.ndarray:
        """Steps per minute at ``speed`` (m/s)."""
        return np.sqrt(60.0 * np.asarray(speed, dtype=float) / self.walk_ratio)

    def step_length(self, speed: np.ndarray | float) -> np.ndarray:
        """Metres per step at ``speed`` (m/s)."""
        return self.walk_ratio * self.cadence(speed)

    @property
    def swing_fraction(self) -> float:
        return 1.0 - self.stance_fraction


class Gait:
    """The feet of ``n`` people, moved by :meth:`update` as their bodies move.

    ``feet`` is (n, 2, 2): per person, the left and right foot's (x, y) in
    the world; ``planted`` is (n, 2), True where a foot is in stance.
    """

    def __init__(self, config: GaitConfig, positions: np.ndarray, headings: np.ndarray) -> None:
        positions = np.asarray(positions, dtype=float).reshape(-1, 2)
        headings = np.asarray(headings, dtype=float).reshape(-1)
        if headings.shape[0] != positions.shape[0]:
            raise ValueError(f"{positions.shape[0]} positions but {headings.shape[0]} headings")
        self.config = config
        self.feet = _beside(positions, headings, config.hip_width)
        self.planted = np.ones(self.feet.shape[:2], dtype=bool)
        # The left leg's gait phase (swing first, then stance); the right is half a cycle on.
        # Everyone starts standing, in the middle of a double support.
        self.phase = np.full(positions.shape[0], 0.5 * (config.swing_fraction + 0.5))
        self._lift = self.feet.copy()
        self._target = self.feet.copy()

    @property
    def n(self) -> int:
        return self.feet.shape[0]

    def update(self, dt: float, positions: np.ndarray, velocities: np.ndarray, headings: np.ndarray) -> np.ndarray:
        """Advance the gait by ``dt`` seconds to the bodies' new state (world frame); returns ``feet``."""
        c = self.config
        step_feet(
            dt, np.asarray(positions, dtype=float).reshape(self.n, 2),
            np.asarray(velocities, dtype=float).reshape(self.n, 2), np.asarray(headings, dtype=float).reshape(self.n),
            c.hip_width, c.walk_ratio, c.stance_fraction, c.stop_speed, c.restep_distance, c.restep_speed,
            self.feet, self.planted, self.phase, self._lift, self._target,
        )
        return self.feet


@njit
def step_feet(
    dt: float, positions: np.ndarray, velocities: np.ndarray, headings: np.ndarray, hip_width: float,
    walk_ratio: float, stance_fraction: float, stop_speed: float, restep_distance: float, restep_speed: float,
    feet: np.ndarray, planted: np.ndarray, phase: np.ndarray, lift: np.ndarray, target: np.ndarray,
) -> None:
    """One step of ``dt`` s of everyone's gait, person by person: ``feet``, ``planted``, ``phase`` (the left leg's)
    and each leg's lift-off and touchdown points (``lift``, ``target``) updated in place."""
    swing = 1.0 - stance_fraction
    under = np.empty((2, 2))
    for i in range(positions.shape[0]):
        vx, vy = velocities[i, 0], velocities[i, 1]
        speed = math.sqrt(vx * vx + vy * vy)
        walking = speed >= stop_speed
        left_x, left_y = -math.sin(headings[i]), math.cos(headings[i])
        astray = False
        for leg in range(2):
            offset = 0.5 * hip_width * (1.0 if leg == 0 else -1.0)
            under[leg, 0] = positions[i, 0] + offset * left_x
            under[leg, 1] = positions[i, 1] + offset * left_y
            dx, dy = feet[i, leg, 0] - under[leg, 0], feet[i, leg, 1] - under[leg, 1]
            astray = astray or math.sqrt(dx * dx + dy * dy) > restep_distance
        stepping = walking or astray or not (planted[i, 0] and planted[i, 1])
        if not stepping:
            continue
        # Two steps a stride; corrective steps of a standing person at the cadence of restep_speed.
        stride_rate = math.sqrt(60.0 * (speed if walking else restep_speed) / walk_ratio) / 120.0
        phase[i] = (phase[i] + dt * stride_rate) % 1.0
        # A foot lands half a stance ahead of where the body will be at touchdown; standing, under the body.
        ahead_x = vx / stride_rate if walking else 0.0
        ahead_y = vy / stride_rate if walking else 0.0
        for leg in range(2):
            progress = ((phase[i] + 0.5 * leg) % 1.0) / swing  # in [0, 1) while swinging
            if progress < 1.0:
                if planted[i, leg]:
                    lift[i, leg, 0], lift[i, leg, 1] = feet[i, leg, 0], feet[i, leg, 1]
                # Touchdown comes after the rest of the swing; the body then has half a stance to reach the foot.
                lead = (1.0 - progress) * swing + 0.5 * stance_fraction
                target[i, leg, 0] = under[leg, 0] + lead * ahead_x
                target[i, leg, 1] = under[leg, 1] + lead * ahead_y
                ease = 0.5 - 0.5 * math.cos(math.pi * progress)
                for k in range(2):
                    feet[i, leg, k] = lift[i, leg, k] + ease * (target[i, leg, k] - lift[i, leg, k])
                planted[i, leg] = False
            else:
                if not planted[i, leg]:  # touchdown
                    feet[i, leg, 0], feet[i, leg, 1] = target[i, leg, 0], target[i, leg, 1]
                planted[i, leg] = True


def _beside(positions: np.ndarray, headings: np.ndarray, hip_width: float) -> np.ndarray:
    """(n, 2, 2): the points half a hip width to the left and to the right of each body position."""
    left = np.stack((-np.sin(headings), np.cos(headings)), axis=1)
    return positions[:, None, :] + 0.5 * hip_width * SIDES[None, :, None] * left[:, None, :]


__all__ = ["Gait", "GaitConfig", "SIDES", "step_feet"]
