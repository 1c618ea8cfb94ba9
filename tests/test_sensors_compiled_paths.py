"""The sensors' loop kernels (compiled by numba when it is installed) give exactly what their array versions give."""

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from mof_env.behaviours import Arc, RandomWaypoints, Script, Straight, Timeline
from mof_env.camera import (
    CameraConfig,
    DepthCamera,
    cloud_points_arrays,
    cloud_points_loop,
    visible_pixels_arrays,
    visible_pixels_loop,
)
from mof_env.maps import StaticMap
from mof_env.obstacles import DynamicShapes
from mof_env.raycasting import RayCaster, cast_arrays, cast_loop

ROOM = StaticMap.rectangle(-5.0, -4.0, 6.0, 4.0)


def _plain(kernel):
    """The kernel's Python source run as plain Python (numba keeps it as ``py_func``)."""
    return getattr(kernel, "py_func", kernel)


def _scene(rng, n_circles, n_boxes):
    c = rng.uniform(-4.0, 4.0, (n_circles, 2))
    b = rng.uniform(-4.0, 4.0, (n_boxes, 2))
    return DynamicShapes(
        c, rng.uniform(0.1, 0.6, n_circles), np.arange(n_circles),
        b, rng.uniform(-math.pi, math.pi, n_boxes), rng.uniform(0.1, 0.6, (n_boxes, 2)),
        np.arange(n_circles, n_circles + n_boxes),
    )


def _cast_args(caster, pose, shapes):
    seg = caster.segments
    return (
        pose[0], pose[1], math.cos(pose[2]), math.sin(pose[2]), caster.unit, seg.ax, seg.ay, seg.dx, seg.dy,
        shapes.box_centres, np.cos(shapes.box_headings), np.sin(shapes.box_headings), shapes.box_half_sizes,
        shapes.box_ids.astype(np.intp), shapes.circle_centres, shapes.circle_radii, shapes.circle_ids.astype(np.intp),
    )


def _assert_same(expected, actual):
    for a, b in zip(expected, actual, strict=True):
        assert a.dtype == b.dtype and a.shape == b.shape
        np.testing.assert_array_equal(a, b)


def test_cast_loop_equals_the_array_version_on_random_scenes():
    rng = np.random.default_rng(7)
    angles = np.linspace(-math.pi, math.pi, 90, endpoint=False)
    polygon_map = StaticMap(ROOM.walls, (np.array([[1.0, 1.0], [2.0, 1.0], [1.5, 2.5]]),))
    hits = 0
    for trial in range(60):
        static_map = polygon_map if trial % 2 else ROOM
        caster = RayCaster(static_map, angles if trial % 3 else rng.uniform(-math.pi, math.pi, 40), 8.0)
        shapes = _scene(rng, int(rng.integers(0, 6)), int(rng.integers(0, 6)))
        pose = (float(rng.uniform(-3, 3)), float(rng.uniform(-3, 3)), float(rng.uniform(-math.pi, math.pi)))
        args = _cast_args(caster, pose, shapes)
        expected = cast_arrays(*args)
        _assert_same(expected, cast_loop(*args))
        _assert_same(expected, _plain(cast_loop)(*args))
        static, dynamic, ids = cast_arrays(*args, with_ids=False)
        _assert_same(expected[:2], (static, dynamic))
        assert ids is None
        hits += int(np.isfinite(expected[1]).sum())
    assert hits > 500  # the scenes put obstacles in the beams' way, not only walls


def test_cast_loop_handles_parallel_beams_grazing_circles_and_no_shapes():
    # Beams along the walls of the room (parallel, denominator 0) and one grazing a circle's edge.
    caster = RayCaster(ROOM, np.array([0.0, math.pi / 2, math.pi, -math.pi / 2]), 20.0)
    grazing = DynamicShapes(
        np.array([[2.0, 0.5]]), np.array([0.5]), np.array([0]),
        np.zeros((0, 2)), np.zeros(0), np.zeros((0, 2)), np.zeros(0, dtype=int),
    )
    empty = _scene(np.random.default_rng(0), 0, 0)
    for pose, shapes in (((0.0, -4.0, 0.0), grazing), ((0.0, 0.0, 0.0), grazing), ((1.0, 1.0, 0.3), empty)):
        args = _cast_args(caster, pose, shapes)
        expected = cast_arrays(*args)
        _assert_same(expected, cast_loop(*args))
    static, dynamic, ids = cast_loop(*_cast_args(caster, (0.0, 0.0, 0.0), grazing))
    np.testing.assert_allclose(static, [6.0, 4.0, 5.0, 4.0])
    assert dynamic[0] == pytest.approx(2.0) and ids[0] == 0  # tangent at (2, 0): touches the circle


def _camera_inputs(rng, frame):
    config = CameraConfig(enabled=True, frame=frame, include_floor=bool(rng.integers(0, 2)), width=40, height=9)
    camera = DepthCamera(config, ROOM, rng.uniform(0.2, 2.0, 12))
    shapes = _scene(rng, 6, 6)
    pose = (float(rng.uniform(-3, 3)), float(rng.uniform(-3, 3)), float(rng.uniform(-math.pi, math.pi)))
    static, dynamic, ids = camera.caster.cast(pose, shapes, with_ids=True)
    pixel_args = (
        static, dynamic, ids, camera.cos_bearing, camera.z_slope, camera.heights, config.mount[2],
        config.wall_height, camera.floor_depth, camera.depth_min, camera.depth_max,
    )
    return camera, pixel_args


@pytest.mark.parametrize("frame", ["optical", "body"])
def test_pixel_and_point_loops_equal_their_array_versions(frame):
    rng = np.random.default_rng(3)
    on_obstacles = 0
    for _ in range(30):
        camera, pixel_args = _camera_inputs(rng, frame)
        expected = visible_pixels_arrays(*pixel_args)
        _assert_same(expected, visible_pixels_loop(*pixel_args))
        _assert_same(expected, _plain(visible_pixels_loop)(*pixel_args))
        on_obstacles += int((pixel_args[2][expected[2]] >= 0).sum())
        x, rows, cols = expected
        for noise, std in ((rng.standard_normal(len(x)), 0.01), (np.zeros(0), 0.0)):
            point_args = (x, noise, std, rows, cols, camera.y_slope, camera.z_slope, frame == "optical")
            points = cloud_points_arrays(*point_args)
            _assert_same((points,), (cloud_points_loop(*point_args),))
            _assert_same((points,), (_plain(cloud_points_loop)(*point_args),))
    assert on_obstacles > 100


def test_timeline_state_is_the_same_for_any_order_of_queries():
    rng = np.random.default_rng(5)
    behaviours = [
        Straight((0.0, 0.0), (1.0, 0.5), start_time=1.0, stop_time=4.0),
        Arc((1.0, 1.0), 2.0, 0.3, -0.8, start_time=0.5, duration=3.0),
        Script((2.0, 0.0), 0.0, ((0.7, 1.0, 0.0), (0.4, 0.0, 0.0), (1.1, 0.8, math.pi))),
        RandomWaypoints((-4.0, -3.0, 5.0, 3.0)),
    ]
    legs = [b.legs(rng, 20.0, ROOM, 0.35) for b in behaviours]
    walking = Timeline.from_legs(legs)
    times = np.cumsum(rng.uniform(0.0, 0.3, 120))
    times[::7] -= 0.5  # some queries go back in time, as sensor stamps inside a physics step do
    for t in times:
        expected = Timeline.from_legs(legs).state(float(t))  # a fresh timeline searches from its first legs
        for a, b in zip(expected, walking.state(float(t)), strict=True):
            np.testing.assert_array_equal(a, b)


_SENSOR_TRACE = """
import hashlib, json, numpy as np, gymnasium as gym, mof_env
from detector.compile import COMPILED
env = gym.make("mof_env/Crossing-v0", camera={"enabled": True}, terminate_on_collision=False).unwrapped
digest = hashlib.sha256()

def recorded(sensor_method, field):
    def call(*args):
        out = sensor_method(*args)
        digest.update(getattr(out, field).tobytes())
        return out
    return call

for seed in (0, 1):
    env.reset(seed=seed)
    ep = env._episode
    ep.lidar.scan = recorded(ep.lidar.scan, "ranges")
    ep.camera.capture = recorded(ep.camera.capture, "points")
    rng = np.random.default_rng(seed)
    for _ in range(40):
        env.step(rng.uniform(-1, 1, 2).astype(np.float32))
    digest.update(np.asarray(ep.world.pose).tobytes())
print(json.dumps({"compiled": COMPILED, "digest": digest.hexdigest()}))
"""


def test_scans_and_clouds_are_the_same_with_and_without_numba():
    """One episode's sensor data in two interpreters, the second with MOF_NO_NUMBA=1, bit for bit."""
    results = []
    for disable in (False, True):
        env = {k: v for k, v in os.environ.items() if k != "MOF_NO_NUMBA"}
        if disable:
            env["MOF_NO_NUMBA"] = "1"
        out = subprocess.run([sys.executable, "-c", _SENSOR_TRACE], capture_output=True, text=True, env=env, check=True)
        results.append(json.loads(out.stdout.strip().splitlines()[-1]))
    assert results[1]["compiled"] is False
    assert results[0]["digest"] == results[1]["digest"]
