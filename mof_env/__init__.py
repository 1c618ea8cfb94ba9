"""A pymunk world with moving obstacles, simulated lidar and depth camera, the detector in the loop, and Gymnasium envs.

Importing the package registers the ``mof_env/...`` ids for ``gym.make`` and, as batches of worlds stepped in
one process, for ``gym.make_vec(id, num_envs, vectorization_mode="vector_entry_point")``.
"""

from mof_env.behaviours import Arc, Conveyor, Hold, RandomWaypoints, Script, Straight, Timeline, Waypoints
from mof_env.camera import CameraConfig, Cloud, DepthCamera
from mof_env.config import EnvConfig
from mof_env.crowd import CrowdSpec
from mof_env.env import SCENARIOS, MovingObstaclesEnv
from mof_env.lidar import Lidar, LidarConfig, Scan
from mof_env.maps import StaticMap, load_map, load_ros_map, save_map
from mof_env.obstacles import ObstacleSpec, Obstacles
from mof_env.odometry import OdometryConfig
from mof_env.perception import DetectorConfig, Detections
from mof_env.registration import ENV_IDS, register_envs
from mof_env.robot import RobotConfig
from mof_env.vector_env import MovingObstaclesVectorEnv
from mof_env.world import Collision, GroundTruth, World

register_envs()

__all__ = [
    "Arc",
    "CameraConfig",
    "Cloud",
    "Collision",
    "Conveyor",
    "CrowdSpec",
    "DepthCamera",
    "Detections",
    "DetectorConfig",
    "ENV_IDS",
    "EnvConfig",
    "GroundTruth",
    "Hold",
    "Lidar",
    "LidarConfig",
    "MovingObstaclesEnv",
    "MovingObstaclesVectorEnv",
    "ObstacleSpec",
    "Obstacles",
    "OdometryConfig",
    "RandomWaypoints",
    "RobotConfig",
    "SCENARIOS",
    "Scan",
    "Script",
    "StaticMap",
    "Straight",
    "Timeline",
    "Waypoints",
    "World",
    "load_map",
    "load_ros_map",
    "register_envs",
    "save_map",
]
