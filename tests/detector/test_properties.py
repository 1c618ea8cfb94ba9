"""Properties of the bank, the cloud projection and the enhancer under any input.

Each raises only ValueError or TypeError, never outputs a non-finite value,
and is left as it was by an input it rejects: its later outputs equal those of
a twin that never saw that input. Compiled and plain paths agree.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from detector import Bank, BankConfig, ConfidenceEnhancer, ConstantConfidence, FrameColumns, MovingObjectArray
from detector.pointcloud import CloudProjection
from tests.scenes import room_walls, scan

DOCUMENTED = (ValueError, TypeError)


def pick(rng: np.random.Generator, options: list) -> object:
    """One of ``options``, which may be of mixed types."""
    return options[int(rng.integers(0, len(options)))]
ROOT = Path(__file__).resolve().parents[2]


# ------------------------------------------------------------------- bank
def random_ranges(rng: np.random.Generator, angles: np.ndarray, t: float) -> object:
    """Ranges of walkers in a room, often corrupted, sometimes of the wrong length, dtype or type."""
    n = angles.shape[0]
    circles = [(2.0 + k, -1.5 + rng.uniform(0.5, 4.0) * t, 0.3) for k in range(int(rng.integers(0, 3)))]
    ranges = scan(angles, circles=circles, walls=room_walls(5.0, 4.0)) + rng.normal(0.0, 0.01, n)
    kind = rng.integers(0, 12)
    if kind == 0:
        ranges[rng.random(n) < 0.2] = pick(rng, [np.nan, np.inf, -np.inf, 0.0, 1e300])
    elif kind == 1:
        ranges[int(rng.integers(0, n))] = -rng.uniform(0.0, 5.0)
    elif kind == 2:
        return ranges[: int(rng.integers(0, n))]
    elif kind == 3:
        return ranges.astype(pick(rng, [np.float16, np.float32, np.int32, np.uint8, np.complex128, np.bool_]))
    elif kind == 4:
        return pick(rng, [None, "ranges", 3.0, {"a": 1}, [[1.0, 2.0]], (r for r in ranges)])
    return ranges


def random_stamp(rng: np.random.Generator, last: float) -> object:
    kind = rng.integers(0, 14)
    if kind == 0:
        return last - rng.uniform(0.0, 1.0)
    if kind == 1:
        return last + pick(rng, [0.0, 1e-9, 5e-324])
    if kind == 2:
        return pick(rng, [np.nan, np.inf, 1e300, "1.0", None, True, np.float32(last + 1)])
    return last + pick(rng, [1 / 11, 0.1, 0.05, 0.3])


def random_poses(rng: np.random.Generator, t: float) -> object:
    pose = (0.5 * t, 0.1 * t, 0.3 * t)
    kind = rng.integers(0, 14)
    if kind == 0:
        return {"map": (pick(rng, [1e308, -1e9, np.nan, np.inf]), 0.0, 0.0)}
    if kind == 1:
        return pick(rng, [[pose], "map", {"map": pose[:2]}, {"sensor": pose}, {3: pose}, {"map": "xyz"}])
    if kind == 2:
        return {"odom": pose}  # map missing: the map frame is left out
    if kind == 3:
        return None
    return {"base_link": (0.0, 0.0, 0.0), "odom": pose, "map": pose}


def finite_output(out: MovingObjectArray) -> bool:
    columns = [getattr(out, name) for name in ("seen_width", "distance", "confidence", "width_old", "positions_old")]
    for name in out.frames:
        frame = out.frame(name)
        columns += [frame.positions, frame.velocities, frame.closest_points]
    confidence_ok = ((out.confidence >= 0.0) & (out.confidence <= 1.0)).all()
    return bool(confidence_ok and math.isfinite(out.stamp) and all(np.isfinite(c).all() for c in columns))


def make_bank(n: int, full: bool, size: int | None, constant: bool, track_layer: bool = False) -> Bank:
    """A bank of Algorithm 1 (whose loops numba compiles), or of the track layer."""
    fov = 2 * math.pi if full else 1.5 * math.pi
    layer = {} if track_layer else {"track_layer": None}
    return Bank(BankConfig.lidar(bank_size=size, rate_messages=8, **layer), angle_min=-fov / 2, angle_increment=fov / n,
                n_points=n, range_min=0.05, range_max=8.0, time_increment=spinning_increment(n),
                confidence=ConstantConfidence(1.0) if constant else None)


def spinning_increment(n: int) -> float:
    """A spinning lidar's time between beams at 11 Hz."""
    return 1.0 / (11.0 * n)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from([90, 180, 360]), st.booleans(), st.sampled_from([None, 3, 6]),
       st.booleans(), st.booleans())
def test_a_bank_raises_only_documented_errors_outputs_finite_values_and_ignores_what_it_rejects(
    seed, n, full, size, constant, track_layer
):
    rng = np.random.default_rng(seed)
    fov = 2 * math.pi if full else 1.5 * math.pi
    angles = -fov / 2 + (fov / n) * np.arange(n)
    bank, twin = (make_bank(n, full, size, constant, track_layer) for _ in range(2))
    last, accepted = 0.0, 0
    for _ in range(40):
        stamp = random_stamp(rng, last)
        ranges, poses = random_ranges(rng, angles, last), random_poses(rng, last)
        try:
            out = bank.add_scan(stamp, ranges, poses)
        except DOCUMENTED:
            continue
        accepted += 1
        last = float(stamp)
        assert finite_output(out)
        twin_out = twin.add_scan(stamp, ranges, poses)
        assert twin_out.to_json() == out.to_json()
    assert accepted >= 5


# ---------------------------------------------------------- cloud projection
DTYPES = [np.float16, np.float32, np.float64, np.longdouble, ">f4", ">f8"]


def random_cloud(rng: np.random.Generator, dtype: object) -> np.ndarray:
    size = int(rng.choice([0, 1, 7, 300, 3000]))
    points = rng.uniform([-7, -7, -1], [7, 7, 1.5], (size, 3))
    for value in (np.nan, np.inf, -np.inf, 1e300, 0.0):
        points[rng.random((size, 3)) < 0.02] = value
    with np.errstate(over="ignore"):
        return points.astype(dtype)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from(DTYPES), st.sampled_from([math.pi, 2 * math.pi, math.radians(87)]),
       st.booleans(), st.sampled_from([0.0, 0.15]), st.sampled_from([0.0, 0.03]))
def test_a_projection_gives_ranges_or_inf_and_its_two_paths_agree(seed, dtype, fov, optical, depth, leaf):
    rng = np.random.default_rng(seed)
    p = CloudProjection(z_min=-0.5, z_max=1.0, leaf=leaf, fov=fov, n_bins=180, optical=optical, range_min=0.1,
                        surface_depth=depth, surface_growth=0.012 if depth else 0.0)
    points = random_cloud(rng, dtype)
    ranges = p.project(points)
    assert ranges.shape == (180,) and ranges.dtype == np.float64
    assert not np.isnan(ranges).any() and (ranges > 0.0).all()
    assert np.isfinite(ranges).all() or np.isinf(ranges[~np.isfinite(ranges)]).all()
    if leaf == 0:
        native = p.project(points.astype(np.float32 if np.dtype(dtype).itemsize <= 4 else np.float64))
        np.testing.assert_array_equal(ranges, native)
        from detector.pointcloud import _checked_points

        np.testing.assert_array_equal(p._project_points_compiled(_checked_points(points)),
                                      p._project_arrays(_checked_points(points)))


@settings(max_examples=40, deadline=None)
@given(st.one_of(st.none(), st.text(max_size=3), st.floats(), st.lists(st.floats(), max_size=4),
                 st.sampled_from([np.zeros((3, 2)), np.zeros((2, 3), dtype=np.int64), np.zeros((2, 3, 3)),
                                  np.zeros((2, 3), dtype=np.complex64), np.array([["a", "b", "c"]])])))
def test_a_projection_rejects_other_input_with_documented_errors(points):
    with pytest.raises(DOCUMENTED):
        CloudProjection(z_min=-1.0, z_max=1.0).project(points)


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_a_cloud_bank_ignores_what_it_rejects(seed):
    rng = np.random.default_rng(seed)
    projection = CloudProjection(z_min=-0.5, z_max=1.0, leaf=0.02)

    def camera():
        return Bank.for_cloud(BankConfig.camera(bank_size=3), projection, sensor_frame="camera",
                              confidence=ConstantConfidence(1.0))

    bank, twin = camera(), camera()
    last = 0.0
    for _ in range(12):
        stamp, poses = random_stamp(rng, last), random_poses(rng, last)
        points = random_cloud(rng, pick(rng, DTYPES)) if rng.random() < 0.8 else pick(rng, [None, "x", 1.0])
        try:
            out = bank.add_cloud(stamp, points, poses)
        except DOCUMENTED:
            continue
        last = float(stamp)
        assert finite_output(out)
        assert twin.add_cloud(stamp, points, poses).to_json() == out.to_json()


# ---------------------------------------------------------------- enhancer
def array_of(stamp: float, positions: np.ndarray, velocities: np.ndarray, confidence: np.ndarray) -> MovingObjectArray:
    """An array of objects at ``positions`` moving at ``velocities`` in both the sensor and map frames."""
    k = len(confidence)
    columns = FrameColumns(positions, velocities, positions)
    zeros = np.zeros(k)
    return MovingObjectArray(
        stamp=stamp, stamp_old=stamp - 0.5, origin="x", sensor_frame="sensor",
        frames={"sensor": columns, "map": columns}, seen_width=zeros, angle_begin=zeros, angle_end=zeros,
        distance_at_angle_begin=zeros, distance_at_angle_end=zeros, distance=zeros, closest_distance=zeros,
        angle_for_closest_distance=zeros, confidence=confidence, width_old=zeros, positions_old=positions,
        beams=np.zeros((k, 2), dtype=np.intp),
    )


def random_array(rng: np.random.Generator, stamp: float) -> object:
    kind = rng.integers(0, 10)
    if kind == 0:
        return pick(rng, [None, [1, 2], "objects", 3.0])
    k = int(rng.integers(0, 5))
    positions, velocities = rng.uniform(-0.2, 0.2, (k, 2)), rng.uniform(-0.1, 0.1, (k, 2))
    confidence = rng.uniform(0.0, 1.0, k)
    if kind == 1 and k:
        confidence[0] = pick(rng, [np.nan, -0.5, 1.5, np.inf])
    if kind == 2 and k:
        positions[0, int(rng.integers(0, 2))] = pick(rng, [np.nan, np.inf])
    if kind == 3:
        stamp = pick(rng, [np.nan, np.inf])
    return array_of(stamp, positions, velocities, confidence)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.booleans())
def test_an_enhancer_raises_only_documented_errors_and_ignores_what_it_rejects(seed, extrapolate):
    rng = np.random.default_rng(seed)
    sources = ["a", "b", "c"]
    enhancer = ConfidenceEnhancer(sources, extrapolate=extrapolate, th_pos=0.2, th_vel=0.2)
    twin = ConfidenceEnhancer(sources, extrapolate=extrapolate, th_pos=0.2, th_vel=0.2)
    for step in range(30):
        source = str(rng.choice(sources + ["d"]))
        array = random_array(rng, 0.02 * step)
        try:
            out = enhancer.add(source, array)
        except DOCUMENTED:
            continue
        assert ((out.confidence >= 0.0) & (out.confidence <= 1.0)).all()
        assert (out.confidence >= array.confidence).all()
        np.testing.assert_array_equal(twin.add(source, array).confidence, out.confidence)


# ----------------------------------------------------- compiled and plain
STREAM = """
import json, math, sys
import numpy as np
sys.path.insert(0, {root!r})
from tests.detector.test_properties import DOCUMENTED, make_bank, random_poses, random_ranges, random_stamp
from detector.compile import COMPILED
print(COMPILED)
for seed in range({streams}):
    rng = np.random.default_rng(seed)
    n, full = (90, 180, 360)[seed % 3], seed % 2 == 0
    fov = 2 * math.pi if full else 1.5 * math.pi
    angles = -fov / 2 + (fov / n) * np.arange(n)
    bank = make_bank(n, full, (None, 4)[seed % 2], seed % 4 < 2)
    last = 0.0
    for _ in range(40):
        stamp = random_stamp(rng, last)
        ranges, poses = random_ranges(rng, angles, last), random_poses(rng, last)
        try:
            print(bank.add_scan(stamp, ranges, poses).to_json())
            last = float(stamp)
        except DOCUMENTED as error:
            print(json.dumps({{"error": type(error).__name__}}))
"""


def test_random_streams_give_the_same_objects_and_errors_with_and_without_numba(tmp_path):
    script = tmp_path / "streams.py"
    script.write_text(STREAM.format(root=str(ROOT), streams=12))

    def run(no_numba: bool) -> tuple[bool, list[dict]]:
        env = {k: v for k, v in os.environ.items() if k != "MOF_NO_NUMBA"}
        if no_numba:
            env["MOF_NO_NUMBA"] = "1"
        result = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, env=env, check=True)
        first, *lines = result.stdout.splitlines()
        return first == "True", [json.loads(line) for line in lines]

    (compiled, default), (plain, without) = run(False), run(True)
    assert not plain
    assert sum("error" in a for a in default) > 20 and sum(len(a.get("objects", ())) for a in default) > 5
    for a, b in zip(default, without, strict=True):
        assert a.get("error") == b.get("error")
        assert len(a.get("objects", ())) == len(b.get("objects", ()))
        for x, y in zip(a.get("objects", ()), b.get("objects", ())):
            assert set(x["frames"]) == set(y["frames"])
            for name in x["frames"]:
                assert np.allclose(x["frames"][name]["position"], y["frames"][name]["position"], atol=1e-9)
                assert np.allclose(x["frames"][name]["velocity"], y["frames"][name]["velocity"], atol=1e-9)
            assert math.isclose(x["confidence"], y["confidence"], abs_tol=1e-9)
