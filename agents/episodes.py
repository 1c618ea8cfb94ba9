"""Running one episode of a policy and measuring it against the true obstacle states.

Besides the outcome, every episode gets a failure class (why it failed) and
the social measures crowd-navigation benchmarks compare (CrowdNav,
SocNavBench, Arena-Rosnav): discomfort, personal-space intrusions, path
irregularity and jerk.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any, Mapping, Sequence

import gymnasium as gym
import numpy as np

from agents.envs import check_full_info
from agents.policies.interface import Policy, check_continuous, robot_state
from agents.scene import scene_of
from mof_env import Collision, RobotConfig
from mof_env.scenarios import Layout
from mof_env.social import SocialCrowdSpec

DISCOMFORT_DISTANCE = 0.2
"""Edge-to-edge gap (m) to a moving obstacle below which a step counts as discomfort (CrowdNav's 0.2 m)."""
PERSONAL_SPACE = 0.5
"""Edge-to-edge gap (m) to a moving obstacle below which the robot intrudes on its personal space.

Hall's personal distance begins about 0.45 m from a person; navmet and
SocNavBench count intrusions into such uniform circles. Here the gap runs
from the robot's edge to the obstacle's bounding circle.
"""
HIT_SPEED = 0.05
"""Linear speed (m/s) of the robot above which a collision counts as the robot's own (``hit_moving``)."""
STUCK_WINDOW = 5.0
"""Final stretch (s) of a timed-out episode that decides between ``stuck`` and ``timeout``."""
STUCK_DISTANCE = 0.3
"""A timed-out robot that stayed within this distance (m) of its final position over :data:`STUCK_WINDOW` is stuck."""
PATH_POINT_SPACING = 0.05
"""Path irregularity reads the path at points at least this far apart (m), so contact jitter and turning on the
spot add no heading changes of their own."""

FAILURE_CLASSES = ("success", "hit_moving", "hit_still", "wall", "stuck", "timeout")
"""Why an episode ended: reached the goal; hit a moving obstacle while moving faster than :data:`HIT_SPEED`; was hit
by one while slower (stopped); touched a wall or static polygon; timed out without getting :data:`STUCK_DISTANCE`
away from its final position in the last :data:`STUCK_WINDOW` s; timed out otherwise."""


@dataclass(frozen=True)
class EpisodeRecord:
    """One episode's outcome and measures; gaps are edge to edge to moving obstacles (bounding circles)."""

    seed: int
    outcome: str
    """``success``, ``collision`` or ``timeout``."""
    steps: int
    time: float
    """Episode duration (s)."""
    path_length: float
    """Distance the robot travelled (m)."""
    min_clearance: float
    """Smallest gap to a moving obstacle over the episode (m; inf without obstacles)."""
    discomfort_steps: int
    """Steps ending closer than :data:`DISCOMFORT_DISTANCE` to a moving obstacle."""
    reward: float
    failure_class: str
    """One of :data:`FAILURE_CLASSES`."""
    contact_speed_m_per_s: float
    """The robot's linear speed when it touched something (nan without a collision)."""
    obstacle_reacts: bool
    """Whether the moving obstacle the robot touched steers around the robot: only crowd members that are not blind
    to it do (scripted obstacles follow legs fixed at reset; CrowdNav's humans are blind by default)."""
    personal_space_steps: int
    """Steps ending with a moving obstacle closer than :data:`PERSONAL_SPACE`."""
    personal_space_entries: int
    """Times a moving obstacle came closer than :data:`PERSONAL_SPACE` from farther at the step before."""
    path_irregularity_rad_per_m: float
    """:func:`path_irregularity` of the robot's path (nan if it never got :data:`PATH_POINT_SPACING` from its start)."""
    jerk_m_per_s3: float
    """:func:`mean_jerk` of the robot's velocity at the control rate (nan for fewer than three samples)."""
    collided_with: str = ""
    """``wall`` or ``obstacle`` (a moving one) for a collision, else empty."""

    @property
    def discomfort_frequency(self) -> float:
        """Share of the episode's steps spent in discomfort."""
        return self.discomfort_steps / self.steps

    @property
    def personal_space_share(self) -> float:
        """Share of the episode's steps (and so of its time) with a moving obstacle inside its personal space."""
        return self.personal_space_steps / self.steps

    def to_dict(self) -> dict[str, Any]:
        return asdict(self) | {"discomfort_frequency": self.discomfort_frequency,
                               "personal_space_share": self.personal_space_share}


def obstacle_gaps(info: Mapping[str, Any], robot_radius: float) -> np.ndarray:
    """Edge-to-edge gaps (m) from the robot to every moving obstacle's bounding circle, shape (N,)."""
    truth = info["truth"]
    x, y = info["robot_pose"][0], info["robot_pose"][1]
    return np.hypot(truth.positions[:, 0] - x, truth.positions[:, 1] - y) - truth.radii - robot_radius


def obstacle_gap(info: Mapping[str, Any], robot_radius: float) -> float:
    """Edge-to-edge gap (m) from the robot to the nearest moving obstacle's bounding circle (inf when none)."""
    gaps = obstacle_gaps(info, robot_radius)
    return float(gaps.min()) if gaps.size else math.inf


def reacts_to_robot(layout: Layout, index: int) -> bool:
    """Whether moving obstacle ``index`` of ``layout`` steers around the robot.

    Obstacles are numbered as in ``info["truth"]``: the scripted ones first
    (blind: their legs are fixed at reset), then the crowd, whose members
    see the robot unless the crowd is ``blind_to_robot``; in a
    :class:`mof_env.social.SocialCrowdSpec` only its attentive members do.
    """
    crowd = layout.crowd
    if crowd is None or index < len(layout.obstacles):
        return False
    if isinstance(crowd, SocialCrowdSpec):
        return crowd.reacts(index - len(layout.obstacles))
    return not crowd.blind_to_robot


def classify(outcome: str, collision: Collision | None, speed: float, stuck: bool) -> str:
    """The failure class (:data:`FAILURE_CLASSES`) of an episode that ended with ``outcome``.

    ``collision``: the contact that ended it; ``speed``: the robot's linear
    speed then (m/s); ``stuck``: whether a timeout was a stall (:func:`is_stuck`).
    """
    if outcome == "success":
        return "success"
    if outcome == "timeout":
        return "stuck" if stuck else "timeout"
    if collision is None:
        raise ValueError(f"a {outcome!r} episode needs the collision that ended it")
    if collision.kind == "wall":
        return "wall"
    return "hit_moving" if speed > HIT_SPEED else "hit_still"


def _track(name: str, values: Any, columns: int) -> np.ndarray:
    array = np.asarray(values, dtype=float)
    if array.ndim != 2 or array.shape[1] != columns or not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite rows of {columns} values, got shape {array.shape}")
    return array


def _times(times: Any, count: int) -> np.ndarray:
    t = np.asarray(times, dtype=float)
    if t.shape != (count,) or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise ValueError(f"times must be {count} finite, increasing values (one per sample), got shape {t.shape}")
    return t


def is_stuck(times: Sequence[float], positions: Any, window: float = STUCK_WINDOW,
             distance: float = STUCK_DISTANCE) -> bool:
    """Whether every position (m, (T, 2)) of the last ``window`` seconds lies within ``distance`` of the last one.

    Spinning on the spot or dithering in place is stuck; a robot still
    making its way, however slowly or crookedly, is not. A track shorter
    than ``window`` is read whole.
    """
    points = _track("positions", positions, 2)
    t = _times(times, len(points))
    recent = points[t >= t[-1] - window - 1e-9]
    return bool(np.hypot(*(recent - points[-1]).T).max() < distance)


def path_irregularity(positions: Any, goal: Sequence[float], initial_heading: float | None = None,
                      spacing: float = PATH_POINT_SPACING) -> float:
    """Turning (rad) beyond what the straight line to the goal needs, per metre of path (rad/m).

    Guzzi et al.'s path irregularity ("Human-friendly robot navigation in
    dynamic environments", ICRA 2013; SocNavBench's definition): the total
    rotation of the robot's direction of travel minus the least rotation
    that reaches the goal along the straight line, over the path length.
    The direction of travel is read between path points at least
    ``spacing`` (m) apart. A unicycle starts along ``initial_heading``
    (its yaw, rad) and must turn once toward the goal; a holonomic robot
    (``initial_heading`` None) needs no turn. nan when no point lies
    ``spacing`` or more from the start.
    """
    points = _track("positions", positions, 2)
    kept = [points[0]]
    for p in points[1:]:
        if math.dist(p, kept[-1]) >= spacing:
            kept.append(p)
    length = float(np.hypot(*np.diff(points, axis=0).T).sum())
    if len(kept) < 2:
        return math.nan
    steps = np.diff(np.array(kept), axis=0)
    headings = np.arctan2(steps[:, 1], steps[:, 0])
    needed = 0.0
    if initial_heading is not None:
        headings = np.concatenate(([initial_heading], headings))
        bearing = math.atan2(goal[1] - points[0, 1], goal[0] - points[0, 0])
        needed = abs(_wrap(bearing - initial_heading))
    turning = float(np.abs(_wrap(np.diff(headings))).sum())
    return max(turning - needed, 0.0) / length


def _wrap(angle: Any) -> Any:
    return (angle + math.pi) % (2 * math.pi) - math.pi


def mean_jerk(times: Sequence[float], velocities: Any) -> float:
    """Mean magnitude (m/s^3) of the jerk of ``velocities`` ((T, 2), m/s, ``map``) sampled at ``times`` (s).

    Accelerations are the velocity differences over each interval, jerks
    their differences over the spacing of the intervals' midpoints. nan for
    fewer than three samples.
    """
    v = _track("velocities", velocities, 2)
    t = _times(times, len(v))
    if len(v) < 3:
        return math.nan
    acceleration = np.diff(v, axis=0) / np.diff(t)[:, None]
    midpoints = (t[1:] + t[:-1]) / 2
    jerk = np.diff(acceleration, axis=0) / np.diff(midpoints)[:, None]
    return float(np.hypot(jerk[:, 0], jerk[:, 1]).mean())


@dataclass
class _Trace:
    """What the robot did over an episode, one entry per control step (the reset included)."""

    radius: float
    times: list[float] = field(default_factory=list)
    positions: list[tuple[float, float]] = field(default_factory=list)
    velocities: list[np.ndarray] = field(default_factory=list)
    path: float = 0.0
    clearance: float = math.inf
    discomfort: int = 0
    personal_steps: int = 0
    entries: int = 0
    inside: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))

    def add(self, info: Mapping[str, Any], robot: RobotConfig) -> None:
        """Record the robot and its gaps after a reset or a step; the step counts go by steps, not the reset."""
        (x, y, _), velocity = robot_state(info, robot)
        gaps = obstacle_gaps(info, self.radius)
        nearest = float(gaps.min()) if gaps.size else math.inf
        inside = gaps < PERSONAL_SPACE
        if self.positions:
            px, py = self.positions[-1]
            self.path += math.hypot(x - px, y - py)
            self.discomfort += nearest < DISCOMFORT_DISTANCE
            self.personal_steps += bool(inside.any())
            self.entries += int((inside & ~self.inside).sum())
        self.clearance = min(self.clearance, nearest)
        self.inside = inside
        self.times.append(float(info["time"]))
        self.positions.append((x, y))
        self.velocities.append(velocity)


def run_episode(env: gym.Env, policy: Policy, seed: int) -> EpisodeRecord:
    """Reset ``env`` with ``seed`` and run ``policy`` until the episode ends."""
    check_continuous(env.action_space)
    check_full_info(env, "an episode's record")
    observation, info = env.reset(seed=seed)
    policy.reset(scene_of(env))
    base = env.unwrapped
    robot = base.config.robot
    trace = _Trace(robot.radius)
    trace.add(info, robot)
    start_yaw = float(info["robot_pose"][2])
    steps, total = 0, 0.0
    while True:
        observation, reward, terminated, truncated, info = env.step(policy.predict(observation, info))
        steps += 1
        total += reward
        trace.add(info, robot)
        if terminated or truncated:
            break
    outcome = str(info["outcome"])
    collision = info["collisions"][0] if info["collisions"] else None
    speed = float(np.hypot(*trace.velocities[-1])) if collision else math.nan
    stuck = outcome == "timeout" and is_stuck(trace.times, trace.positions)
    reacts = collision is not None and collision.kind == "obstacle" and reacts_to_robot(base.layout, collision.index)
    heading = start_yaw if robot.kinematics == "unicycle" else None
    return EpisodeRecord(
        seed=int(seed), outcome=outcome, steps=steps, time=float(info["time"]), path_length=trace.path,
        min_clearance=trace.clearance, discomfort_steps=trace.discomfort, reward=total,
        failure_class=classify(outcome, collision, speed, stuck), contact_speed_m_per_s=speed,
        obstacle_reacts=reacts, personal_space_steps=trace.personal_steps,
        personal_space_entries=trace.entries,
        path_irregularity_rad_per_m=path_irregularity(trace.positions, info["goal"], heading),
        jerk_m_per_s3=mean_jerk(trace.times, trace.velocities),
        collided_with=collision.kind if collision else "",
    )


__all__ = ["DISCOMFORT_DISTANCE", "FAILURE_CLASSES", "HIT_SPEED", "PATH_POINT_SPACING", "PERSONAL_SPACE",
           "STUCK_DISTANCE", "STUCK_WINDOW", "EpisodeRecord", "classify", "is_stuck", "mean_jerk", "obstacle_gap",
           "obstacle_gaps", "path_irregularity", "reacts_to_robot", "run_episode"]
