"""Episodes: actions, observations, rewards and outcomes, reproducibility, rendering, pickling, vector envs."""

import math
import os
import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.error import ResetNeeded
from gymnasium.utils.env_checker import data_equivalence

import mof_env  # noqa: F401  (registers the ids)
from mof_env.lidar import Lidar
from mof_env.rewards import RewardConfig, reward_terms

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

EMPTY_ROOM = {"n_obstacles": 0, "start": (0.0, 0.0), "goal": (2.0, 1.0)}


def _holonomic_toward(obs, target_rel):
    d = np.asarray(target_rel, dtype=float)
    return (d / max(np.hypot(*d), 1e-9)).astype(np.float32)


def test_driving_to_the_goal_succeeds_with_progress_and_success_rewards():
    env = gym.make("mof_env/Navigation-v0", robot={"kinematics": "holonomic"}, scenario_params=EMPTY_ROOM,
                   observation={"type": "oracle"})
    obs, info = env.reset(seed=3)
    total_progress, rewards = 0.0, []
    for _ in range(100):
        obs, reward, terminated, truncated, info = env.step(_holonomic_toward(obs, obs[-4:-2]))
        assert reward == pytest.approx(sum(info["rewards"].values()))
        total_progress += info["rewards"]["progress"]
        rewards.append(info["rewards"])
        if terminated or truncated:
            break
    assert terminated and info["outcome"] == "success" and info["is_success"]
    assert rewards[-1]["success"] == 10.0 and all(r["success"] == 0 for r in rewards[:-1])
    assert total_progress == pytest.approx(math.hypot(2.0, 1.0) - info["distance_to_goal"], abs=1e-9)
    assert info["distance_to_goal"] <= 0.3


def test_driving_into_a_wall_is_a_collision_with_that_wall():
    env = gym.make("mof_env/Navigation-v0", robot={"kinematics": "holonomic"}, scenario_params=EMPTY_ROOM)
    _, info = env.reset(seed=0)
    yaw = info["robot_pose"][2]
    away = np.array([math.cos(-math.pi - yaw), math.sin(-math.pi - yaw)], dtype=np.float32)  # map -x, robot frame
    for _ in range(100):
        _, _, terminated, truncated, info = env.step(away)
        if terminated:
            break
    assert info["outcome"] == "collision" and info["rewards"]["collision"] == -10.0
    hit = info["collisions"][0]
    assert hit.kind == "wall" and info["robot_pose"][0] == pytest.approx(-5.0 + 0.25, abs=0.06)
    with pytest.raises(ResetNeeded, match="call reset"):
        env.step(away)


def test_timeout_truncates():
    env = gym.make("mof_env/Navigation-v0", time_limit=1.0, scenario_params=EMPTY_ROOM)
    env.reset(seed=0)
    for k in range(10):
        _, _, terminated, truncated, info = env.step(np.zeros(2, dtype=np.float32))
    assert truncated and not terminated and info["outcome"] == "timeout" and info["time"] == pytest.approx(1.0)


def test_reward_terms_formula():
    terms = reward_terms(RewardConfig(), reached=False, collided=True, progress=0.2, clearance=0.1, dt=0.1)
    assert terms == pytest.approx({"success": 0.0, "collision": -10.0, "progress": 0.2,
                                   "proximity": -2.0 * 0.2 * 0.1, "time": 0.0})


def test_actions_are_clipped_and_bad_ones_raise():
    def run(action):
        env = gym.make("mof_env/Navigation-v0", scenario_params={"n_obstacles": 2})
        env.reset(seed=5)
        return [env.step(np.asarray(action, dtype=np.float32))[0] for _ in range(5)]

    assert all(np.array_equal(a, b) for a, b in zip(run([7.0, -3.0]), run([1.0, -1.0])))
    env = gym.make("mof_env/Navigation-v0")
    with pytest.raises(ResetNeeded):
        env.unwrapped.step(np.zeros(2))
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan, 0.0], dtype=np.float32))
    with pytest.raises(ValueError, match="2 values"):
        env.unwrapped.step(np.zeros(3))
    discrete = gym.make("mof_env/Navigation-v0", action={"type": "discrete"}).unwrapped
    discrete.reset(seed=0)
    assert discrete.action_space.n == 15
    with pytest.raises(ValueError, match=r"\[0, 14\]"):
        discrete.step(15)
    discrete.step(14)  # full speed, full left turn
    assert discrete._episode.world.robot_velocity[0] > 0


def _rollout(seed, steps=40, env_id="mof_env/Navigation-v0", **config):
    env = gym.make(env_id, **config)
    env.action_space.seed(seed)
    out = [env.reset(seed=seed)]
    for _ in range(steps):
        step = env.step(env.action_space.sample())
        out.append(step)
        if step[2] or step[3]:
            out.append(env.reset())
    return out


def test_same_seed_same_episode_bit_for_bit():
    config = {"camera": {"enabled": True}, "odometry": {"translation_noise": 0.02}, "lidar": {"dropout": 0.05}}
    a, b = _rollout(11, **config), _rollout(11, **config)
    assert data_equivalence(a, b, exact=True)
    c = _rollout(12, **config)
    assert not data_equivalence(a, c)


def test_the_camera_leaves_the_lidar_and_odometry_noise_as_they_are():
    config = {"odometry": {"translation_noise": 0.02}, "lidar": {"dropout": 0.05}, "terminate_on_collision": False}
    without, with_camera = _rollout(5, **config), _rollout(5, camera={"enabled": True}, **config)
    scans = [(a[-1]["scan"].ranges, b[-1]["scan"].ranges) for a, b in zip(without, with_camera, strict=True)]
    odometry = [(a[-1]["robot_pose_odom"], b[-1]["robot_pose_odom"]) for a, b in zip(without, with_camera, strict=True)]
    assert all(np.array_equal(a, b) for a, b in scans) and len(scans) > 20
    assert all(np.array_equal(a, b) for a, b in odometry)
    assert np.isfinite(scans[-1][0]).sum() > 100  # the scans see the room


def test_a_rotating_lidar_sweeps_the_world_as_it_moves():
    env = gym.make("mof_env/PaperCrossing-v0", lidar={"rotating": True, "noise_std": 0.0},
                   scenario_params={"speed": 2.0, "distance": 2.0})
    base = env.unwrapped
    _, info = env.reset(seed=0)
    assert info["scan"].time_increment == 0.0  # the scan at reset: one instant, the world has no past
    config, start = base.config.lidar, info["robot_pose"]
    for _ in range(15):
        *_, info = env.step(np.zeros(2, dtype=np.float32))
    scan, world = info["scan"], base._episode.world
    assert info["robot_pose"] == start  # the paper's sensors stand still
    assert scan.time_increment == pytest.approx(config.angle_increment / (2 * math.pi * config.rate))
    last_slice = Lidar(config, base.layout.static_map).slice_times(0.0)[-1]
    assert scan.stamp == max(k / config.rate for k in range(40) if k / config.rate + last_slice <= info["time"] + 1e-9)
    # Replayed: each slice among the obstacles at its own time, from the sensor's pose.
    replay = Lidar(config, base.layout.static_map)
    sweep = replay.sweep(scan.stamp, scan.pose)
    shapes_at = lambda t: world.obstacles.shapes(*world.obstacles.state(t)[::2])  # noqa: E731
    for t in sweep.times:
        replay.cast_slice(sweep, scan.pose, shapes_at(t))
    assert np.array_equal(replay.finish(sweep, np.random.default_rng(0)).ranges, scan.ranges)
    instant = replay.scan(scan.stamp, scan.pose, shapes_at(scan.stamp), np.random.default_rng(0))
    assert (np.isfinite(instant.ranges) & ~np.isclose(instant.ranges, scan.ranges)).sum() >= 3


def test_the_fusion_window_allows_for_a_rotating_lidars_sweep():
    config = {"camera": {"enabled": True}}
    still = gym.make("mof_env/Navigation-v0", **config).unwrapped
    spinning = gym.make("mof_env/Navigation-v0", lidar={"rotating": True}, **config).unwrapped
    still.reset(seed=0), spinning.reset(seed=0)
    assert still._episode.perception.enhancer.th_dt == 0.1
    assert spinning._episode.perception.enhancer.th_dt == pytest.approx(0.1 + 359 / (360 * 11.0))


def test_compact_info_keeps_the_episode_and_drops_the_heavy_entries():
    config = {"camera": {"enabled": True}, "lidar": {"dropout": 0.05}, "terminate_on_collision": False}
    full, compact = _rollout(4, **config), _rollout(4, info="compact", **config)
    compact_keys = {"time", "outcome", "is_success", "rewards", "collisions", "distance_to_goal"}
    assert len(full) == len(compact) > 40
    for a, b in zip(full, compact, strict=True):
        assert data_equivalence(a[:-1], b[:-1], exact=True)  # observation, reward, terminated, truncated
        assert set(b[-1]) == compact_keys and compact_keys < set(a[-1])
        assert data_equivalence({k: a[-1][k] for k in compact_keys}, b[-1], exact=True)


def test_same_seed_same_crowd_episode():
    a, b = _rollout(3, env_id="mof_env/CrowdNavCircle-v0"), _rollout(3, env_id="mof_env/CrowdNavCircle-v0")
    assert data_equivalence(a, b, exact=True)


def test_oracle_layout_in_the_paper_crossing_case():
    env = gym.make("mof_env/PaperCrossing-v0", observation={"type": "oracle", "max_objects": 3},
                   scenario_params={"distance": 2.0, "speed": 1.0})
    obs, _ = env.reset(seed=0)
    for _ in range(20):
        obs, _, _, _, info = env.step(np.zeros(2, dtype=np.float32))
    rows = obs[:18].reshape(3, 6)
    # Sensors static at the origin facing +x: the object is at (2, -4 + 2 t) moving (0, 1).
    np.testing.assert_allclose(rows[0], [2.0, -2.0, 0.0, 1.0, 1.0, 1.0], atol=1e-5)
    np.testing.assert_array_equal(rows[1:], 0.0)
    np.testing.assert_allclose(obs[18:20], [-7.0, -7.0])  # goal in the robot frame
    np.testing.assert_allclose(info["truth"].positions, [[2.0, -2.0]], atol=1e-9)


def test_detector_in_the_loop_finds_the_crossing_object():
    env = gym.make("mof_env/PaperCrossing-v0", observation={"type": "detected"},
                   scenario_params={"distance": 2.0, "speed": 1.0})
    env.reset(seed=0)
    errors = []
    for _ in range(50):
        obs, _, _, _, info = env.step(np.zeros(2, dtype=np.float32))
        d, t = info["detections"], info["truth"]
        if len(d) and 1.0 < info["time"] < 6.0:
            errors.append((np.hypot(*(d.positions[0] - t.positions[0])), np.hypot(*(d.velocities[0] - t.velocities[0]))))
    assert len(errors) > 20  # reported in most steps once the banks filled
    position_error, velocity_error = np.median(np.array(errors), axis=0)
    assert position_error < 0.3 and velocity_error < 0.3
    assert obs[5] == 1.0 and 0.5 <= obs[4] <= 1.0


def test_lidar_observation_is_the_downsampled_scan():
    env = gym.make("mof_env/Navigation-v0", scenario_params=EMPTY_ROOM, observation={"type": "lidar", "lidar_downsample": 4},
                   lidar={"noise_std": 0.0, "range_max": 6.0, "model": "clean"})  # exact ranges
    obs, info = env.reset(seed=2)
    assert obs.shape == (90 + 4,)
    x, y, yaw = info["robot_pose"]
    phi = -math.pi + 2 * math.pi / 360 * np.arange(360) + yaw
    with np.errstate(divide="ignore"):
        tx = np.where(np.cos(phi) > 0, (5 - x) / np.cos(phi), (-5 - x) / np.cos(phi))
        ty = np.where(np.sin(phi) > 0, (5 - y) / np.sin(phi), (-5 - y) / np.sin(phi))
    expected = np.minimum(np.minimum(tx, ty), 6.0).reshape(90, 4).min(axis=1)
    np.testing.assert_allclose(obs[:90], expected, rtol=1e-6)


def test_dict_observation_parts():
    env = gym.make("mof_env/CrowdNavCircle-v0", observation={"type": "dict", "dict_keys": ("detected", "oracle", "lidar")})
    obs, _ = env.reset(seed=0)
    assert set(obs) == {"detected", "oracle", "lidar", "goal", "velocity"}
    assert env.observation_space.contains(obs)
    assert obs["oracle"][:, 5].sum() == 5  # five humans within range at the start
    np.testing.assert_allclose(obs["goal"], [8.0, 0.0], atol=1e-6)  # facing the goal 8 m ahead


def test_rgb_array_and_human_rendering():
    env = gym.make("mof_env/Office-v0", render_mode="rgb_array", render_size=200)
    env.reset(seed=0)
    image = env.render()
    assert image.shape == (200, 200, 3) and image.dtype == np.uint8
    assert len(np.unique(image.reshape(-1, 3), axis=0)) > 4  # background, walls, robot, obstacles, goal
    human = gym.make("mof_env/Office-v0", render_mode="human", render_size=128, render_fps=1000)
    human.reset(seed=0)
    assert human.render() is None
    human.close()


def test_envs_pickle_and_restore_their_config():
    env = gym.make("mof_env/Crossing-v0", lidar={"n_beams": 120})
    env.reset(seed=0)
    clone = pickle.loads(pickle.dumps(env))
    assert clone.unwrapped.config == env.unwrapped.config
    a = env.reset(seed=4)[0]
    b = clone.reset(seed=4)[0]
    assert np.array_equal(a, b)


def test_async_vector_env_with_spawned_workers():
    envs = gym.make_vec("mof_env/Navigation-v0", num_envs=2, vectorization_mode="async",
                        vector_kwargs={"context": "spawn"}, render_mode="rgb_array", render_size=96)
    try:
        obs, _ = envs.reset(seed=[0, 1])
        assert obs.shape == (2, 52) and not np.array_equal(obs[0], obs[1])
        for _ in range(3):
            obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())
        assert obs.shape == (2, 52) and reward.shape == (2,)
        assert len(info["truth"]) == 2
        assert [image.shape for image in envs.render()] == [(96, 96, 3)] * 2
    finally:
        envs.close()


def test_async_vector_env_with_compact_info():
    envs = gym.make_vec("mof_env/Navigation-v0", num_envs=2, vectorization_mode="async",
                        vector_kwargs={"context": "spawn"}, info="compact")
    try:
        envs.reset(seed=[0, 1])
        _, _, _, _, info = envs.step(envs.action_space.sample())
        assert "truth" not in info and info["distance_to_goal"].shape == (2,)
        assert info["rewards"]["progress"].shape == (2,)
    finally:
        envs.close()


def test_stable_baselines3_subproc_vec_env_with_spawn():
    vec_env = pytest.importorskip("stable_baselines3.common.vec_env")
    # A spawned worker starts a fresh interpreter: the "module:" prefix makes gym.make import (and so register) mof_env.
    envs = vec_env.SubprocVecEnv([lambda: gym.make("mof_env:mof_env/Crossing-v0")] * 2, start_method="spawn")
    try:
        obs = envs.reset()
        obs, rewards, dones, infos = envs.step(np.zeros((2, 2), dtype=np.float32))
        assert obs.shape == (2, 52) and len(infos) == 2 and "rewards" in infos[0]
    finally:
        envs.close()


def test_make_with_the_module_prefix_in_a_fresh_interpreter():
    import subprocess
    import sys

    code = "import gymnasium as gym; e = gym.make('mof_env:mof_env/Office-v0'); print(e.reset(seed=0)[0].shape)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "(52,)"


_DIGEST = """
import hashlib, numpy as np, gymnasium as gym, mof_env
env = gym.make("mof_env/Office-v0", camera={"enabled": True})
obs, _ = env.reset(seed=21)
digest = hashlib.sha256(obs.tobytes())
for k in range(30):
    obs, reward, *_ = env.step(np.array([np.sin(k), np.cos(k)], dtype=np.float32))
    digest.update(obs.tobytes() + np.float64(reward).tobytes())
print(digest.hexdigest())
"""


def test_episodes_are_identical_across_interpreters():
    import subprocess
    import sys

    runs = [subprocess.run([sys.executable, "-c", _DIGEST], capture_output=True, text=True, timeout=120) for _ in range(2)]
    assert all(r.returncode == 0 for r in runs), runs[0].stderr
    local = {}
    exec(compile(_DIGEST.replace("print(digest.hexdigest())", "result = digest.hexdigest()"), "digest", "exec"), local)
    assert runs[0].stdout.strip() == runs[1].stdout.strip() == local["result"]


def test_layout_gives_the_episodes_map_start_and_goal():
    env = gym.make("mof_env/Navigation-v0", scenario_params=EMPTY_ROOM).unwrapped
    with pytest.raises(ResetNeeded):
        env.layout
    _, info = env.reset(seed=4)
    layout = env.layout
    assert layout.robot_pose == info["robot_pose"] and layout.robot_pose[:2] == EMPTY_ROOM["start"]
    assert tuple(layout.goal) == EMPTY_ROOM["goal"] == tuple(info["goal"])
    # The room's walls bound the start and the goal.
    corners = layout.static_map.walls.reshape(-1, 2)
    (x0, y0), (x1, y1) = corners.min(axis=0), corners.max(axis=0)
    assert x0 < 0.0 < 2.0 < x1 and y0 < 0.0 < 1.0 < y1
    with pytest.raises(AttributeError):
        env.layout = layout
    env.step(np.array([1.0, 0.0], dtype=np.float32))
    assert env.layout is layout  # the layout stays that of the episode while it runs


def test_info_carries_the_latest_lidar_scan():
    env = gym.make("mof_env/Navigation-v0")
    _, info = env.reset(seed=1)
    stamps = [info["scan"].stamp]
    for _ in range(5):
        _, _, _, _, info = env.step(np.array([0.5, 0.0], dtype=np.float32))
        scan = info["scan"]
        assert scan.ranges.shape == (env.unwrapped.config.lidar.n_beams,) and scan.stamp <= info["time"]
        assert info["time"] - scan.stamp < 1.0 / env.unwrapped.config.lidar.rate + 1e-9
        stamps.append(scan.stamp)
    assert stamps == sorted(stamps) and stamps[-1] > stamps[0]
    camera_only = gym.make("mof_env/Navigation-v0", lidar={"enabled": False}, camera={"enabled": True})
    assert camera_only.reset(seed=1)[1]["scan"] is None


def test_the_crowd_decides_once_per_control_step_and_its_episodes_stay_valid():
    env = gym.make("mof_env/CrowdNavCircle-v0", observation={"type": "oracle"}, terminate_on_collision=False)
    _, info = env.reset(seed=2)
    crowd = env.unwrapped._episode.world.obstacles.crowd
    config = env.unwrapped.config
    assert crowd.every == config.substeps == 5 and crowd.spec.orca_period == config.control_dt
    spec, start = crowd.spec, info["truth"].positions.copy()
    gaps, speeds = [], []
    for _ in range(60):
        _, _, _, _, info = env.step(np.zeros(2, dtype=np.float32))
        p = info["truth"].positions
        apart = np.hypot(*(p[:, None] - p[None]).transpose(2, 0, 1))
        gaps.append(apart[np.triu_indices(len(p), 1)].min())
        speeds.append(np.hypot(*info["truth"].velocities.T).max())
    # ORCA's own guarantees, now over a 0.25 s step: members keep apart and within their preferred speed.
    assert min(gaps) >= 2 * spec.radius - 0.02 and max(speeds) <= spec.preferred_speed * 1.001
    goals = np.array(spec.goals)
    assert np.all(np.hypot(*(p - goals).T) < np.hypot(*(start - goals).T) - 2.0)  # all walked toward their goals


def _crowd_track(orca_period, steps=40, dt=0.05):
    from mof_env.crowd import Crowd, CrowdSpec
    from mof_env.maps import StaticMap

    spec = CrowdSpec(starts=((0.0, -3.0), (3.0, 0.0), (-3.0, 0.5)), goals=((0.0, 3.0), (-3.0, 0.0), (3.0, -0.5)),
                     orca_period=orca_period)
    crowd = Crowd(spec, dt, StaticMap.rectangle(-6, -6, 6, 6), 0.3)
    track = []
    for _ in range(steps):
        crowd.step((0.0, 0.0), (0.0, 0.0))
        track.append(crowd.positions.copy())
    return np.array(track)


def test_crowd_orca_period_zero_decides_every_physics_step_as_before():
    every_step = _crowd_track(0.0)
    assert np.array_equal(every_step, _crowd_track(0.05))  # one physics step: the same
    coarse = _crowd_track(0.25)
    assert not np.array_equal(every_step, coarse)
    # Between two decisions members walk straight: equal displacements over a decision's five steps.
    moves = np.diff(coarse, axis=0)[:4]
    assert np.allclose(moves, moves[0], atol=1e-12)
    with pytest.raises(ValueError, match="crowd.orca_period"):
        _crowd_track(-0.1)
