"""The paper's evaluation cases as simulated runs: scene with walls behind the object, sensors, truth per frame.

Each case comes from ``mof_env.paper_cases`` (the object's motion and the
robot's start). The room is built here, per case, so that walls stand about
1 m behind the object's path as seen from the sensors (the paper's scene had
walls close behind; shadows on them are part of what is scored). The robot
holds still, or drives forward at 0.5 m/s in ``moving_sensor``. The lidar
(360 beams, 11 Hz, 1 cm range noise) and the depth camera (87 degrees, 18 Hz)
sample the pymunk world at their own stamps, each with a random phase. With
``spinning``, the lidar sweeps its beams over each turn (``LidarConfig.rotating``)
and a scan comes once its last slice is cast, stamped at its first beam.

Every case runs in scenes (:data:`SCENES`): the paper's 0.7 m disc or a
person walking on two legs along the same path, seen by the clean lidar or
the realistic one (``LidarConfig.model``); the disc with the clean lidar
keeps the case's plain name, the others add ``+person`` and/or ``+realistic``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Iterator, Literal, Sequence

import numpy as np

from agents.bench.detector_scoring import SensorGeometry
from agents.catalogue import SCENE_NAMES, SCENES, LidarModel, Walker
from detector.pointcloud import CloudProjection

if TYPE_CHECKING:
    from mof_env.behaviours import Leg
    from mof_env.lidar import Sweep
    from mof_env.maps import StaticMap
    from mof_env.obstacles import ObstacleSpec
    from mof_env.paper_cases import PaperCaseParams

Pose2D = tuple[float, float, float]
Source = Literal["lidar", "camera"]
SOURCES: tuple[Source, ...] = ("lidar", "camera")
PHYSICS_DT = 0.02
LAYOUT_HORIZON = 60.0
"""Longer than any case (s)."""
TAIL = 1.0
"""Time simulated after the object's motion ends (s): a still object must not be reported."""
WALL_GAP = 1.0
"""Free space between the object's path (its surface) and the walls behind it (m)."""
ROOM_HALF_MIN = 2.5
"""Walls stand at least this far from the sensors' start (m)."""
CAMERA_HEIGHT_BAND = (0.1, 1.8)
"""Heights above the floor kept from the camera's cloud (m)."""
VIEW_RANGE = {"lidar": 7.5, "camera": 6.0}
"""The object counts as in view while its nearest surface is within this range (m) of the sensor."""
SPEEDS = (0.5, 1.0, 2.0)
CROSSING_DISTANCES = (1.0, 2.0, 3.0, 4.0)
DIAGONAL_ANGLES = (30.0, 60.0)
QUICK_CASES = ("crossing_1m_2.0", "crossing_2m_1.0", "toward_1.0", "stop_1.0")


@dataclass(frozen=True)
class Case:
    """One variant of a paper case: its name (e.g. ``crossing_1m_2.0``), family and parameters."""

    name: str
    family: str
    speed: float
    distance: float = 2.0
    angle: float = 30.0
    walker: Walker = "disc"
    lidar: LidarModel = "clean"

    def params(self) -> PaperCaseParams:
        """The case's parameters as ``mof_env`` defines them."""
        from mof_env.paper_cases import PaperCaseParams

        shape = "person" if self.walker == "person" else "circle"
        return PaperCaseParams(case=self.family, speed=self.speed, distance=self.distance, angle=self.angle, shape=shape)

    @property
    def scene(self) -> str:
        """The scene's name, as ``--scene`` takes it (``disc-clean``, ``person-realistic``, ...)."""
        return f"{self.walker}-{self.lidar}"

    def in_scene(self, walker: Walker, lidar: LidarModel) -> Case:
        """This case (in its plain disc and clean-lidar form) in another scene, named for it."""
        suffix = ("+person" if walker == "person" else "") + ("+realistic" if lidar == "realistic" else "")
        return replace(self, name=self.name + suffix, walker=walker, lidar=lidar)


def all_cases() -> list[Case]:
    """Every case of the paper's evaluation, each at 0.5, 1 and 2 m/s (the moving sensors: 1 m/s)."""
    cases: list[Case] = []
    for family in ("toward", "away", "meeting", "overtaking"):
        cases += [Case(f"{family}_{v}", family, v) for v in SPEEDS]
    cases += [Case(f"crossing_{d:g}m_{v}", "crossing", v, distance=d) for d in CROSSING_DISTANCES for v in SPEEDS]
    cases += [Case(f"diagonal_{a:g}deg_{v}", "diagonal", v, angle=a) for a in DIAGONAL_ANGLES for v in SPEEDS]
    cases += [Case(f"arc_{v}", "arc", v) for v in SPEEDS]
    cases.append(Case("moving_sensor_1.0", "moving_sensor", 1.0))
    for family in ("stop", "start", "reverse", "turn"):
        cases += [Case(f"{family}_{v}", family, v) for v in SPEEDS]
    return cases


def select_cases(names: list[str] | None, quick: bool, scenes: Sequence[str] = SCENE_NAMES) -> list[Case]:
    """The cases to run: those named (exact names or family names), the quick subset, or all; each in every
    scene of ``scenes`` (names of :data:`SCENE_NAMES`), scene by scene."""
    unknown_scenes = [s for s in scenes if s not in SCENE_NAMES]
    if unknown_scenes or not scenes:
        raise ValueError(f"unknown scene(s) {unknown_scenes or list(scenes)}; valid scenes: {list(SCENE_NAMES)}")
    cases = all_cases()
    if names:
        by_name = {c.name: c for c in cases}
        families = {c.family for c in cases}
        unknown = [n for n in names if n not in by_name and n not in families]
        if unknown:
            raise ValueError(f"unknown case(s) {unknown}; valid: families {sorted(families)} or names {sorted(by_name)}")
        cases = [c for c in cases if c.name in names or c.family in names]
    elif quick:
        cases = [c for c in cases if c.name in QUICK_CASES]
    chosen = [scene for scene in SCENES if f"{scene[0]}-{scene[1]}" in scenes]
    return [case.in_scene(walker, lidar) for walker, lidar in chosen for case in cases]


@dataclass(frozen=True)
class Frame:
    """One sensor frame and the truth at its stamp (map frame)."""

    source: Source
    stamp: float
    data: np.ndarray
    """Lidar: ranges (n,); camera: points (N, 3) in the optical frame."""
    poses: dict[str, Pose2D]
    """The sensor's pose in base_link, odom and map at ``stamp``."""
    position: np.ndarray
    """True object centre (2,)."""
    velocity: np.ndarray
    """True instantaneous object velocity (2,)."""
    visible: bool
    """The whole object is in the sensor's view and range."""


class Scene:
    """The pymunk world, sensors and schedules of one case and seed."""

    def __init__(self, case: Case, seed: int, spinning: bool = False) -> None:
        from mof_env.camera import CameraConfig, DepthCamera
        from mof_env.lidar import Lidar, LidarConfig
        from mof_env.obstacles import Obstacles
        from mof_env.paper_cases import PaperCase
        from mof_env.robot import RobotConfig
        from mof_env.world import World

        self.case = case
        self.rng = np.random.default_rng(seed)
        robot = RobotConfig()
        layout = PaperCase().layout(case.params(), self.rng, robot.radius, LAYOUT_HORIZON)
        spec = layout.obstacles[0]
        self.radius = spec.radius
        self.start: Pose2D = tuple(float(v) for v in layout.robot_pose)  # type: ignore[assignment]
        self.command = np.array(layout.robot_command or (0.0, 0.0), dtype=float)
        self.duration = _motion_end(spec) + TAIL
        static_map = _room(spec, self.start, self.duration)
        obstacles = Obstacles([spec], None, self.rng, self.duration, static_map, PHYSICS_DT, robot.radius)
        self.world = World(static_map, robot, self.start, obstacles, PHYSICS_DT)
        self.lidar = Lidar(LidarConfig(rotating=spinning, model=case.lidar), static_map)
        self.camera = DepthCamera(CameraConfig(enabled=True), static_map, obstacles.heights)
        self.rates = {"lidar": self.lidar.config.rate, "camera": self.camera.config.rate}
        self.phase = {s: float(self.rng.uniform(0.0, 1.0 / self.rates[s])) for s in SOURCES}
        self.mounts: dict[str, Pose2D] = {"lidar": self.lidar.config.mount, "camera": self.camera.config.mount_pose}

    def sensor_geometry(self) -> SensorGeometry:
        """The sensors as the banks see them; the cloud becomes a 180-degree scan of 360 bins (the paper's)."""
        lidar, camera = self.lidar.config, self.camera.config
        low, high = CAMERA_HEIGHT_BAND
        projection = CloudProjection(
            z_min=low - camera.mount[2], z_max=high - camera.mount[2], fov=math.pi, n_bins=360,
            optical=camera.frame == "optical", range_min=camera.range_min, range_max=camera.range_max,
        )
        return SensorGeometry(
            lidar.angle_min, lidar.angle_increment, lidar.n_beams, (lidar.range_min, lidar.range_max),
            projection, (camera.range_min, camera.range_max), dict(self.rates), lidar.time_increment,
        )

    def frames(self) -> Iterator[Frame]:
        """Step the world and yield every sensor frame: in stamp order, a spinning lidar's once swept."""
        count = {s: 0 for s in SOURCES}
        world = self.world
        sweeps: list[tuple[Sweep, Frame]] = []
        while world.time < self.duration - 1e-9:
            world.step(self.command)
            # Stamps due within the step just taken: the world interpolates poses inside its last step.
            due = []
            for s in SOURCES:
                while (stamp := self.phase[s] + count[s] / self.rates[s]) <= world.time + 1e-9:
                    count[s] += 1
                    due.append((stamp, s))
            for stamp, s in sorted(due):
                frame = self._frame(s, stamp)
                if s == "lidar" and self.lidar.config.rotating:
                    sweeps.append((self.lidar.sweep(stamp, frame.poses["map"]), frame))
                else:
                    yield frame
            pending = []
            for sweep, frame in sweeps:
                if self.lidar.cast_due(sweep, world.time, self._lidar_pose, world.shapes_at):
                    yield replace(frame, data=self.lidar.finish(sweep, self.rng).ranges)
                else:
                    pending.append((sweep, frame))
            sweeps = pending

    def _lidar_pose(self, t: float) -> Pose2D:
        """The lidar's map pose at ``t`` within the last physics step."""
        from mof_env.geometry import compose

        return compose(self.world.robot_pose_at(t), self.mounts["lidar"])

    def _frame(self, source: Source, stamp: float) -> Frame:
        """The frame of ``source`` at ``stamp``; a spinning lidar's without its ranges, which its sweep gives."""
        from mof_env.geometry import compose, relative

        world = self.world
        robot_map = world.robot_pose_at(stamp)
        positions, velocities, _ = world.obstacle_state(stamp)
        shapes = world.shapes_at(stamp)
        mount = self.mounts[source]
        sensor_map = compose(robot_map, mount)
        poses = {"base_link": mount, "odom": compose(relative(self.start, robot_map), mount), "map": sensor_map}
        if source == "lidar":
            spinning = self.lidar.config.rotating
            data = np.empty(0) if spinning else self.lidar.scan(stamp, sensor_map, shapes, self.rng).ranges
            fov = 2 * math.pi
        else:
            data = self.camera.capture(stamp, sensor_map, shapes, self.rng).points
            fov = self.camera.config.fov_horizontal
        centre = np.array(positions[0], dtype=float)
        visible = in_view(centre, self.radius, sensor_map, fov, VIEW_RANGE[source])
        return Frame(source, stamp, data, poses, centre, np.array(velocities[0], dtype=float), visible)


def in_view(centre: np.ndarray, radius: float, sensor: Pose2D, fov: float, view_range: float) -> bool:
    """Whether a circle lies wholly within the sensor's angular view and within ``view_range`` of it."""
    dx, dy = centre[0] - sensor[0], centre[1] - sensor[1]
    d = math.hypot(dx, dy)
    if d <= radius or d - radius > view_range:
        return False
    if fov >= 2 * math.pi - 1e-9:
        return True
    bearing = math.atan2(dy, dx) - sensor[2]
    bearing = (bearing + math.pi) % (2 * math.pi) - math.pi
    return abs(bearing) + math.asin(radius / d) <= 0.5 * fov


def _legs(spec: ObstacleSpec, horizon: float) -> list[Leg]:
    """The legs of the object's behaviour (the paper cases' behaviours ignore the map and the generator)."""
    from mof_env.maps import StaticMap

    placeholder = StaticMap.rectangle(-100.0, -100.0, 100.0, 100.0)
    return spec.behaviour.legs(np.random.default_rng(0), horizon, placeholder, spec.bounding_radius)


def _path(spec: ObstacleSpec, horizon: float) -> np.ndarray:
    """The object's centre sampled every 0.05 s over [0, horizon]."""
    from mof_env.behaviours import Timeline

    timeline = Timeline.from_legs([_legs(spec, horizon)])
    return np.array([timeline.state(t)[0][0] for t in np.arange(0.0, horizon + 1e-9, 0.05)])


def _motion_end(spec: ObstacleSpec) -> float:
    """When the object's last leg starts (it stands still from then on)."""
    return float(_legs(spec, LAYOUT_HORIZON)[-1].t0)


def _room(spec: ObstacleSpec, start: Pose2D, horizon: float) -> StaticMap:
    """A rectangular room with walls ``WALL_GAP`` beyond the object's path and the sensors' start."""
    from mof_env.maps import StaticMap

    path = _path(spec, horizon)
    reach = spec.bounding_radius + WALL_GAP
    xmin = min(path[:, 0].min(), start[0] - 1.0) - reach
    xmax = path[:, 0].max() + reach
    half_y = max(np.abs(path[:, 1]).max() + reach, ROOM_HALF_MIN)
    return StaticMap.rectangle(
        min(xmin, start[0] - ROOM_HALF_MIN), -half_y, max(xmax, start[0] + ROOM_HALF_MIN), half_y, name="paper_case_room"
    )


__all__ = [
    "CAMERA_HEIGHT_BAND", "Case", "Frame", "QUICK_CASES", "SCENES", "SCENE_NAMES", "SOURCES", "Scene", "Source",
    "all_cases", "in_view", "select_cases",
]
