"""Lidar scans, depth-camera clouds and odometry against hand-built scenes."""

import math

import numpy as np
import pytest

from mof_env.camera import CameraConfig, DepthCamera
from mof_env.geometry import compose, relative
from mof_env.lidar import Lidar, LidarConfig
from mof_env.maps import StaticMap
from mof_env.obstacles import DynamicShapes
from mof_env.odometry import Odometry, OdometryConfig

ROOM = StaticMap.rectangle(-4.0, -3.0, 6.0, 3.0)


def _circles(*circles):
    c = np.array(circles, dtype=float).reshape(-1, 3)
    none = np.zeros((0, 2))
    return DynamicShapes(c[:, :2], c[:, 2], np.arange(len(c)), none, np.zeros(0), none, np.zeros(0, dtype=int))


def test_rplidar_defaults():
    c = LidarConfig()
    assert (c.n_beams, c.range_min, c.range_max, c.rate) == (360, 0.15, 8.0, 11.0)
    assert c.angle_increment == pytest.approx(2 * math.pi / 360) and c.full_circle


def test_noiseless_scan_matches_the_room_and_range_limits_give_inf():
    lidar = Lidar(LidarConfig(noise_std=0.0, range_max=6.2), ROOM)
    scan = lidar.scan(0.5, (0.0, 0.0, 0.0), _circles(), np.random.default_rng(0))
    a = scan.angle_min + scan.angle_increment * np.arange(360)
    forward = np.abs(a) < math.radians(20)
    expected = 6.0 / np.cos(a[forward])
    expected[expected > 6.2] = np.inf
    assert np.isfinite(expected).sum() > 20 and np.isinf(expected).sum() > 5
    np.testing.assert_allclose(scan.ranges[forward], expected)
    left = np.argmin(np.abs(a - math.pi / 2))
    assert scan.ranges[left] == pytest.approx(3.0)
    assert scan.stamp == 0.5


def test_objects_closer_than_range_min_are_no_return():
    lidar = Lidar(LidarConfig(noise_std=0.0, range_min=0.5), ROOM)
    scan = lidar.scan(0.0, (0.0, 0.0, 0.0), _circles((0.6, 0.0, 0.3)), np.random.default_rng(0))
    assert np.isinf(scan.ranges[180])  # beam 180 points along +x: 0.3 m < range_min


def test_mounting_pose_moves_the_scan_origin():
    mount = (0.5, 0.0, math.pi / 2)
    lidar = Lidar(LidarConfig(noise_std=0.0, mount=mount), ROOM)
    pose = compose((1.0, 0.0, 0.0), mount)  # robot at (1, 0) facing +x; sensor at (1.5, 0) facing +y
    scan = lidar.scan(0.0, pose, _circles(), np.random.default_rng(0))
    assert scan.ranges[180] == pytest.approx(3.0)  # sensor forward = map +y
    assert scan.ranges[90] == pytest.approx(6.0 - 1.5)  # sensor right = map +x


def test_noise_and_dropouts_have_the_configured_statistics():
    lidar = Lidar(LidarConfig(noise_std=0.05, dropout=0.2, range_max=20.0), StaticMap.rectangle(-2, -2, 2, 2))
    rng = np.random.default_rng(1)
    clean = Lidar(LidarConfig(noise_std=0.0, range_max=20.0), StaticMap.rectangle(-2, -2, 2, 2))
    truth = clean.scan(0.0, (0.0, 0.0, 0.0), _circles(), rng).ranges
    errors, dropped = [], []
    for _ in range(50):
        r = lidar.scan(0.0, (0.0, 0.0, 0.0), _circles(), rng).ranges
        dropped.append(np.isinf(r).mean())
        errors.append((r - truth)[np.isfinite(r)])
    e = np.concatenate(errors)
    assert np.std(e) == pytest.approx(0.05, rel=0.05) and abs(np.mean(e)) < 0.005
    assert np.mean(dropped) == pytest.approx(0.2, abs=0.02)


def test_lidar_config_rejects_bad_values():
    with pytest.raises(ValueError, match="lidar.range_max"):
        LidarConfig(range_min=5.0, range_max=4.0)
    with pytest.raises(ValueError, match="lidar.dropout"):
        LidarConfig(dropout=1.5)
    with pytest.raises(ValueError, match="lidar.mount"):
        LidarConfig(mount=(0.0, 0.0))
    with pytest.raises(ValueError, match=r"lidar.sweep_slices must lie in \[1, 100000\]"):
        LidarConfig(rotating=True, sweep_slices=0)
    with pytest.raises(TypeError, match="lidar.rotating must be a bool"):
        LidarConfig(rotating=1)


def _swept(lidar, stamp, pose_at, shapes_at):
    """A rotating lidar's scan: each slice cast from ``pose_at(t)`` among ``shapes_at(t)`` at its time t."""
    sweep = lidar.sweep(stamp, pose_at(stamp))
    for t in sweep.times:
        lidar.cast_slice(sweep, pose_at(t), shapes_at(t))
    return lidar.finish(sweep, np.random.default_rng(0))


def _ray_circle(angles, centre, radius):
    """Range from the origin along each angle to the circle (+inf where the ray misses)."""
    proj = centre[0] * np.cos(angles) + centre[1] * np.sin(angles)
    disc = radius**2 - (centre @ centre - proj**2)
    with np.errstate(invalid="ignore"):
        return np.where((disc >= 0) & (proj > 0), proj - np.sqrt(disc), np.inf)


def test_a_rotating_lidar_takes_each_beam_when_its_turn_comes():
    config = LidarConfig(noise_std=0.0, range_max=20.0, rotating=True, sweep_slices=360)
    lidar, stamp, speed = Lidar(config, ROOM), 0.2, 4.0
    centre_at = lambda t: np.array([3.0, -1.0 + speed * t])  # noqa: E731  (crosses beam 180, +x, at ~0.245 s)
    scan = _swept(lidar, stamp, lambda t: (0.0, 0.0, 0.0), lambda t: _circles((*centre_at(t), 0.3)))
    dt = config.angle_increment / (2 * math.pi * config.rate)
    assert scan.stamp == stamp and scan.time_increment == pytest.approx(1 / (360 * 11.0))
    np.testing.assert_allclose(lidar.slice_times(stamp), stamp + dt * np.arange(360), rtol=0, atol=1e-15)
    angles = config.angles
    expected = np.array([_ray_circle(angles[i : i + 1], centre_at(stamp + i * dt), 0.3)[0] for i in range(360)])
    hit = np.isfinite(expected)
    assert 8 <= hit.sum() <= 14
    np.testing.assert_allclose(scan.ranges[hit], expected[hit], rtol=1e-12)
    at_once = lidar.caster.cast((0.0, 0.0, 0.0), _circles((*centre_at(stamp), 0.3)))[1]
    np.testing.assert_allclose(at_once, _ray_circle(angles, centre_at(stamp), 0.3), rtol=1e-12)
    assert (np.isfinite(at_once) != hit).sum() >= 4  # at the stamp the circle was 0.18 m further back


def test_a_rotating_lidar_on_a_moving_robot_sees_the_walls_from_each_slices_pose():
    speed, stamp = 1.0, 0.5
    pose_at = lambda t: (speed * t, 0.0, 0.0)  # noqa: E731  (toward the wall at x = 6)
    exact = Lidar(LidarConfig(noise_std=0.0, rotating=True, sweep_slices=360), ROOM)
    scan = _swept(exact, stamp, pose_at, lambda t: _circles())
    dt = scan.time_increment
    assert scan.pose == pose_at(stamp)
    assert scan.ranges[180] == pytest.approx(6.0 - speed * (stamp + 180 * dt), abs=1e-12)  # forward
    assert scan.ranges[0] == pytest.approx(4.0 + speed * stamp, abs=1e-12)  # backward, the first beam
    sliced = Lidar(LidarConfig(noise_std=0.0, rotating=True), ROOM)  # 24 slices of 15 beams
    assert sliced.slices[12] == (180, 195)
    scan = _swept(sliced, stamp, pose_at, lambda t: _circles())
    assert scan.ranges[180] == pytest.approx(6.0 - speed * (stamp + 187 * dt), abs=1e-12)  # the slice's middle beam
    sweep = sliced.sweep(stamp, pose_at(stamp))
    with pytest.raises(RuntimeError, match="24 slices left to cast"):
        sliced.finish(sweep, np.random.default_rng(0))


def test_a_sweep_has_at_most_one_slice_per_beam():
    assert LidarConfig(n_beams=16).slices == ((0, 16),)  # not rotating: one slice, whatever sweep_slices says
    assert LidarConfig(n_beams=16, rotating=True).slices == tuple((i, i + 1) for i in range(16))


def test_a_still_rotating_lidar_gives_the_instant_scan():
    shapes = _circles((2.0, 1.0, 0.4), (-1.5, -2.0, 0.3))
    instant = Lidar(LidarConfig(noise_std=0.02), ROOM).scan(0.3, (0.5, 0.2, 0.4), shapes, np.random.default_rng(3))
    rotating = Lidar(LidarConfig(noise_std=0.02, rotating=True, sweep_slices=7), ROOM)
    sweep = rotating.sweep(0.3, (0.5, 0.2, 0.4))
    while not sweep.complete:
        rotating.cast_slice(sweep, (0.5, 0.2, 0.4), shapes)
    assert np.array_equal(rotating.finish(sweep, np.random.default_rng(3)).ranges, instant.ranges)


_F32_TOL = 1e-6  # clouds are float32, as depth cameras publish them: ~2e-7 m resolution at 3 m


def _camera(**kw):
    config = CameraConfig(enabled=True, noise_std=0.0, **kw)
    return config, DepthCamera(config, StaticMap.rectangle(-10, -10, 3.0, 10), np.array([0.5]))


def test_camera_sees_the_wall_at_its_depth_and_the_floor_below():
    config, camera = _camera(frame="body", mount=(0.0, 0.0, 0.4, 0.0), include_floor=True)
    cloud = camera.capture(0.0, (0.0, 0.0, 0.0), _circles(), np.random.default_rng(0))
    assert cloud.points.dtype == np.float32
    x, y, z = cloud.points.T
    wall = np.isclose(x, 3.0)
    floor = np.isclose(z, -0.4)
    assert wall.sum() > 0 and floor.sum() > 0 and np.all(wall | floor)
    assert np.all(np.abs(np.arctan2(y, x)) <= config.fov_horizontal / 2 + _F32_TOL)
    # Floor points lie in front of the wall; wall points span the heights the vertical FOV allows.
    assert x[floor].max() <= 3.0 + _F32_TOL
    assert z[wall].max() == pytest.approx(3.0 * math.tan(config.fov_vertical / 2) * (1 - 1 / config.height), rel=0.05)


def test_camera_points_on_an_obstacle_stop_at_its_height():
    config, camera = _camera(frame="body", mount=(0.0, 0.0, 0.3, 0.0), include_floor=False)
    cloud = camera.capture(0.0, (0.0, 0.0, 0.0), _circles((1.5, 0.0, 0.35)), np.random.default_rng(0))
    x, y, z = cloud.points.T
    on_obstacle = x < 2.0
    assert on_obstacle.any()
    assert z[on_obstacle].max() <= 0.5 - 0.3 + _F32_TOL and z[on_obstacle].min() >= -0.3 - _F32_TOL
    r = np.hypot(x[on_obstacle] - 1.5, y[on_obstacle])
    np.testing.assert_allclose(r, 0.35, atol=_F32_TOL)
    above = z > 0.2 + _F32_TOL
    assert np.allclose(x[above], 3.0)  # rays over the obstacle reach the wall


def test_optical_frame_is_z_forward_x_right_y_down():
    _, body_cam = _camera(frame="body")
    _, optical_cam = _camera(frame="optical")
    shapes = _circles((1.5, 0.5, 0.35))
    body = body_cam.capture(0.0, (0.0, 0.0, 0.0), shapes, np.random.default_rng(0)).points
    optical = optical_cam.capture(0.0, (0.0, 0.0, 0.0), shapes, np.random.default_rng(0)).points
    np.testing.assert_allclose(optical, np.column_stack((-body[:, 1], -body[:, 2], body[:, 0])))


def test_camera_depth_noise_grows_with_depth():
    config = CameraConfig(enabled=True, noise_std=0.01, frame="body", include_floor=False)
    camera = DepthCamera(config, StaticMap.rectangle(-10, -10, 4.0, 10), np.zeros(0))
    x = camera.capture(0.0, (0.0, 0.0, 0.0), _circles(), np.random.default_rng(3)).points[:, 0]
    assert np.std(x - 4.0) == pytest.approx(0.01 * 16.0, rel=0.1)


def test_seeded_noisy_frames_are_reproducible_and_differ_between_seeds():
    config = CameraConfig(enabled=True, noise_std=0.01, frame="body")

    def frames(seed):
        camera = DepthCamera(config, StaticMap.rectangle(-5, -5, 3.0, 5), np.array([0.5]))
        rng = np.random.default_rng(seed)
        return [camera.capture(0.1 * k, (0.0, 0.0, 0.0), _circles((1.5, 0.2, 0.3)), rng).points for k in range(20)]

    a, b, c = frames(5), frames(5), frames(6)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert not any(np.array_equal(x, y) for x, y in zip(a, c))


def test_odometry_without_drift_is_the_motion_since_the_start():
    start = (1.0, 2.0, 0.5)
    odom = Odometry(OdometryConfig(), start)
    a, b = start, (2.0, 2.5, 0.9)
    odom.update(a, b, np.random.default_rng(0))
    np.testing.assert_allclose(odom.pose, relative(start, b), atol=1e-12)
    np.testing.assert_allclose(odom.pose_at(0.0), (0.0, 0.0, 0.0), atol=1e-12)


def test_odometry_drift_accumulates_and_follows_the_seed():
    def run(seed):
        odom = Odometry(OdometryConfig(translation_noise=0.05, yaw_drift=0.02), (0.0, 0.0, 0.0))
        rng = np.random.default_rng(seed)
        for k in range(200):
            odom.update((0.05 * k, 0.0, 0.0), (0.05 * (k + 1), 0.0, 0.0), rng)
        return odom.pose

    a, b, c = run(1), run(1), run(2)
    assert a == b and a != c
    assert 0.0 < math.hypot(a[0] - 10.0, a[1]) < 2.0


def _drive(config, step, seed, distance=10.0, turn=0.0):
    """Odometry's final pose after driving ``distance`` m straight (turning ``turn`` rad) in steps of ``step`` m."""
    rng = np.random.default_rng(seed)
    odom = Odometry(config, (0.0, 0.0, 0.0), rng)
    n = round(distance / step) if distance else 100
    for k in range(n):
        before = (step * k, 0.0, turn * k / n)
        odom.update(before, (step * (k + 1), 0.0, turn * (k + 1) / n), rng)
    return odom.pose


@pytest.mark.parametrize("field, measure, expected", [
    ("translation_noise", lambda pose: pose[0] - 10.0, 0.05 * math.sqrt(10.0)),
    ("yaw_drift", lambda pose: pose[2], 0.05 * math.sqrt(10.0)),
])
def test_odometry_random_walks_grow_with_the_root_of_the_distance_whatever_the_step(field, measure, expected):
    config = OdometryConfig(**{field: 0.05})
    for step in (0.01, 0.1):
        errors = [measure(_drive(config, step, seed)) for seed in range(300)]
        assert abs(np.mean(errors)) < 0.25 * expected
        assert np.std(errors) == pytest.approx(expected, rel=0.15)


def test_odometry_heading_error_grows_with_the_root_of_the_angle_turned():
    config = OdometryConfig(rotation_noise=0.05)
    errors = [_drive(config, 1.0, seed, distance=0.0, turn=4.0)[2] - 4.0 for seed in range(300)]
    assert np.std(errors) == pytest.approx(0.05 * 2.0, rel=0.15)


def test_odometry_scale_error_is_drawn_once_per_episode():
    config = OdometryConfig(scale_error=0.02)
    scales = []
    for seed in range(300):
        rng = np.random.default_rng(seed)
        odom = Odometry(config, (0.0, 0.0, 0.0), rng)
        for k in range(100):
            odom.update((0.1 * k, 0.0, 0.0), (0.1 * (k + 1), 0.0, 0.0), rng)
        assert odom.pose[0] == pytest.approx(10.0 * odom.scale)
        scales.append(odom.scale)
    assert np.std(scales) == pytest.approx(0.02, rel=0.15)
    with pytest.raises(ValueError, match="random generator"):
        Odometry(config, (0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="odometry.scale_error"):
        OdometryConfig(scale_error=-0.1)


def test_the_realistic_odometry_is_centimetres_and_degrees_off_after_ten_metres():
    poses = [_drive(OdometryConfig.realistic(), 0.02, seed) for seed in range(100)]
    position = np.median([math.hypot(x - 10.0, y) for x, y, _ in poses])
    heading = np.median([abs(yaw) for _, _, yaw in poses])
    assert 0.03 < position < 0.3 and math.radians(0.5) < heading < math.radians(5.0)
