"""A time-to-collision governor: keeps the field's command unless its short-term path meets an object or the map.

The field says where to go, not when: a robot that follows it at full
speed drives into the path of crossing traffic, and a unicycle that stops
to turn on the spot stands in a lane. The governor rolls the field's
command and a fixed set of alternatives forward for ``horizon`` seconds
(objects at constant velocity), and when the field's command meets an
object sooner it takes the alternative closest to it that stays clear for
the whole horizon, or, when none does, the one that meets something
latest. A unicycle's alternatives get out of the way as well as slow down:
backing off, turning in place, and stepping aside to wait (a command held
for a short while, then a stop).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from flowfield.static_map import FloatArray, StaticMap

_MAP_HORIZON = 1.0
"""The map is checked over this much of the horizon (s) only: the map stands still, and a held command that
meets it later is the field's to steer away from (it slows near walls), not a reason to stop."""
_WALL_GAP = 0.05
"""A path that brings the robot's edge this close (m) to the map meets it, unless the robot is that close already
(then only touching it, or coming closer by ``_APPROACH_SLACK``, does)."""
_APPROACH_SLACK = 0.05
"""An object already within reach counts as met only once it comes this much closer (m)."""


@dataclass(frozen=True)
class Obstacles:
    """What the governor avoids: objects ``(K, 2)`` positions and velocities, radii ``(K,)``; and the map."""

    positions: FloatArray
    velocities: FloatArray
    radii: FloatArray
    static_map: StaticMap
    robot_radius: float


class Candidates(NamedTuple):
    """Commands ``(C, 2)`` the governor can choose from, each held ``holds`` ``(C,)`` s and then a stop (inf: held)."""

    commands: FloatArray
    holds: FloatArray


class Paths(NamedTuple):
    """Positions of ``C`` rollouts at ``S`` times (m, ``map``): ``x`` and ``y``, ``(C, S)`` each."""

    x: FloatArray
    y: FloatArray


def sample_times(horizon: float, step: float) -> FloatArray:
    """Evenly spaced times ``dt, 2 dt, ...`` ending at ``horizon`` (s), ``dt`` as near ``step`` as fits."""
    count = max(1, round(horizon / step))
    return np.arange(1, count + 1) * (horizon / count)


def unicycle_paths(x: float, y: float, yaw: float, speed: float, commands: FloatArray, times: FloatArray,
                   acceleration: float, holds: FloatArray | None = None) -> Paths:
    """Rollouts of a unicycle at forward ``speed`` (m/s) holding each ``(v, w)`` of ``commands`` ``(C, 2)``.

    ``v`` is reached at ``acceleration`` (m/s^2), ``w`` at once; after
    ``holds`` ``(C,)`` s (default: never) the command becomes a stop: ``w``
    drops to 0 and ``v`` decelerates to 0. Positions at the evenly spaced
    ``times`` ``(S,)``, integrated over their steps.
    """
    dt = times[0]
    hold = np.full(len(commands), math.inf) if holds is None else holds
    end = np.minimum(hold, times[-1])[:, None]                               # (C, 1), finite
    target = commands[:, 0, None]
    held = np.minimum(np.maximum(target, speed - acceleration * times), speed + acceleration * times)
    at_end = np.minimum(np.maximum(target, speed - acceleration * end), speed + acceleration * end)
    after = np.maximum(times - end, 0.0)
    stopping = np.minimum(np.maximum(0.0, at_end - acceleration * after), at_end + acceleration * after)
    v = np.where(times <= end, held, stopping)
    turning = np.minimum(times - 0.5 * dt, hold[:, None])                    # mid-step time spent turning
    heading = yaw + commands[:, 1, None] * turning
    return Paths(x + np.cumsum(v * np.cos(heading), axis=1) * dt, y + np.cumsum(v * np.sin(heading), axis=1) * dt)


def holonomic_paths(x: float, y: float, velocity: FloatArray, commands: FloatArray, times: FloatArray,
                    acceleration: float) -> Paths:
    """Rollouts of a holonomic robot at ``velocity`` ``(2,)`` (m/s) holding each of ``commands`` ``(C, 2)``.

    The velocity moves straight towards the command at ``acceleration`` (m/s^2).
    """
    dx, dy = commands[:, 0] - velocity[0], commands[:, 1] - velocity[1]
    share = np.minimum(acceleration * times / np.maximum(np.hypot(dx, dy), 1e-12)[:, None], 1.0)   # (C, S)
    dt = times[0]
    return Paths(x + np.cumsum(velocity[0] + dx[:, None] * share, axis=1) * dt,
                 y + np.cumsum(velocity[1] + dy[:, None] * share, axis=1) * dt)


def first_contact(origin: FloatArray, paths: Paths, times: FloatArray, obstacles: Obstacles,
                  margin: float) -> FloatArray:
    """Time ``(C,)`` at which each path from ``origin`` first comes within ``margin`` of an object (inf: never);
    0 for a path that comes within ``_WALL_GAP`` of the map within ``_MAP_HORIZON``.

    An object already closer than that counts only when the path brings it
    closer still, so a robot touching one can still drive away. The map never
    makes way, a person may: a path into a wall is the governor's last resort.
    """
    soon = int(np.searchsorted(times, _MAP_HORIZON, side="right"))
    wall = obstacles.static_map.distance_at(paths.x[:, :soon], paths.y[:, :soon])
    wall_now = float(obstacles.static_map.distance_at(origin[:1], origin[1:])[0])
    reach = min(obstacles.robot_radius + _WALL_GAP, max(obstacles.robot_radius, wall_now - _APPROACH_SLACK))
    into_map = (wall < reach).any(axis=1)
    met = np.zeros(paths.x.shape, dtype=bool)
    if len(obstacles.positions):
        ox, oy = obstacles.positions[:, 0], obstacles.positions[:, 1]
        now = np.hypot(ox - origin[0], oy - origin[1])
        limit = np.minimum(obstacles.radii + obstacles.robot_radius + margin, now - _APPROACH_SLACK)   # (K,)
        fx = ox + obstacles.velocities[:, 0] * times[:, None]                     # (S, K)
        fy = oy + obstacles.velocities[:, 1] * times[:, None]
        dx, dy = paths.x[:, :, None] - fx, paths.y[:, :, None] - fy              # (C, S, K)
        met |= (dx * dx + dy * dy < limit * np.abs(limit)).any(axis=2)
    first = np.argmax(met, axis=1)
    return np.where(into_map, 0.0, np.where(met[np.arange(len(first)), first], times[first], math.inf))


def choose(candidates: FloatArray, contact: FloatArray, scale: FloatArray,
           previous: tuple[float, float] | None = None, reference: tuple[float, float] | None = None) -> int:
    """Index of the command to use: 0 (the field's) when clear, else the clear one nearest ``reference``
    (default: the field's; and, half as much, the ``previous`` step's choice), else the one that meets
    something latest.

    ``contact`` ``(C,)`` is each candidate's first contact time (inf: clear); ``scale`` ``(2,)``
    normalises the command components in the distances. Leaning towards the previous choice stops the
    robot flipping between alternatives equally far from the field's command.
    """
    clear = np.isinf(contact)
    if clear[0]:
        return 0
    target = candidates[0] if reference is None else np.asarray(reference, dtype=float)
    distance = (((candidates - target) / scale) ** 2).sum(axis=1)
    if previous is not None:
        distance = distance + 0.5 * (((candidates - np.asarray(previous)) / scale) ** 2).sum(axis=1)
    chosen = clear if clear.any() else contact == contact.max()
    return int(np.argmin(np.where(chosen, distance, math.inf)))


_SLOWER = np.array([0.75, 0.5, 0.25, 0.0])
"""The field's command is also tried at these fractions of its speed: slowing down keeps its direction."""


STEP_ASIDE_TIME = 1.0
"""A unicycle steps aside for this long (s) before it stops to wait beside the way."""


def unicycle_candidates(command: tuple[float, float], v_max: float, w_max: float,
                        v_reverse: float = 0.0) -> Candidates:
    """The field's ``(v, w)`` first, then it slowed down, a grid of forward speeds x turn rates (turning in place
    at speed 0), backing off at up to ``v_reverse`` (m/s; 0: never), and stepping aside then waiting."""
    v, w = command
    slower = np.stack([_SLOWER * max(v, 0.0), np.full(len(_SLOWER), w)], axis=1)
    grid = np.stack(np.meshgrid(np.linspace(0.0, v_max, 5), np.linspace(-w_max, w_max, 7)), axis=-1).reshape(-1, 2)
    aside = np.array([[0.5 * v_max, turn] for turn in (-w_max, -0.5 * w_max, 0.5 * w_max, w_max)])
    held = [np.array([command], dtype=float), slower, grid]
    stepping = [aside]
    if v_reverse > 0.0:
        held.append(np.array([[-speed, turn] for speed in (v_reverse, 0.5 * v_reverse)
                              for turn in (-0.5 * w_max, 0.0, 0.5 * w_max)]))
        stepping.append(np.array([[-v_reverse, -0.5 * w_max], [-v_reverse, 0.5 * w_max]]))
    commands = np.concatenate(held + stepping)
    holds = np.full(len(commands), math.inf)
    holds[len(commands) - sum(len(s) for s in stepping):] = STEP_ASIDE_TIME
    return Candidates(commands, holds)


def holonomic_candidates(command: tuple[float, float], v_max: float, headings: int = 16) -> Candidates:
    """The field's velocity first, then it slowed down (to standing still), then ``headings`` x 3 speeds, held."""
    angles = np.linspace(-math.pi, math.pi, headings, endpoint=False)
    speeds = v_max * np.array([1.0 / 3.0, 2.0 / 3.0, 1.0])
    ring = (speeds[:, None, None] * np.stack([np.cos(angles), np.sin(angles)], axis=-1)[None]).reshape(-1, 2)
    field = np.array([command], dtype=float)
    commands = np.concatenate([field, _SLOWER[:, None] * field, ring])
    return Candidates(commands, np.full(len(commands), math.inf))
