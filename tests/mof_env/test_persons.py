"""Persons in the world: bodies moved by the behaviours, legs by the gait, seen by the sensors as each sees them."""

import math

import gymnasium as gym
import numpy as np
import pytest

import mof_env  # noqa: F401  (registers the ids)
from mof_env.behaviours import Straight, Waypoints
from mof_env.camera import CameraConfig, DepthCamera
from mof_env.gait import GaitConfig
from mof_env.lidar import Lidar, LidarConfig
from mof_env.maps import StaticMap
from mof_env.obstacles import LEG_HEIGHT, TORSO_RADIUS, ObstacleSpec, Obstacles, PersonCrowdSpec
from mof_env.robot import RobotConfig
from mof_env.world import World

ROOM = StaticMap.rectangle(-8.0, -8.0, 8.0, 8.0)
DT = 0.02


def world_of(specs, crowd=None, horizon=30.0):
    obstacles = Obstacles(specs, crowd, np.random.default_rng(0), horizon, ROOM, DT, 0.3)
    return World(ROOM, RobotConfig(), (-6.0, -6.0, 0.0), obstacles, DT)


def walk(world, seconds):
    """Step ``world`` for ``seconds``; per step the time, the first person's body position, feet and planted feet."""
    track = []
    for _ in range(round(seconds / DT)):
        world.step(np.zeros(2))
        o = world.obstacles
        track.append((world.time, world.truth().positions[o.person_ids[0]].copy(), o.feet[0].copy(), o.planted[0].copy()))
    return track


def test_a_person_defaults_to_a_torso_and_two_legs():
    spec = ObstacleSpec(Straight((0.0, 0.0), (1.0, 0.0), 0.0, 5.0), shape="person")
    assert spec.radius == TORSO_RADIUS and spec.leg_height == LEG_HEIGHT and spec.gait == GaitConfig()
    assert ObstacleSpec(Straight((0.0, 0.0), (1.0, 0.0), 0.0, 5.0)).radius == 0.35  # the paper's disc, as before
    world = world_of([spec, ObstacleSpec(Straight((0.0, 3.0), (0.0, 0.0), 0.0, 1.0))])
    truth = world.truth()
    assert truth.is_person.tolist() == [True, False] and truth.feet.shape == (1, 2, 2)
    # Standing at the start: the feet a hip width apart, across the heading (+x), left foot on +y.
    np.testing.assert_allclose(truth.feet[0], [[0.0, 0.1], [0.0, -0.1]], atol=1e-12)
    # Collisions meet the torso: the pymunk circle has its radius.
    body = world._obstacle_bodies[0]
    assert [s.radius for s in body.shapes] == [TORSO_RADIUS]


@pytest.mark.parametrize("speed", [0.5, 1.0, 1.5])
def test_a_walking_person_steps_at_the_gait_s_cadence_and_length_and_planted_feet_do_not_slide(speed):
    world = world_of([ObstacleSpec(Straight((-6.0, 0.0), (speed, 0.0), 0.0, 8.0 / speed), shape="person")])
    track = walk(world, 8.0 / speed)
    touchdowns = [
        (t, feet[leg].copy())
        for (_, _, _, before), (t, _, feet, planted) in zip(track, track[1:])
        for leg in (0, 1) if planted[leg] and not before[leg]
    ]
    steady = touchdowns[3:-1]
    cadence = 60.0 / np.mean(np.diff([t for t, _ in steady]))
    step = np.mean(np.diff([p[0] for _, p in steady]))
    config = GaitConfig()
    assert cadence == pytest.approx(float(config.cadence(speed)), rel=0.03)
    assert step == pytest.approx(float(config.step_length(speed)), rel=0.03)
    for (_, _, feet0, planted0), (_, _, feet1, planted1) in zip(track, track[1:]):
        still = planted0 & planted1
        np.testing.assert_array_equal(feet0[still], feet1[still])
    # The feet stay with the body: within a step of it, on their own side of its path.
    for _, body, feet, _ in track:
        assert np.hypot(*(feet - body).T).max() < config.step_length(speed) + 0.15
        assert feet[0, 1] > 0.0 > feet[1, 1]


def test_a_person_who_stops_stands_on_both_feet_beside_each_other():
    world = world_of([ObstacleSpec(Straight((-2.0, 0.0), (1.0, 0.0), 0.0, 3.0), shape="person")])
    track = walk(world, 5.0)
    _, body, feet, planted = track[-1]
    assert planted.all()
    np.testing.assert_allclose(body, [1.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(feet.mean(axis=0), body, atol=0.03)
    assert np.hypot(*(feet[0] - feet[1])) == pytest.approx(0.2, abs=0.03)
    assert np.array_equal(track[-1][2], track[-20][2])  # the last 0.4 s: nothing moves


def test_patrols_turn_round_with_the_feet():
    patrol = Waypoints(((-2.0, 0.0), (2.0, 0.0)), 1.0, pause=0.5, mode="pingpong")
    world = world_of([ObstacleSpec(patrol, shape="person")])
    track = walk(world, 10.0)
    # Walking +x the left foot is on +y, walking back (-x) it is on -y: both seen during the patrol.
    feet_y = np.array([feet[0, 1] - feet[1, 1] for _, _, feet, _ in track])
    assert (feet_y > 0.15).any() and (feet_y < -0.15).any()


def test_an_orca_crowd_of_persons_walks_on_legs():
    crowd = PersonCrowdSpec(starts=((-3.0, 0.0), (3.0, 0.5)), goals=((3.0, 0.0), (-3.0, 0.5)))
    world = world_of([], crowd)
    assert world.obstacles.is_person.all() and world.obstacles.radii.tolist() == [TORSO_RADIUS] * 2
    start = world.obstacles.feet.copy()
    walk(world, 3.0)
    truth = world.truth()
    assert np.all(np.abs(truth.feet[:, :, 0] - truth.positions[:, None, 0]) < 0.6)
    assert np.abs(world.obstacles.feet - start).max() > 1.0  # they walked


def test_bad_person_settings_name_the_field():
    behaviour = Straight((0.0, 0.0), (1.0, 0.0), 0.0, 5.0)
    with pytest.raises(ValueError, match=r"obstacle\.shape.*'person'"):
        ObstacleSpec(behaviour, shape="walker")
    with pytest.raises(ValueError, match=r"obstacle\.radius"):
        ObstacleSpec(behaviour, shape="person", radius=-0.25)
    with pytest.raises(ValueError, match=r"obstacle\.leg_height"):
        ObstacleSpec(behaviour, shape="person", leg_height=2.0)
    with pytest.raises(ValueError, match=r"gait\.leg_radius"):
        ObstacleSpec(behaviour, shape="person", gait=GaitConfig(leg_radius=-0.06))
    with pytest.raises(TypeError, match=r"obstacle\.gait must be a GaitConfig"):
        ObstacleSpec(behaviour, shape="person", gait={"leg_radius": 0.06})
    with pytest.raises(ValueError, match=r"crowd\.leg_height"):
        PersonCrowdSpec(starts=((0.0, 0.0),), goals=((1.0, 0.0),), leg_height=0.0)


def test_the_lidar_sees_the_legs_below_the_leg_height_and_the_torso_above_it():
    # A person standing 3 m ahead facing +y: its legs at x = 2.9 and 3.1 on the beam straight ahead.
    spec = ObstacleSpec(Straight((3.0, 0.0), (0.0, 0.0), 0.0, 1.0), shape="person")
    world = world_of([spec])
    world.obstacles.feet[:] = [[[3.0, 0.1], [3.0, -0.1]]]  # feet beside each other across the beam
    shapes = world.shapes_at(world.time)
    rng = np.random.default_rng(0)
    low = Lidar(LidarConfig(noise_std=0.0, n_beams=720, height=0.3), ROOM).scan(0.0, (0.0, 0.0, 0.0), shapes, rng)
    high = Lidar(LidarConfig(noise_std=0.0, n_beams=720, height=1.0), ROOM).scan(0.0, (0.0, 0.0, 0.0), shapes, rng)
    angles = LidarConfig(n_beams=720).angles
    for y in (0.1, -0.1):
        beam = int(np.argmin(np.abs(angles - math.atan2(y, 3.0))))
        expected = _ray_circle(angles[beam], (3.0, y), 0.06)
        assert low.ranges[beam] == pytest.approx(expected, abs=1e-9)
    ahead = int(np.argmin(np.abs(angles)))
    assert high.ranges[ahead] == pytest.approx(3.0 - TORSO_RADIUS, abs=1e-9)
    # Between the legs the low lidar sees the wall behind, where the high one meets the torso.
    assert low.ranges[ahead] == pytest.approx(8.0, abs=1e-9)
    # The camera meets the torso.
    camera = DepthCamera(CameraConfig(enabled=True, noise_std=0.0), ROOM, world.obstacles.heights)
    cloud = camera.capture(0.0, (0.0, 0.0, 0.0), shapes, rng)
    # Optical frame (x right, y down, z forward): the column ahead, above the camera (not the floor).
    ahead_points = cloud.points[(np.abs(cloud.points[:, 0]) < 0.05) & (cloud.points[:, 1] < 0.0)]
    assert ahead_points[:, 2].min() == pytest.approx(3.0 - TORSO_RADIUS, abs=0.01)


def _ray_circle(angle, centre, radius):
    e = np.array([math.cos(angle), math.sin(angle)])
    c = np.array(centre)
    proj = float(c @ e)
    return proj - math.sqrt(radius**2 - (float(c @ c) - proj**2))


def test_a_lidar_cast_mid_step_finds_the_swinging_foot_between_its_ends():
    world = world_of([ObstacleSpec(Straight((0.0, 0.0), (1.0, 0.0), 0.0, 5.0), shape="person")])
    walk(world, 1.0)
    o = world.obstacles
    before, after = o.feet_before.copy(), o.feet.copy()
    middle = world.shapes_at(world.time - DT / 2)
    np.testing.assert_allclose(middle.leg_centres, (0.5 * (before + after)).reshape(-1, 2))
    np.testing.assert_array_equal(world.shapes_at(world.time).leg_centres, after.reshape(-1, 2))


@pytest.mark.parametrize("env_id", ["mof_env/Office-v0", "mof_env/Crossing-v0", "mof_env/Navigation-v0"])
def test_general_scenarios_walk_persons_past_a_realistic_lidar(env_id):
    env = gym.make(env_id, terminate_on_collision=False)
    _, info = env.reset(seed=3)
    assert env.unwrapped.config.lidar.model == "realistic"
    truth = info["truth"]
    assert truth.is_person.any() and not (truth.is_person & truth.is_box).any()
    assert truth.feet.shape == (int(truth.is_person.sum()), 2, 2)
    discs = gym.make(env_id, scenario_params={"walkers": "discs"}, lidar={"model": "clean"})
    _, info = discs.reset(seed=3)
    assert not info["truth"].is_person.any() and discs.unwrapped.config.lidar.model == "clean"


def test_paper_cases_keep_the_disc_and_crowdnav_its_discs_and_both_have_a_person_variant():
    case = gym.make("mof_env/PaperCrossing-v0")
    _, info = case.reset(seed=0)
    assert not info["truth"].is_person.any() and info["truth"].radii.tolist() == [0.35]
    assert case.unwrapped.config.lidar.model == "clean"
    person = gym.make("mof_env/PaperCrossing-v0", scenario_params={"shape": "person"})
    _, info = person.reset(seed=0)
    assert info["truth"].is_person.tolist() == [True] and info["truth"].radii.tolist() == [TORSO_RADIUS]
    crowd = gym.make("mof_env/CrowdNavCircle-v0")
    _, info = crowd.reset(seed=0)
    assert not info["truth"].is_person.any()
    persons = gym.make("mof_env/CrowdNavCircle-v0", scenario_params={"humans": "persons"})
    _, info = persons.reset(seed=0)
    assert info["truth"].is_person.all() and info["truth"].radii.tolist() == [0.3] * 5
    with pytest.raises(ValueError, match=r"scenario_params\.humans.*'persons'"):
        gym.make("mof_env/CrowdNavCircle-v0", scenario_params={"humans": "robots"})
    with pytest.raises(ValueError, match=r"scenario_params\.walkers.*'discs'"):
        gym.make("mof_env/Office-v0", scenario_params={"walkers": "ghosts"})


def test_same_seed_same_persons_episode_bit_for_bit():
    def run():
        env = gym.make("mof_env/Office-v0", terminate_on_collision=False)
        env.reset(seed=5)
        out = []
        for k in range(30):
            _, _, _, _, info = env.step(np.array([0.5, math.sin(k)], dtype=np.float32))
            out.append((info["truth"].feet.copy(), info["scan"].ranges.copy()))
        return out

    for (feet_a, scan_a), (feet_b, scan_b) in zip(run(), run()):
        np.testing.assert_array_equal(feet_a, feet_b)
        np.testing.assert_array_equal(scan_a, scan_b)


def test_rendering_draws_the_legs():
    env = gym.make("mof_env/PaperCrossing-v0", render_mode="rgb_array", scenario_params={"shape": "person"})
    env.reset(seed=0)
    for _ in range(20):
        env.step(np.zeros(2, dtype=np.float32))
    frame = env.unwrapped._frame()
    image = env.render()
    shapes = frame["shapes"]
    assert shapes.has_legs and shapes.leg_centres.shape == (2, 2)
    # The room's bounds fill 640 px / 1.04, y up, about the room's centre; each leg's centre pixel is filled.
    xmin, ymin, xmax, ymax = frame["map"].bounds
    scale = 640 / (max(xmax - xmin, ymax - ymin) * 1.04)
    for x, y in shapes.leg_centres:
        col = round(320 + (x - (xmin + xmax) / 2) * scale)
        row = round(320 - (y - (ymin + ymax) / 2) * scale)
        assert tuple(image[row, col]) == (40, 90, 200)
