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
        config = self.config
        positions = np.asarray(positions, dtype=float).reshape(self.n, 2)
        velocities = np.asarray(velocities, dtype=float).reshape(self.n, 2)
        headings = np.asarray(headings, dtype=float).reshape(self.n)
        speed = np.hypot(velocities[:, 0], velocities[:, 1])
        walking = speed >= config.stop_speed
        under_body = _beside(positions, headings, config.hip_width)
        astray = np.hypot(*(self.feet - under_body).transpose(2, 0, 1)).max(axis=1) > config.restep_distance
        stepping = walking | astray | ~self.planted.all(axis=1)
        stride_rate = config.cadence(np.where(walking, speed, config.restep_speed)) / 120.0  # two steps a stride
        self.phase = np.where(stepping, (self.phase + dt * stride_rate) % 1.0, self.phase)
        # A foot lands half a stance ahead of where the body will be at touchdown; standing, under the body.
        ahead = np.where(walking, 1.0, 0.0)[:, None] * velocities / stride_rate[:, None]
        self._move_legs(stepping, under_body, ahead)
        return self.feet

    def _move_legs(self, stepping: np.ndarray, under_body: np.ndarray, ahead: np.ndarray) -> None:
        """Lift, carry or land both legs of everyone; ``ahead`` is each body's travel over one stride (m)."""
        swing = self.config.swing_fraction
        progress = ((self.phase[:, None] + _LEG_PHASES) % 1.0) / swing  # (n, 2), in [0, 1) while swinging
        in_swing = stepping[:, None] & (progress < 1.0)
        lifted = in_swing & self.planted
        self._lift[lifted] = self.feet[lifted]
        # Touchdown comes after the rest of the swing; the body then has half a stance to reach the foot.
        done = np.minimum(progress, 1.0)
        lead = (1.0 - done) * swing + 0.5 * self.config.stance_fraction
        self._target[in_swing] = (under_body + lead[:, :, None] * ahead[:, None, :])[in_swing]
        ease = (0.5 - 0.5 * np.cos(math.pi * done))[:, :, None]
        carried = self._lift + ease * (self._target - self._lift)
        self.feet[in_swing] = carried[in_swing]
        landed = ~in_swing & ~self.planted
        self.feet[landed] = self._target[landed]
        self.planted = ~in_swing


_LEG_PHASES = np.array([0.0, 0.5])
"""Each leg's gait phase ahead of the left leg's (a cycle = 1)."""


def _beside(positions: np.ndarray, headings: np.ndarray, hip_width: float) -> np.ndarray:
    """(n, 2, 2): the points half a hip width to the left and to the right of each body position."""
    left = np.stack((-np.sin(headings), np.cos(headings)), axis=1)
    return positions[:, None, :] + 0.5 * hip_width * SIDES[None, :, None] * left[:, None, :]


__all__ = ["Gait", "GaitConfig", "SIDES"]
