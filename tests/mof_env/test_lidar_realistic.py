"""The realistic lidar against analytic geometry and the failure model, and its preset against the real recordings."""

import math
from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest

import mof_env  # noqa: F401  (registers the ids)
from benchmarks.lidar_statistics import leg_returns, scan_statistics, simulated_scans, topic_rows
from mof_env.behaviours import Straight
from mof_env.lidar import OBSTACLE, PERSON, WALL, Lidar, LidarConfig, hit_surfaces_arrays, hit_surfaces_loop
from mof_env.lidar_faults import SURFACES, LidarFaults, SceneSurfaces
from mof_env.maps import StaticMap
from mof_env.obstacles import DynamicShapes, ObstacleSpec, Obstacles
from mof_env.raycasting import RayCaster
from tests.conftest import real_scan

ROOM = StaticMap.rectangle(-3.0, -3.0, 3.0, 3.0)
ORIGIN = (0.0, 0.0, 0.0)
LEG_TRACKER = "leg_tracker_demo_stationary_simple_environment.bag"
OBSTACLE_DETECTOR = "obstacle_detector_scans_demo.bag"


def shapes_of(specs, room=ROOM):
    obstacles = Obstacles(specs, None, np.random.default_rng(0), 10.0, room, 0.05, 0.3)
    positions, _, headings = obstacles.state(0.0)
    return obstacles.shapes(positions, headings)


def standing(x, y, shape="circle", radius=None):
    return ObstacleSpec(Straight((x, y), (0.0, 0.0), 0.0, 1.0), shape=shape, radius=radius)


def _surfaces(surfaces, shapes, pose=ORIGIN, room=ROOM, n_beams=360):
    """Cosines of incidence and kinds per beam, from the ray casting of ``shapes`` seen at ``pose``."""
    caster = RayCaster(room, LidarConfig(n_beams=n_beams).angles, 8.0)
    cut = shapes.cut_at(0.3)
    indexed = DynamicShapes(cut.circle_centres, cut.circle_radii, np.arange(len(cut.circle_radii)), cut.box_centres,
                            cut.box_headings, cut.box_half_sizes, -2 - np.arange(len(cut.box_ids)))
    static, dynamic, hit = caster.cast(pose, indexed, with_ids=True)
    cosine, kind = surfaces(pose[0], pose[1], caster.directions(pose[2]), static, dynamic, hit, cut.circle_centres,
                            cut.circle_radii, cut.circle_persons(), True)
    return static, dynamic, cosine, kind


@pytest.mark.parametrize("surfaces", [hit_surfaces_arrays, hit_surfaces_loop])
def test_incidence_on_walls_and_circles_is_the_geometry_s(surfaces):
    angles = LidarConfig().angles
    static, dynamic, cosine, kind = _surfaces(surfaces, shapes_of([standing(2.0, 0.0, radius=0.5)]))
    on_disc = dynamic < static
    # The disc: a beam at angle a passes 2 sin(a) from its centre, so sin(incidence) = 2 sin(a) / 0.5.
    expected = np.sqrt(np.clip(1.0 - (2.0 * np.sin(angles[on_disc]) / 0.5) ** 2, 0.0, 1.0))
    np.testing.assert_allclose(cosine[on_disc], expected, atol=1e-9)
    assert (kind[on_disc] == OBSTACLE).all() and (kind[~on_disc] == WALL).all()
    # The walls of the square: incidence |a| on x = 3, away from the corners (where neighbours share no wall).
    wall = ~on_disc & (np.abs(angles) < math.radians(40)) & (np.abs(angles) > math.radians(20))
    np.testing.assert_allclose(cosine[wall], np.cos(angles[wall]), atol=1e-9)
    behind = np.abs(np.abs(angles) - math.pi) < math.radians(40)
    np.testing.assert_allclose(cosine[behind], np.abs(np.cos(angles[behind])), atol=1e-9)


def test_the_compiled_and_the_array_surfaces_agree_bit_for_bit():
    rng = np.random.default_rng(3)
    for _ in range(20):
        specs = [standing(*rng.uniform(-2.0, 2.0, 2), shape=str(rng.choice(["circle", "box", "person"])))
                 for _ in range(4)]
        shapes = shapes_of(specs)
        pose = (float(rng.uniform(-0.5, 0.5)), float(rng.uniform(-0.5, 0.5)), float(rng.uniform(-3, 3)))
        arrays = _surfaces(hit_surfaces_arrays, shapes, pose)
        loop = _surfaces(hit_surfaces_loop, shapes, pose)
        for a, b in zip(arrays, loop):
            np.testing.assert_array_equal(a, b)


def test_legs_are_persons_surfaces():
    person = ObstacleSpec(Straight((2.0, 0.0), (0.0, 1.0), 0.0, 1.0), shape="person")
    lidar = Lidar(LidarConfig(model="realistic", noise_std=0.0), ROOM)
    cut = shapes_of([person]).cut_at(0.3)
    _, dynamic, _, kind = lidar._cast_surfaces(lidar.caster, ORIGIN, cut, True)
    assert np.isfinite(dynamic).any() and (kind[np.isfinite(dynamic)] == PERSON).all()


def test_returns_are_dropped_as_often_as_the_failure_model_says():
    room = StaticMap.rectangle(-7.0, -7.0, 7.0, 7.0)  # concrete walls 7-8 m away: about two returns in three
    faults = LidarFaults(mixed_probability=0.0, resolution=0.0)
    config = LidarConfig(model="realistic", noise_std=0.0, faults=faults, surfaces=SceneSurfaces(walls="concrete"))
    lidar = Lidar(config, room)
    rng = np.random.default_rng(4)
    empty = shapes_of([], room)
    scans = np.array([lidar.scan(0.0, ORIGIN, empty, rng).ranges for _ in range(400)])
    exact, _, _ = RayCaster(room, config.angles, config.range_max).cast(ORIGIN, empty)
    in_range = exact <= config.range_max
    incidence = np.abs(_wall_angle(config.angles))
    concrete = SURFACES["concrete"]
    expected = faults.return_probability(exact, incidence, np.full(exact.shape, concrete.reflectivity),
                                         np.zeros(exact.shape))
    returned = np.isfinite(scans).mean(axis=0)
    sigma = np.sqrt(expected * (1 - expected) / len(scans))
    assert (np.abs(returned - expected)[in_range] <= 4 * sigma[in_range] + 2 / len(scans)).all()
    assert 0.3 < returned[in_range].min() and returned[in_range].max() < 0.9  # the model drops beams here
    assert not np.isfinite(scans[:, ~in_range]).any()
    np.testing.assert_array_equal(scans[np.isfinite(scans)], np.broadcast_to(exact, scans.shape)[np.isfinite(scans)])


def _wall_angle(angles):
    """Incidence on the square room's walls from its centre: the beam's angle off the nearest wall's normal."""
    return (angles + math.pi / 4) % (math.pi / 2) - math.pi / 4


def test_mixed_returns_appear_only_at_an_object_s_edges_between_its_range_and_the_wall_s():
    faults = LidarFaults(mixed_probability=1.0, detection_range=1000.0, resolution=0.0)
    shapes = shapes_of([standing(1.5, 0.0)])
    config = LidarConfig(noise_std=0.0, n_beams=720)
    exact = Lidar(config, ROOM).scan(0.0, ORIGIN, shapes, np.random.default_rng(0)).ranges
    ranges = Lidar(LidarConfig(noise_std=0.0, n_beams=720, model="realistic", faults=faults), ROOM).scan(
        0.0, ORIGIN, shapes, np.random.default_rng(0)).ranges
    changed = np.flatnonzero(ranges != exact)
    on_disc = np.flatnonzero(exact < 1.5)
    # The first wall beam on each side of the disc, and nothing else.
    assert changed.tolist() == [on_disc[0] - 1, on_disc[-1] + 1]
    for beam in changed:
        assert exact[on_disc].min() - 1e-9 <= ranges[beam] <= exact[beam]
        assert ranges[beam] > exact[on_disc].max() - 1e-9


def test_ranges_are_quantised_and_invalid_beams_encoded_as_the_driver_does():
    room = StaticMap.rectangle(-10.0, -10.0, 10.0, 10.0)
    rng = np.random.default_rng(1)
    for code, check in (("inf", np.isinf), ("nan", np.isnan), ("zero", lambda r: r == 0.0),
                        ("max", lambda r: r == pytest.approx(8.001))):
        config = LidarConfig(model="realistic", faults=LidarFaults(no_return=code))
        ranges = Lidar(config, room).scan(0.0, ORIGIN, shapes_of([standing(2.0, 0.0)], room), rng).ranges
        valid = (ranges >= config.range_min) & (ranges <= config.range_max)
        assert valid.any() and (~valid).any()  # the walls lie beyond 8 m, the disc within
        assert all(check(r) for r in ranges[~valid])
        np.testing.assert_allclose(ranges[valid] / 0.001, np.round(ranges[valid] / 0.001), atol=1e-6)


@pytest.mark.parametrize("code", ["nan", "zero", "max", "inf"])
def test_the_detector_takes_every_encoding_as_no_return(code):
    env = gym.make("mof_env/PaperCrossing-v0", lidar={"model": "realistic", "faults": {"no_return": code}},
                   camera={"enabled": False}, scenario_params={"distance": 2.0})
    env.reset(seed=0)
    found = []
    for _ in range(40):
        _, _, _, _, info = env.step(np.zeros(2, dtype=np.float32))
        detections = info["detections"]
        assert np.isfinite(detections.positions).all()
        found.append(len(detections))
    ranges = info["scan"].ranges
    assert (~((ranges >= 0.15) & (ranges <= 8.0))).any()  # invalid beams were there
    assert sum(found) > 10  # and the disc crossing 2 m ahead was still detected


@pytest.mark.parametrize("code", ["nan", "zero", "max", "inf"])
def test_the_lidar_observation_takes_every_encoding_as_no_return(code):
    room = {"n_obstacles": 0, "start": (0.0, 0.0), "goal": (2.0, 1.0), "width": 30.0, "height": 30.0}
    env = gym.make("mof_env/Navigation-v0", scenario_params=room, observation={"type": "lidar", "lidar_downsample": 1},
                   lidar={"faults": {"no_return": code}})
    obs, info = env.reset(seed=0)
    ranges = info["scan"].ranges
    assert not ((ranges >= 0.15) & (ranges <= 8.0)).any()  # walls 15 m away: no beam returns
    np.testing.assert_array_equal(obs[:360], np.full(360, 8.0, dtype=np.float32))


def test_a_rotating_realistic_lidar_is_the_same_episode_for_the_same_seed():
    def scans():
        env = gym.make("mof_env/Office-v0", lidar={"rotating": True}, terminate_on_collision=False)
        env.reset(seed=2)
        return [env.step(np.array([0.3, 0.2], dtype=np.float32))[4]["scan"].ranges.copy() for _ in range(15)]

    first, again = scans(), scans()
    for a, b in zip(first, again):
        np.testing.assert_array_equal(a, b)
    assert not np.isfinite(np.concatenate(first)).all()


def test_bad_lidar_settings_name_the_field_and_the_valid_values():
    with pytest.raises(ValueError, match=r"lidar\.model.*'clean'.*'realistic'"):
        LidarConfig(model="noisy")
    with pytest.raises(ValueError, match=r"surfaces\.walls.*'concrete'"):
        gym.make("mof_env/Office-v0", lidar={"surfaces": {"walls": "marble"}})
    with pytest.raises(ValueError, match=r"faults\.mixed_probability"):
        gym.make("mof_env/Office-v0", lidar={"faults": {"mixed_probability": 1.5}})
    with pytest.raises(ValueError, match=r"faults\.detection_range"):
        gym.make("mof_env/Office-v0", lidar={"faults": {"detection_range": -1.0}})
    with pytest.raises(ValueError, match=r"unknown LidarFaults field\(s\) \['dropout'\]; valid fields"):
        gym.make("mof_env/Office-v0", lidar={"faults": {"dropout": 0.1}})
    with pytest.raises(ValueError, match=r"lidar\.height"):
        LidarConfig(height=-0.3)
    with pytest.raises(TypeError, match=r"lidar\.faults must be a LidarFaults"):
        LidarConfig(faults="realistic")


@pytest.fixture(scope="module")
def preset_statistics():
    config = LidarConfig.urg_04lx()
    ranges = simulated_scans(config, seconds=20.0)
    return config, ranges


def test_the_urg_04lx_preset_reproduces_the_recordings_statistics(preset_statistics):
    """Tolerances: quantum exact; isolated returns within 0.01 of the recordings'; mixed returns per jump within
    0.03 of their mean; the leg-beam median within the leg recording's quartiles; invalid beams as NaN."""
    config, ranges = preset_statistics
    real = topic_rows(real_scan(LEG_TRACKER)) + topic_rows(real_scan(OBSTACLE_DETECTOR))
    sim = scan_statistics(ranges, config.range_min, config.range_max)
    assert sim["quantum_mm"] == pytest.approx(1.0, abs=1e-6)
    assert all(r["quantum_mm"] == pytest.approx(1.0, abs=0.01) for r in real)
    assert abs(sim["isolated"] - max(r["isolated"] for r in real)) <= 0.01
    mixed = np.mean([r["mixed_per_jump"] for r in real])
    assert abs(sim["mixed_per_jump"] - mixed) <= 0.03
    legs = next(r for r in real if r["recording"] == LEG_TRACKER)["leg_beams"]
    median = float(np.median(leg_returns(ranges, config.range_min, config.range_max, config.angle_increment)))
    assert legs[0] <= median <= legs[2]
    assert sim["nan"] > 0.0 and sim["inf"] == 0.0 and sim["below_min"] == 0.0
    clean = scan_statistics(simulated_scans(replace(config, model="clean"), seconds=5.0), config.range_min,
                            config.range_max)
    assert clean["nan"] == 0.0 and clean["mixed_per_jump"] < sim["mixed_per_jump"]
