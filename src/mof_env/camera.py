"""A depth camera (RealSense-D435-like by default) producing a point cloud of visible surfaces.

The camera is mounted level (no pitch or roll), so every pixel of one image
column looks along the same horizontal bearing: one 2D ray cast per column
gives the nearest wall and the nearest obstacle, and each pixel's elevation
decides whether it lands on the obstacle (below its height), on the wall
behind, or on the floor. A pixel passing over the nearest obstacle sees the
wall or floor behind it, not a second obstacle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from mof_env.geometry import Pose
from mof_env.maps import StaticMap
from mof_env.obstacles import DynamicShapes
from mof_env.raycasting import RayCaster
from mof_env.validation import check_bool, check_choice, check_int, check_mount, check_number

CloudFrame = Literal["optical", "body"]


@dataclass(frozen=True)
class CameraConfig:
    """Field of view (rad), resolution (pixels), rate (Hz), depth noise and mounting of a level depth camera."""

    enabled: bool = False
    fov_horizontal: float = math.radians(87.0)
    fov_vertical: float = math.radians(58.0)
    width: int = 212
    """Columns (a quarter of the D435's 848, enough for 0.5 deg bins over 87 deg)."""
    height: int = 24
    """Rows: enough for the height band the detector keeps; raise it for denser clouds."""
    rate: float = 18.0
    range_min: float = 0.3
    range_max: float = 8.0
    noise_std: float = 0.005
    """Depth noise at 1 m (m); it grows with the square of the depth, as in stereo cameras."""
    mount: tuple[float, float, float, float] = (0.0, 0.0, 0.3, 0.0)
    """Sensor position (x, y, z) and yaw in ``base_link`` (m, rad)."""
    include_floor: bool = True
    wall_height: float = 2.5
    frame: CloudFrame = "optical"
    """``optical``: z forward, x right, y down; ``body``: x forward, y left, z up."""

    def __post_init__(self) -> None:
        check_bool("camera.enabled", self.enabled)
        check_number("camera.fov_horizontal", self.fov_horizontal, 0.0, math.radians(170.0), low_open=True)
        check_number("camera.fov_vertical", self.fov_vertical, 0.0, math.radians(170.0), low_open=True)
        check_int("camera.width", self.width, 2, 4096)
        check_int("camera.height", self.height, 1, 4096)
        check_number("camera.rate", self.rate, 0.0, 1000.0, low_open=True)
        check_number("camera.range_min", self.range_min, 0.0, 1000.0)
        check_number("camera.range_max", self.range_max, 0.0, 1000.0, low_open=True)
        if self.range_max <= self.range_min:
            raise ValueError(f"camera.range_max ({self.range_max}) must exceed camera.range_min ({self.range_min})")
        check_number("camera.noise_std", self.noise_std, 0.0, 10.0)
        check_mount("camera.mount", self.mount, 4)
        check_bool("camera.include_floor", self.include_floor)
        check_number("camera.wall_height", self.wall_height, 0.0, 100.0, low_open=True)
        check_choice("camera.frame", self.frame, ("optical", "body"))

    @property
    def mount_pose(self) -> Pose:
        """Planar pose (x, y, yaw) in ``base_link``."""
        return (self.mount[0], self.mount[1], self.mount[3])

    def pixel_slopes(self) -> tuple[np.ndarray, np.ndarray]:
        """Per column y/x and per row z/x of the pixel rays in the body frame (x forward, y left, z up)."""
        fx = (self.width / 2) / math.tan(self.fov_horizontal / 2)
        fy = (self.height / 2) / math.tan(self.fov_vertical / 2)
        columns = -(np.arange(self.width) + 0.5 - self.width / 2) / fx
        rows = -(np.arange(self.height) + 0.5 - self.height / 2) / fy
        return columns, rows


@dataclass(frozen=True)
class Cloud:
    """One depth frame as an (N, 3) point cloud in the camera frame named by ``frame``."""

    stamp: float
    points: np.ndarray
    frame: CloudFrame
    pose: Pose
    """Camera's planar pose in the map at ``stamp`` (truth)."""


class DepthCamera:
    """Produces :class:`Cloud` s of the world; ray casting per image column, heights per pixel."""

    def __init__(self, config: CameraConfig, static_map: StaticMap, obstacle_heights: np.ndarray) -> None:
        self.config = config
        self.heights = np.append(obstacle_heights, 0.0)  # index -1 (no obstacle) gets height 0
        self.y_slope, self.z_slope = config.pixel_slopes()
        self.caster = RayCaster(static_map, np.arctan(self.y_slope), config.range_max)
        self.cos_bearing = 1.0 / np.sqrt(1.0 + self.y_slope**2)
        ray_norm = np.sqrt(1.0 + self.y_slope[None, :] ** 2 + self.z_slope[:, None] ** 2)
        self.depth_min = config.range_min / ray_norm
        self.depth_max = config.range_max / ray_norm
        self.z_column = self.z_slope[:, None]
        z = self.z_slope[:, None]
        with np.errstate(divide="ignore"):
            floor = np.where(z < 0, -config.mount[2] / z, np.inf) if config.include_floor else np.full_like(z, np.inf)
        self.floor_depth = np.broadcast_to(floor, (config.height, config.width))

    def capture(self, stamp: float, pose: Pose, shapes: DynamicShapes, rng: np.random.Generator) -> Cloud:
        """The cloud seen at ``stamp`` from the camera's planar pose ``pose`` (map frame)."""
        c = self.config
        static, dynamic, ids = self.caster.cast(pose, shapes, with_ids=True)
        # Depth along the optical axis of the wall and of the obstacle each column's bearing meets;
        # an obstacle behind the wall is hidden.
        wall = static * self.cos_bearing
        obstacle = np.where(dynamic < static, dynamic * self.cos_bearing, np.inf)
        cam_z = c.mount[2]
        with np.errstate(divide="ignore", invalid="ignore"):
            # A pixel lands on a surface of depth D and height h when its slope lies in [-cam_z, h - cam_z] / D.
            on_obstacle = _between(self.z_column, -cam_z / obstacle, (self.heights[ids] - cam_z) / obstacle)
            on_wall = _between(self.z_column, -cam_z / wall, (c.wall_height - cam_z) / wall)
        # Nearest first: the obstacle lies before the wall, and both before the floor behind them.
        depth = np.where(on_obstacle, obstacle, np.where(on_wall, wall, self.floor_depth))
        keep = (depth >= self.depth_min) & (depth <= self.depth_max)
        index = np.flatnonzero(keep)
        rows, cols = index // c.width, index % c.width
        x = depth.reshape(-1)[index]
        if c.noise_std > 0:
            x = x + rng.normal(0.0, 1.0, x.shape) * (c.noise_std * x * x)
        y = x * self.y_slope[cols]
        zz = x * self.z_slope[rows]
        points = np.column_stack((-y, -zz, x) if c.frame == "optical" else (x, y, zz))
        return Cloud(stamp, points, c.frame, pose)


def _between(values: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """(rows, columns) mask of ``low[col] <= values[row] <= high[col]``."""
    return (values >= low) & (values <= high)


__all__ = ["CameraConfig", "Cloud", "CloudFrame", "DepthCamera"]
