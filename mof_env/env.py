"""The Gymnasium environment: world, sensors and detector in the loop, observation, reward, rendering."""

from __future__ import annotations

import gc
import math
from dataclasses import dataclass, field, replace
from typing import Any, Iterator, Mapping

import gymnasium as gym
import numpy as np
from gymnasium.error import ResetNeeded

from mof_env.actions import ActionMapper
from mof_env.camera import DepthCamera
from mof_env.config import EnvConfig
from mof_env.crowd import CrowdSpec
from mof_env.crowdnav import CircleCrossing
from mof_env.geometry import Pose, compose, nearest_gaps
from mof_env.lidar import Lidar, Scan, Sweep
from mof_env.observations import ObservationBuilder
from mof_env.office import OfficePeople
from mof_env.obstacles import DynamicShapes, Obstacles
from mof_env.odometry import Odometry
from mof_env.paper_cases import PaperCase
from mof_env.perception import Detections, Perception
from mof_env.raycasting import RayCaster
from mof_env.rewards import reward_terms
from mof_env.robot import limit_command
from mof_env.scenarios import Crossing, Layout, Navigation, Office, Scenario, check_free
from detector.validation import check_int, from_mapping, merged
from mof_env.world import Collision, GroundTruth, World

SCENARIOS: dict[str, Scenario] = {
    "navigation": Navigation(),
    "crossing": Crossing(),
    "office": Office(),
    "paper_case": PaperCase(),
    "crowdnav_circle": CircleCrossing(),
    "office_people": OfficePeople(),
}


@dataclass
class _Sensor:
    """A sensor's schedule: stamps k / rate, k = 0, 1, ..."""

    rate: float
    count: int = 0

    @property
    def next_stamp(self) -> float:
        return self.count / self.rate


@dataclass
class _Episode:
    """Everything that lives for one episode."""

    layout: Layout
    world: World
    odometry: Odometry
    lidar: Lidar | None
    camera: DepthCamera | None
    perception: Perception | None
    schedules: dict[str, _Sensor]
    distance: float
    camera_rng: np.random.Generator | None = None
    """The camera's own generator (spawned from the episode's): its noise leaves the other draws as they are."""
    steps: int = 0
    done: bool = False
    outcome: str | None = None
    last_scan: Scan | None = None
    sweep: Sweep | None = None
    """A rotating lidar's scan in progress."""
    sweep_poses: tuple[Pose, Pose] | None = None
    """The robot's map and odom poses at the stamp of :attr:`sweep`."""
    collisions: list[Collision] = field(default_factory=list)
    path: list[tuple[float, float]] = field(default_factory=list)


@dataclass(frozen=True)
class _ScanRequest:
    """An instant lidar scan due: its stamp, the robot's map and odom poses then, the sensor's pose and the shapes."""

    stamp: float
    robot_map: Pose
    robot_odom: Pose
    sensor_pose: Pose
    shapes: DynamicShapes


@dataclass(frozen=True)
class _StepResult:
    """What a step ends with, before its ``info`` is built."""

    observation: Any
    reward: float
    terminated: bool
    truncated: bool
    reached: bool
    rewards: dict[str, float]
    detections: Detections
    truth: GroundTruth


def _due(schedule: _Sensor, t0: float, t1: float) -> Iterator[float]:
    """The stamps of ``schedule`` due in (t0, t1] (the first one also at t0), counting each as taken."""
    while schedule.next_stamp <= t1 + 1e-9 and (schedule.next_stamp > t0 + 1e-9 or schedule.count == 0):
        stamp = schedule.next_stamp
        schedule.count += 1
        yield stamp


class MovingObstaclesEnv(gym.Env):
    """A robot among moving obstacles, perceiving them through a simulated lidar/camera and the detector.

    Keyword arguments are the fields of :class:`mof_env.config.EnvConfig`
    (sub-configs as mappings); the scenario's own defaults apply first.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 30}

    def __init__(self, render_mode: str | None = None, **config: Any) -> None:
        name = config.get("scenario", "navigation")
        if name not in SCENARIOS:
            raise ValueError(f"unknown scenario {name!r}; valid scenarios: {sorted(SCENARIOS)}")
        self.scenario = SCENARIOS[name]
        self.config = EnvConfig.from_dict(merged(self.scenario.env_defaults, config))
        self.params = from_mapping(self.scenario.params_type, self.config.scenario_params)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": self.config.render_fps}
        c = self.config
        self.actions = ActionMapper(c.action, c.robot)
        self.action_space = self.actions.space
        velocity_bound = max(c.robot.max_speed, c.robot.max_reverse_speed, c.robot.max_angular_speed)
        n_beams = c.lidar.n_beams if c.lidar.enabled else None
        self.observer = ObservationBuilder(c.observation, velocity_bound, n_beams, c.lidar.range_max)
        self.observation_space = self.observer.space
        self._episode: _Episode | None = None
        self._renderer: Any = None
        self._resets = 0

    @property
    def layout(self) -> Layout:
        """The current episode's layout (read-only): ``static_map``, ``robot_pose`` (start), ``goal``, obstacles.

        A frozen :class:`mof_env.scenarios.Layout` in the ``map`` frame, drawn
        at :meth:`reset`; raises ``ResetNeeded`` before the first reset.
        """
        if self._episode is None:
            raise ResetNeeded("call reset() before reading the episode's layout")
        return self._episode.layout

    # ------------------------------------------------------------- pickling
    def __getstate__(self) -> dict[str, Any]:
        # pymunk spaces and ORCA simulators do not pickle: an unpickled env is rebuilt from its config
        # and must be reset before stepping.
        return {"config": self.config.to_dict(), "render_mode": self.render_mode, "spec": self.spec}

    def __setstate__(self, state: dict[str, Any]) -> None:
        config = state["config"]
        self.__init__(render_mode=state["render_mode"], **config)  # type: ignore[misc]
        self.spec = state["spec"]

    # ---------------------------------------------------------------- reset
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        """Start an episode; ``seed`` is None or an integer >= 0, ``options`` None or empty (the env takes none)."""
        check_int("seed", seed, 0, optional=True)
        if options is not None and not isinstance(options, Mapping):
            raise TypeError(f"reset() options must be None or a mapping, got {type(options).__name__}")
        if options:
            raise ValueError(
                f"reset() takes no options, got {options!r}; settings go to gym.make(id, ...) "
                "(scenario_params, lidar, robot, ...)"
            )
        super().reset(seed=None if seed is None else int(seed))
        self._resets += 1
        if self.config.collect_every and self._resets % self.config.collect_every == 0:
            self._episode = None  # the last episode's pymunk objects become garbage before the collection
            gc.collect()
        c, rng = self.config, self.np_random
        horizon = c.time_limit + 1.0
        layout = self.scenario.layout(self.params, rng, c.robot.radius, horizon)
        check_free("robot start", layout.robot_pose[:2], layout.static_map, c.robot.radius)
        obstacles = Obstacles(
            layout.obstacles, _crowd_spec(layout.crowd, c.control_dt), rng, horizon, layout.static_map, c.physics_dt,
            c.robot.radius,
        )
        world = World(layout.static_map, c.robot, layout.robot_pose, obstacles, c.physics_dt)
        _check_start_clear(world, c.robot.radius)
        lidar = Lidar(c.lidar, layout.static_map) if c.lidar.enabled else None
        camera = DepthCamera(c.camera, layout.static_map, obstacles.heights) if c.camera.enabled else None
        perception = None
        if c.detector.enabled and (lidar or camera):
            perception = Perception(c.detector, c.lidar if lidar else None, c.camera if camera else None)
        schedules = {}
        if lidar:
            schedules["lidar"] = _Sensor(c.lidar.rate)
        if camera:
            schedules["camera"] = _Sensor(c.camera.rate)
        distance = math.dist(layout.robot_pose[:2], layout.goal)
        self._episode = _Episode(
            layout, world, Odometry(c.odometry, layout.robot_pose, rng), lidar, camera, perception, schedules, distance,
            camera_rng=rng.spawn(1)[0] if camera else None,
        )
        self._episode.path.append(layout.robot_pose[:2])
        self._sense(0.0, 0.0)
        observation, detections, truth = self._observe()
        info = self._info(detections, truth, rewards={}, reached=False)
        if self.render_mode == "human":
            self.render()
        return observation, info

    # ----------------------------------------------------------------- step
    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        command = self._command(action)
        ep = self._episode
        assert ep is not None
        collisions: list[Collision] = []
        for _ in range(self.config.substeps):
            t0, new = self._advance(command)
            collisions += new
            self._sense(t0, ep.world.time)
            ep.path.append(ep.world.pose[:2])
            if collisions and self.config.terminate_on_collision:
                break
        result = self._conclude(collisions)
        info = self._info(result.detections, result.truth, result.rewards, result.reached, collisions)
        if self.render_mode == "human":
            self.render()
        return result.observation, result.reward, result.terminated, result.truncated, info

    # The phases of a step, which the vector env runs for all its worlds in turn: _command, then per physics
    # substep _advance, _lidar_requests, _take_scans and _sense_rest, then _conclude.
    def _command(self, action: Any) -> np.ndarray:
        """The robot's velocity command for ``action``; raises if the episode is not running or ``action`` is bad."""
        ep = self._episode
        if ep is None:
            raise ResetNeeded("call reset() before step()")
        if ep.done:
            raise ResetNeeded(f"the episode has ended ({ep.outcome}); call reset() before stepping again")
        command = self.actions.command(action)
        if ep.layout.robot_command is not None:
            command = np.array(ep.layout.robot_command, dtype=float)
        return limit_command(self.config.robot, command)

    def _advance(self, command: np.ndarray) -> tuple[float, list[Collision]]:
        """One physics step and the odometry's update: the time it started at, and the robot's new contacts."""
        ep = self._episode
        assert ep is not None
        world = ep.world
        t0 = world.time
        collisions = world.step(command)
        ep.odometry.update(world.pose_before, world.pose, self.np_random)
        return t0, collisions

    def _conclude(self, collisions: list[Collision]) -> _StepResult:
        """End the step: count it, observe, reward, and decide whether the episode ends."""
        ep = self._episode
        assert ep is not None
        c, world = self.config, ep.world
        ep.steps += 1
        ep.collisions.extend(collisions)
        observation, detections, truth = self._observe()
        distance = math.dist(world.pose[:2], ep.layout.goal)
        reached = distance <= c.goal_tolerance
        collided = bool(collisions)
        rewards = reward_terms(
            c.reward, reached=reached, collided=collided, progress=ep.distance - distance,
            clearance=self._clearance(truth), dt=c.control_dt,
        )
        ep.distance = distance
        terminated = reached or (collided and c.terminate_on_collision)
        truncated = not terminated and ep.steps >= c.max_steps
        if terminated or truncated:
            ep.done = True
            ep.outcome = "success" if reached else "collision" if terminated else "timeout"
        reward = float(sum(rewards.values()))
        return _StepResult(observation, reward, terminated, truncated, reached, rewards, detections, truth)

    # -------------------------------------------------------------- sensing
    def _sense(self, t0: float, t1: float) -> None:
        """Take every scan and cloud due in (t0, t1] (or at t0 = t1 = 0 on reset), each at its own stamp."""
        self._take_scans(self._lidar_requests(t0, t1))
        self._sense_rest(t0, t1)

    def _lidar_requests(self, t0: float, t1: float, *, cut: bool = False) -> list[_ScanRequest]:
        """The instant lidar scans due in (t0, t1] (or at t0 = t1 = 0 on reset), in time order; none for a
        rotating lidar's sweep (:meth:`_sense_rest` casts that).

        ``cut``: the requests hold the shapes already cut at the lidar's
        height, as it casts them (it leaves cut shapes as they are), so that
        :meth:`_cast_requests` casts just what the lidar will.
        """
        ep = self._episode
        assert ep is not None
        schedule = ep.schedules.get("lidar")
        if schedule is None or (self.config.lidar.rotating and t1 > t0):  # the scan at reset: one instant
            return []
        requests = []
        for stamp in _due(schedule, t0, t1):
            robot_map = ep.world.robot_pose_at(stamp)
            robot_odom = ep.odometry.pose_at(1.0 if t1 == t0 else (stamp - t0) / (t1 - t0))
            sensor = compose(robot_map, self.config.lidar.mount)
            shapes = ep.world.shapes_at(stamp)
            if cut:
                shapes = shapes.cut_at(self.config.lidar.height)
            requests.append(_ScanRequest(stamp, robot_map, robot_odom, sensor, shapes))
        return requests

    def _cast_requests(self, requests: list[_ScanRequest]) -> list[tuple[RayCaster, Pose, DynamicShapes]]:
        """What :func:`mof_env.raycasting.cast_batch` casts for ``requests`` (made with ``cut``): the lidar's
        casts; should the lidar cast anything else, its own cast runs instead."""
        ep = self._episode
        assert ep is not None
        if not requests:
            return []
        assert ep.lidar is not None
        return [(ep.lidar.caster, r.sensor_pose, r.shapes) for r in requests]

    def _take_scans(self, requests: list[_ScanRequest]) -> None:
        """Scan for each of ``requests`` in order, and give each scan to the detector."""
        ep = self._episode
        assert ep is not None
        for r in requests:
            assert ep.lidar is not None
            scan = ep.lidar.scan(r.stamp, r.sensor_pose, r.shapes, self.np_random)
            ep.last_scan = scan
            if ep.perception is not None:
                ep.perception.add_scan(scan, r.robot_map, r.robot_odom)

    def _sense_rest(self, t0: float, t1: float) -> None:
        """A rotating lidar's slices due in (t0, t1], then the camera's clouds due, each at its own stamp."""
        ep = self._episode
        assert ep is not None
        if "lidar" in ep.schedules and self.config.lidar.rotating and t1 > t0:
            self._sweep_lidar(t0, t1)
        schedule = ep.schedules.get("camera")
        if schedule is None:
            return
        assert ep.camera is not None
        for stamp in _due(schedule, t0, t1):
            robot_map = ep.world.robot_pose_at(stamp)
            robot_odom = ep.odometry.pose_at(1.0 if t1 == t0 else (stamp - t0) / (t1 - t0))
            pose = compose(robot_map, self.config.camera.mount_pose)
            cloud = ep.camera.capture(stamp, pose, ep.world.shapes_at(stamp), ep.camera_rng)
            if ep.perception is not None:
                ep.perception.add_cloud(cloud, robot_map, robot_odom)

    def _sweep_lidar(self, t0: float, t1: float) -> None:
        """Start the rotating lidar's sweeps due in (t0, t1] and cast their slices due by t1, in time order.

        Each slice is cast from the robot's pose and among the shapes at its
        own time; a finished sweep goes to the detector with the robot's poses
        at its stamp, its first beam's time.
        """
        ep = self._episode
        assert ep is not None and ep.lidar is not None
        world, schedule, mount = ep.world, ep.schedules["lidar"], self.config.lidar.mount
        while True:
            if ep.sweep is None:
                if schedule.next_stamp > t1 + 1e-9:
                    return
                stamp = schedule.next_stamp
                schedule.count += 1
                robot_map = world.robot_pose_at(stamp)
                ep.sweep = ep.lidar.sweep(stamp, compose(robot_map, mount))
                ep.sweep_poses = (robot_map, ep.odometry.pose_at((stamp - t0) / (t1 - t0)))
            if not ep.lidar.cast_due(ep.sweep, t1, lambda t: compose(world.robot_pose_at(t), mount), world.shapes_at):
                return
            ep.last_scan = ep.lidar.finish(ep.sweep, self.np_random)
            ep.sweep = None
            if ep.perception is not None:
                assert ep.sweep_poses is not None
                ep.perception.add_scan(ep.last_scan, *ep.sweep_poses)

    # ---------------------------------------------------------- observation
    def _observe(self) -> tuple[Any, Detections, GroundTruth]:
        ep = self._episode
        assert ep is not None
        world, c = ep.world, self.config
        pose = world.pose
        truth = world.truth()
        detections = ep.perception.detections(world.time) if ep.perception else Detections.empty(world.time)
        vx, vy, _ = world.robot_world_velocity
        robot_velocity = np.array([vx, vy])
        parts: dict[str, np.ndarray] = {}
        for part in c.observation.parts:
            if part == "detected":
                parts[part] = self.observer.objects(
                    detections.positions, detections.velocities, detections.confidence, pose, robot_velocity
                )
            elif part == "oracle":
                near = np.hypot(*(truth.positions - np.array(pose[:2])).T) <= c.lidar.range_max
                parts[part] = self.observer.objects(
                    truth.positions[near], truth.velocities[near], np.ones(int(near.sum())), pose, robot_velocity
                )
            else:
                assert ep.last_scan is not None
                parts[part] = self.observer.ranges(ep.last_scan.ranges)
        gx, gy = ep.layout.goal[0] - pose[0], ep.layout.goal[1] - pose[1]
        cos, sin = math.cos(pose[2]), math.sin(pose[2])
        goal = np.array([cos * gx + sin * gy, -sin * gx + cos * gy])
        observation = self.observer.build(parts, goal, world.robot_velocity)
        return observation, detections, truth

    def _clearance(self, truth: GroundTruth) -> float:
        """Edge-to-edge gap (m) from the robot to the nearest obstacle (bounding circle) or wall."""
        ep = self._episode
        assert ep is not None
        r = self.config.robot.radius
        wall, obstacle = nearest_gaps(ep.world.pose, ep.layout.static_map.segments, truth.positions, truth.radii)
        return min(wall - r, obstacle - r)

    def _info(
        self, detections: Detections, truth: GroundTruth, rewards: dict[str, float], reached: bool,
        collisions: list[Collision] | None = None,
    ) -> dict[str, Any]:
        ep = self._episode
        assert ep is not None
        world = ep.world
        info = {
            "time": world.time,
            "outcome": ep.outcome,
            "is_success": reached,
            "rewards": rewards,
            "collisions": tuple(collisions or ()),
            "distance_to_goal": ep.distance,
        }
        if self.config.info == "compact":
            return info
        return info | {
            "robot_pose": world.pose,
            "robot_pose_odom": ep.odometry.pose,
            "robot_velocity": world.robot_velocity.copy(),
            "goal": ep.layout.goal,
            "truth": truth,
            "detections": detections,
            "scan": ep.last_scan,
        }

    # ------------------------------------------------------------ rendering
    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human' to make")
            return None
        if self._episode is None:
            raise ResetNeeded("call reset() before render()")
        from mof_env.rendering import Renderer

        if self._renderer is None:
            self._renderer = Renderer(self.config.render_size, self.render_mode, self.config.render_fps)
        return self._renderer.draw(self._frame())

    def _frame(self) -> dict[str, Any]:
        ep = self._episode
        assert ep is not None
        world = ep.world
        positions, _, headings = world.obstacle_state()
        shapes = world.obstacles.shapes(positions, headings)
        detections = ep.perception.detections(world.time) if ep.perception else Detections.empty(world.time)
        return {
            "map": ep.layout.static_map, "shapes": shapes, "robot_pose": world.pose,
            "robot_radius": self.config.robot.radius, "goal": ep.layout.goal, "path": ep.path,
            "scan": ep.last_scan, "detections": detections,
        }

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def _crowd_spec(crowd: CrowdSpec | None, control_dt: float) -> CrowdSpec | None:
    """``crowd`` with ORCA deciding once per control step where it leaves the period to the env."""
    if crowd is None or crowd.orca_period is not None:
        return crowd
    return replace(crowd, orca_period=control_dt)


def _check_start_clear(world: World, robot_radius: float) -> None:
    truth = world.truth()
    if len(truth) == 0:
        return
    gaps = np.hypot(*(truth.positions - np.array(world.pose[:2])).T) - truth.radii - robot_radius
    if gaps.min() < 0:
        raise ValueError(f"the robot's start overlaps obstacle {int(gaps.argmin())} at t = 0; move the start or the obstacle")


__all__ = ["MovingObstaclesEnv", "SCENARIOS"]
