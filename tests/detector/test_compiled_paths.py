"""The loop kernels (compiled by numba when it is installed) against the whole-array versions."""

import importlib.util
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

from detector import segmentation, tracking
from detector.segmentation import ScanGeometry


def unit_of(geometry):
    angles = geometry.angles()
    return np.stack((np.ones_like(angles), np.cos(angles), np.sin(angles)))


@settings(max_examples=150, deadline=None)
@given(
    st.lists(st.one_of(st.floats(0.0, 9.0), st.just(math.inf)), min_size=3, max_size=60),
    st.booleans(),
)
def test_segment_loop_matches_the_array_version(values, full):
    n = len(values)
    geometry = ScanGeometry(-math.pi, (2 * math.pi if full else math.pi) / n, n)
    ranges = np.array(values)
    unit = unit_of(geometry)
    args = (0.01, 8.0, 0.2)
    valid_a, labels_a, table_a = segmentation._segment_arrays(ranges, geometry, unit, *args)
    valid_l, labels_l, table_l, length, mean, mid = segmentation._segment_loop(
        ranges, unit[1], unit[2], *args, geometry.sees_360
    )
    assert np.array_equal(valid_a, valid_l)
    assert np.array_equal(labels_a, labels_l)
    assert np.allclose(table_a, table_l, rtol=1e-12, atol=1e-12)
    assert np.array_equal(length[:-1], table_l[:, 2]) and length[-1] < 0
    assert np.array_equal(mean[:-1], table_l[:, 3]) and np.isnan(mean[-1])
    assert np.array_equal(mid[:-1], table_l[:, 4])


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_link_loop_matches_the_array_version(seed):
    rng = np.random.default_rng(seed)
    n = 90
    geometry = ScanGeometry(-math.pi, 2 * math.pi / n, n)
    unit = unit_of(geometry)

    def segments(ranges):
        return segmentation.segment(ranges, geometry, unit, dist_min=0.01, dist_max=8.0, edge_max=0.2)

    base = np.repeat(rng.uniform(0.5, 7.5, 15), 6)
    older, newer = segments(base), segments(np.roll(base + rng.normal(0, 0.05, n), rng.integers(0, 4)))
    seeds, expected = newer.mid[:-1], newer.mean[:-1]
    loop = tracking._link_loop(seeds, expected, newer.length, older.labels, older.length, older.mean, 4, 3, 0.4)
    parent = older.labels[seeds]
    ok = (newer.length[:-1] >= 4) & (older.length[parent] >= 4)
    ok &= np.abs(older.length[parent] - newer.length[:-1]) <= 3
    ok &= np.abs(older.mean[parent] - expected) <= 0.4
    assert np.array_equal(loop[:-1], np.where(ok, parent, -1))
    assert loop[-1] == -1


@pytest.mark.parametrize("track_layer", [None, {}], ids=["algorithm 1", "track layer"])
@pytest.mark.parametrize("time_increment", [0.0, 1 / (360 * 11.0)])  # scans at once, and a spinning lidar's
def test_the_bank_gives_the_same_objects_with_and_without_numba(tmp_path, time_increment, track_layer):
    """Run one scene in two interpreters, the second with MOF_NO_NUMBA=1, and compare their JSON lines."""
    script = tmp_path / "scene.py"
    script.write_text(
        "import math, sys\n"
        "import numpy as np\n"
        f"sys.path.insert(0, {str(Path(__file__).resolve().parents[2])!r})\n"
        "from tests.scenes import driving_scene\n"
        "from detector import Bank, BankConfig\n"
        "from detector.compile import COMPILED\n"
        "n = 360; step = 2 * math.pi / n; angles = -math.pi + step * np.arange(n)\n"
        f"bank = Bank(BankConfig.lidar(bank_size=6, track_layer={track_layer!r}), angle_min=-math.pi,\n"
        f"            angle_increment=step, n_points=n, range_max=8.0, time_increment={time_increment!r})\n"
        "print(COMPILED)\n"
        "for t, r, pose, *_ in driving_scene(angles, yaw_rate=0.5, scans=50):\n"
        "    out = bank.add_scan(t, r, poses={'base_link': (0, 0, 0), 'odom': pose, 'map': pose})\n"
        "    print(out.to_json())\n"
    )

    def run(no_numba):
        env = dict(os.environ)
        env.pop("MOF_NO_NUMBA", None)
        if no_numba:
            env["MOF_NO_NUMBA"] = "1"
        result = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, env=env, check=True)
        first, *lines = result.stdout.splitlines()
        return first == "True", [json.loads(line) for line in lines]

    compiled, with_default = run(no_numba=False)
    plain, without = run(no_numba=True)
    assert compiled == (importlib.util.find_spec("numba") is not None) and not plain
    assert sum(len(a["objects"]) for a in with_default) > 20
    for a, b in zip(with_default, without, strict=True):
        assert len(a["objects"]) == len(b["objects"])
        for x, y in zip(a["objects"], b["objects"]):
            assert np.allclose(x["frames"]["map"]["position"], y["frames"]["map"]["position"], atol=1e-9)
            assert np.allclose(x["frames"]["map"]["velocity"], y["frames"]["map"]["velocity"], atol=1e-9)
            assert math.isclose(x["confidence"], y["confidence"], abs_tol=1e-9)
            assert x["track_id"] == y["track_id"]


@settings(max_examples=60, deadline=None)
@given(st.floats(-0.5, 0.5), st.floats(-0.5, 0.5), st.floats(-0.6, 0.6), st.booleans())
def test_compensated_seeds_loop_matches_the_array_version(dx, dy, dyaw, full):
    n = 180
    geometry = ScanGeometry(-math.pi if full else -0.75 * math.pi, (2 * math.pi if full else 1.5 * math.pi) / n, n)
    unit = unit_of(geometry)
    rng = np.random.default_rng(5)
    ranges = np.repeat(rng.uniform(0.5, 7.5, 30), 6)
    new = segmentation.segment(ranges, geometry, unit, dist_min=0.01, dist_max=8.0, edge_max=0.2)
    mid, mean = new.mid[:-1], new.mean[:-1]
    seeds, expected = tracking._compensated_loop(mid, mean, unit[1], unit[2], np.array([dx, dy, dyaw]),
                                                 geometry.angle_min, geometry.angle_increment, n, geometry.sees_360)
    x, y = mean * unit[1, mid], mean * unit[2, mid]
    c, s = math.cos(dyaw), math.sin(dyaw)
    px, py = c * x - s * y + dx, s * x + c * y + dy
    beams, inside = geometry.beam_of(np.arctan2(py, px))
    assert np.array_equal(seeds, np.where(inside, beams, -1))
    assert np.allclose(expected, np.hypot(px, py))


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.booleans())
def test_segment_and_link_in_one_call_matches_the_steps(seed, moved):
    rng = np.random.default_rng(seed)
    n = 120
    geometry = ScanGeometry(-math.pi, 2 * math.pi / n, n)
    unit = unit_of(geometry)
    limits = dict(dist_min=0.01, dist_max=8.0, edge_max=0.2)
    base = np.repeat(rng.uniform(0.5, 7.5, 20), 6)
    old = segmentation.segment(base, geometry, unit, **limits)
    ranges = np.roll(base + rng.normal(0, 0.05, n), int(rng.integers(0, 4)))
    shift = rng.uniform([-0.05, -0.05, -0.02], [0.05, 0.05, 0.02])
    pose = tuple(float(v) for v in shift) if moved else None
    links = dict(pts_min=3, width_max=3, dist_delta_max=0.4)
    segments, parent = tracking.segment_and_link(ranges, geometry, unit, old, pose, **limits, **links)
    expected = segmentation.segment(ranges, geometry, unit, **limits)
    seeds = expected_range = None
    if moved:
        seeds, expected_range = tracking.compensated_seeds(expected, pose, geometry, unit)
    expected_parent = tracking.link_to_previous(expected, old, seeds=seeds, expected_range=expected_range, **links)
    for name in ("valid", "labels", "length", "mid", "table"):
        assert np.array_equal(getattr(segments, name), getattr(expected, name)), name
    assert np.array_equal(segments.mean, expected.mean, equal_nan=True)
    assert np.array_equal(parent, expected_parent) and (parent[:-1] >= 0).any()
    first, first_parent = tracking.segment_and_link(ranges, geometry, unit, None, None, **limits, **links)
    assert np.array_equal(first.table, expected.table) and np.all(first_parent == -1)


@settings(max_examples=80, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 8), st.integers(1, 8), st.floats(-0.1, 0.1))
def test_enhancer_match_loop_matches_the_array_version(seed, k, j, shift):
    """Both sides have objects: the enhancer skips empty arrays."""
    from detector import enhancer

    rng = np.random.default_rng(seed)
    mine_p, theirs_p = rng.uniform(0, 0.5, (k, 2)), rng.uniform(0, 0.5, (j, 2))
    mine_v, theirs_v = rng.uniform(-0.2, 0.2, (k, 2)), rng.uniform(-0.2, 0.2, (j, 2))
    confidence = rng.uniform(0, 1, j)
    out = []
    for match in (enhancer._match_loop, enhancer._match_arrays):
        total, matches = np.zeros(k), np.zeros(k)
        match(mine_p, mine_v, theirs_p, theirs_v, confidence, shift, 0.1, 0.1, total, matches)
        out.append((total, matches))
    assert np.array_equal(out[0][0], out[1][0]) and np.array_equal(out[0][1], out[1][1])


@settings(max_examples=80, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(0, 30))
def test_detection_merge_loop_matches_the_array_version(seed, n):
    from mof_env import perception

    rng = np.random.default_rng(seed)
    positions = rng.uniform(-2, 2, (n, 2))
    confidence = rng.choice([0.2, 0.5, 0.9, 1.0], n)  # ties: both keep the first of equals
    loop = perception._merge_loop(positions, confidence, 0.6)
    arrays = perception._merge_arrays(positions, confidence, 0.6)
    assert np.array_equal(loop, arrays) and loop.dtype == arrays.dtype


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(0, 12), st.floats(0.0, 0.2))
def test_detection_extrapolation_loop_matches_the_array_version(seed, n, lag):
    from mof_env import perception

    rng = np.random.default_rng(seed)
    table = rng.uniform(-3, 3, (n, 6))  # positions and velocities as strided views of one table, as banks give them
    args = (table[:, 0:2], table[:, 2:4], rng.uniform(0, 1, n), rng.uniform(0.1, 1, n), 4.0, 4.0 + lag)
    loop, arrays = perception._extrapolated_loop(*args), perception._extrapolated_arrays(*args)
    for a, b in zip(loop, arrays, strict=True):
        assert np.array_equal(a, b) and a.dtype == b.dtype and a.shape == b.shape
    assert not np.shares_memory(loop[1], table)


def _plain_kernel(kernel):
    return getattr(kernel, "py_func", kernel)


@settings(max_examples=300, deadline=None)
@given(
    st.sampled_from([1, 2, 7, 25, 50, 100, 137]),
    st.one_of(st.sampled_from([0.07, 0.14, 0.28, 0.55, 0.56, 0.6, 0.81, 1.0]), st.floats(0.01, 1.0)),
    st.integers(0, 2**32 - 1),
)
def test_mostly_static_decides_as_the_share_of_static_beams(length, fraction, seed):
    from detector import reporting

    rng = np.random.default_rng(seed)
    n = 180
    new_r = rng.uniform(1.0, 5.0, n)
    changed = rng.random(n) < rng.uniform(0.0, 1.0)
    old_r = np.where(changed, new_r + 0.5, new_r)
    begin = int(rng.integers(0, n))
    beams = (begin + np.arange(length)) % n
    share = int((np.abs(new_r[beams] - old_r[beams]) <= 0.1).sum()) / length
    unit = np.zeros(n)
    args = (new_r, old_r, begin, length, unit, unit, np.zeros(3), False, -math.pi, 2 * math.pi / n, True, 0.1, fraction)
    for kernel in (reporting.mostly_static, _plain_kernel(reporting.mostly_static)):
        assert kernel(*args) == (share >= fraction)


@pytest.mark.parametrize("size", [None, 5])  # measured from the rate, or given
def test_a_compiled_report_follows_the_ring_as_the_plain_path_follows_the_slots(size):
    """The ring of parents gives follow's runs; scored_rows gives report_rows' rows scored by Eq. 1 and kept."""
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
    from tests.scenes import driving_scene

    from detector import Bank, BankConfig, reporting
    from detector.compile import COMPILED
    from detector.confidence import PaperConfidence, eq1
    from detector.tracking import follow

    n = 360
    step = 2 * math.pi / n
    angles = -math.pi + step * np.arange(n)
    bank = Bank(BankConfig.lidar(bank_size=size, track_layer=None), angle_min=-math.pi, angle_increment=step, n_points=n, range_max=8.0)
    compared = kept_out = 0
    for t, r, pose, *_ in driving_scene(angles, yaw_rate=0.5, scans=40):
        bank.add_scan(t, r, poses={"odom": pose, "map": pose})
        if not bank.ready:
            continue
        slots = bank._slots
        newest, oldest = slots[-1], slots[0]
        parents = [slots[i].parent for i in range(len(slots) - 1, 0, -1)]
        old_runs = follow(parents, np.arange(newest.segments.count))
        runs = np.flatnonzero(old_runs >= 0)
        if COMPILED:  # the bank's own ring
            links, newest_row = bank._links, (bank._count - 1) % len(bank._links)
        else:  # the slots' parents in order, oldest first
            links = np.stack([np.pad(s.parent, (0, n + 1 - len(s.parent)), constant_values=-1) for s in slots])
            newest_row = len(links) - 1
        ring_runs, ring_old = reporting.followed_runs(links, newest_row, newest.segments.count)
        assert np.array_equal(ring_runs, runs) and np.array_equal(ring_old, old_runs[runs])
        moved = Bank._motion(oldest.poses, newest.poses)
        world = bank._frame_plan(tuple(newest.poses), tuple(oldest.poses))[1]
        data = (
            newest.segments.table, oldest.segments.table, newest.segments.ranges, oldest.segments.ranges,
            bank._unit[1], bank._unit[2], newest.rows, oldest.rows, world, t - oldest.stamp,
            np.array(moved or (0.0, 0.0, 0.0)), moved is not None, *bank._thresholds,
        )
        cfg = bank.config
        terms = PaperConfidence.terms(cfg, t - oldest.stamp, True)
        table = reporting.report_rows(*data[:2], runs, old_runs[runs], *data[2:])
        confidence = eq1(table[:, reporting.WIDTH], table[:, reporting.WIDTH_OLD], table[:, reporting.DISTANCE], *terms)
        keep = confidence >= cfg.th_conf_min
        rows, scores = reporting.scored_rows(*terms, cfg.th_conf_min, links, newest_row, *data)
        assert np.array_equal(rows, table[keep]) and np.array_equal(scores, confidence[keep])
        compared += len(table)
        kept_out += int((~keep).sum())
    assert compared > 20 and kept_out > 0


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.booleans(), st.booleans())
def test_predicted_links_loop_matches_the_array_version(seed, moved, full):
    """Blocks that move a few beams per scan; the new scan's parents filled in by both versions."""
    rng = np.random.default_rng(seed)
    n = 120
    geometry = ScanGeometry(-math.pi if full else -0.75 * math.pi, (2 * math.pi if full else 1.5 * math.pi) / n, n)
    unit = unit_of(geometry)
    limits = dict(dist_min=0.01, dist_max=8.0, edge_max=0.2)
    links = dict(pts_min=3, width_max=3, dist_delta_max=0.4)
    base = np.repeat(rng.uniform(0.5, 7.5, 20), 6)
    step = int(rng.integers(0, 7))
    scans = [segmentation.segment(np.roll(base + rng.normal(0, 0.03, n), k * step), geometry, unit, **limits)
             for k in range(3)]
    older, previous, new = scans
    pose = tuple(float(v) for v in rng.uniform([-0.05, -0.05, -0.05], [0.05, 0.05, 0.05])) if moved else None
    back = rng.uniform([-0.05, -0.05, -0.05], [0.05, 0.05, 0.05]) if moved else np.zeros(3)
    history = tracking.History(tracking.link_to_previous(previous, older, **links), older, back, rng.uniform(0.5, 2))
    parent = tracking.link_to_previous(new, previous, **links)
    parent[rng.random(parent.shape[0]) < 0.5] = -1  # leave more runs for the prediction
    runs = (new.labels, new.length, new.mean, previous.length, previous.mean, previous.mid, history.parent,
            older.mean, older.mid, unit[1], unit[2])
    motion = (back, np.array(pose or (0.0, 0.0, 0.0)), history.scale)
    g = geometry
    loop, arrays = parent.copy(), parent.copy()
    tracking._predicted_loop(loop, *runs, *motion, g.angle_min, g.angle_increment, n, g.sees_360, *links.values())
    tracking._predicted_arrays(arrays, *runs, *motion, geometry, *links.values())
    assert np.array_equal(loop, arrays)
    assert loop[-1] == -1 and (np.count_nonzero(loop >= 0) >= np.count_nonzero(parent >= 0))


@pytest.mark.parametrize("full", [True, False])
def test_sweep_delays_do_not_jump_where_a_centre_lies_half_way_between_beams(full):
    """A symmetric run of an even number of beams has its centre half-way between two: a rounded beam
    there followed the last bit of the position, and the two paths' delays differed by a whole beam."""
    from detector import reporting

    n = 90
    fov = 2 * math.pi if full else 1.5 * math.pi
    angle_min, increment = -fov / 2, fov / n
    half_way = angle_min + 21.5 * increment
    places = []
    for nudge in (-1e-12, 0.0, 1e-12):
        x, y = 3.0 * math.cos(half_way + nudge), 3.0 * math.sin(half_way + nudge)
        for kernel in (reporting.beam_place, _plain_kernel(reporting.beam_place)):
            places.append(kernel(x, y, angle_min, increment, n, full))
    assert max(places) - min(places) < 1e-9 and abs(places[0] - 21.5) < 1e-9


def test_around_a_full_circle_beam_places_turn_over_half_a_gap_past_the_last_beam():
    from detector import reporting

    n, increment = 360, 2 * math.pi / 360
    place = lambda angle: reporting.beam_place(math.cos(angle), math.sin(angle), -math.pi, increment, n, True)  # noqa: E731
    assert place(-math.pi + 1e-9) == pytest.approx(0.0, abs=1e-6) and place(math.pi - 1e-9) == pytest.approx(0.0, abs=1e-6)
    assert place(-math.pi + 10.25 * increment) == pytest.approx(10.25)
    assert place(-math.pi + 359.4 * increment) == pytest.approx(359.0)  # past the last beam, before its half gap
    assert place(-math.pi + 359.6 * increment) == pytest.approx(0.0)


@pytest.mark.skipif(importlib.util.find_spec("numba") is None, reason="the compiled report needs numba")
@pytest.mark.parametrize("poses", ["odom", "none"])
def test_the_compiled_report_rows_match_the_array_version(monkeypatch, poses):
    from detector import Bank, BankConfig, track_report
    from detector import bank as bank_module
    from tests.scenes import driving_scene

    compared = []

    def both(*args):
        compiled, arrays = track_report.track_rows(*args), track_report.track_rows_arrays(*args)
        assert compiled.shape == arrays.shape
        assert np.allclose(compiled, arrays, atol=1e-9, rtol=0.0)
        compared.append(len(compiled))
        return compiled

    monkeypatch.setattr(bank_module, "track_rows", both)
    n = 360
    bank = Bank(BankConfig.lidar(bank_size=6), angle_min=-0.75 * math.pi, angle_increment=1.5 * math.pi / n,
                n_points=n, range_max=8.0)
    angles = -0.75 * math.pi + 1.5 * math.pi / n * np.arange(n)
    for t, r, pose, *_ in driving_scene(angles, yaw_rate=0.5, scans=60):
        bank.add_scan(t, r, poses={"base_link": (0.0, 0.0, 0.0), "odom": pose, "map": pose} if poses == "odom" else None)
    assert sum(compared) > 20


@pytest.mark.skipif(importlib.util.find_spec("numba") is None, reason="the compiled measurements need numba")
@pytest.mark.parametrize("moving_sensor", [False, True], ids=["still sensor", "driving and turning"])
def test_the_measurement_kernels_match_their_array_versions(monkeypatch, moving_sensor):
    from detector import measurement_kernels as mk
    from detector.track_layer import TrackLayer, TrackLayerConfig
    from tests.detector.test_track_layer import walk

    calls: dict[str, int] = {}

    def both(name):
        compiled, arrays = getattr(mk, name), getattr(mk, f"{name}_arrays")

        def run(*args):
            got, expected = compiled(*args), arrays(*args)
            for value, want in zip(got, expected):
                assert value.shape == want.shape and np.allclose(value, want, atol=1e-12, rtol=0.0), name
            calls[name] = calls.get(name, 0) + 1
            if name == "measured":
                calls["pairs"] = calls.get("pairs", 0) + int((got[2] == 2).sum())
            else:
                calls["guarded"] = calls.get("guarded", 0) + int(got[13].sum())
            return got
        return run

    for name in ("candidates", "measured"):
        monkeypatch.setattr(mk, name, both(name))
    # guarded segments, the static memory and far legs that start only as a pair all take part
    layer = TrackLayer(TrackLayerConfig(min_object_width=0.12, moving_guard=0.4), angle_min=-math.pi,
                       angle_increment=2 * math.pi / 720, n_points=720, range_min=0.1, range_max=8.0)
    sensor = (lambda t: (-2.0 + 0.5 * t, -0.5, 0.3 * t)) if moving_sensor else (lambda t: (-2.0, -0.5, 0.0))
    for t, truth, pose, ranges in walk(steps=40, drop=0.3, sensor_at=sensor):
        layer.add_scan(t, ranges, pose, time_increment=1e-4 if moving_sensor else 0.0)
    assert calls["candidates"] == calls["measured"] == 40
    assert calls["pairs"] > 20 and calls["guarded"] > 20  # pairs of legs, and segments the memory leaves alone


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(0, 12))
def test_the_tracks_bookkeeping_loops_match_their_array_versions(seed, count):
    from detector import track_kernels as tk

    rng = np.random.default_rng(seed)
    x = np.column_stack((rng.uniform(-2, 2, (count, 2)), rng.normal(0, 1, (count, 2))))
    root = rng.normal(0, 0.3, (count, 4, 4))
    p = root @ root.transpose(0, 2, 1) + 0.01 * np.eye(4)
    xa, pa, xb, pb = x.copy(), p.copy(), x.copy(), p.copy()
    tk.predict(xa, pa, 0.1, 0.35)
    tk.predict_arrays(xb, pb, 0.1, 0.35)
    assert np.allclose(xa, xb) and np.allclose(pa, pb)
    for a, b in zip(tk.speeds(x, p), tk.speeds_arrays(x, p)):
        assert np.allclose(a, b)
    hits, ids = rng.integers(1, 8, count), rng.permutation(count).astype(np.int64)
    unseen = rng.uniform(0, 0.5, count)
    args = (x, hits, ids, unseen, 5, 0.4, 0.15, 1.5, 1.5)
    assert np.array_equal(tk.survivors(*args), tk.survivors_arrays(*args))


def _tracker_buffers(rng, count: int, k: int) -> dict:
    """A tracker's buffers holding ``count`` tracks (ids in order), with room for ``k`` more."""
    size = count + k
    root = rng.normal(0, 0.2, (size, 4, 4))
    return dict(
        x=np.column_stack((rng.uniform(-2, 2, (size, 2)), rng.normal(0, 1, (size, 2)))),
        p=root @ root.transpose(0, 2, 1) + 0.01 * np.eye(4), ids=np.cumsum(rng.integers(1, 3, size)),
        hits=rng.integers(1, 8, size), last_seen=rng.uniform(0.0, 1.0, size), moving=rng.random(size) < 0.5,
        walker=rng.random(size) < 0.5, width=rng.uniform(0.0, 0.5, size),
    )


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(0, 10), st.integers(0, 8))
def test_the_tracker_step_kernels_match_their_array_versions(seed, count, k):
    from scipy.optimize import linear_sum_assignment

    from detector import tracker_kernels as tkk

    rng = np.random.default_rng(seed)
    buffers = _tracker_buffers(rng, count, k)
    near = buffers["x"][rng.integers(0, max(count, 1), k), :2] if count else rng.uniform(-2, 2, (k, 2))
    z = near + rng.normal(0.0, 0.1, (k, 2))
    root = rng.normal(0, 0.1, (k, 2, 2))
    r = root @ root.transpose(0, 2, 1) + 0.003 * np.eye(2)
    tau, may_start = rng.uniform(0.0, 0.05, k), rng.random(k) < 0.7
    measured = (z, r, tau)
    compiled, arrays = ({name: b.copy() for name, b in buffers.items()} for _ in range(2))
    costs = [f(c["x"], c["p"], count, 0.1, 0.35, *measured, 3.0, 1.0, c["hits"], 5, may_start)
             for f, c in ((tkk.predicted_costs, compiled), (tkk.predicted_costs_arrays, arrays))]
    assert np.allclose(costs[0], costs[1], rtol=0.0, atol=1e-9)
    rows, cols = linear_sum_assignment(costs[0]) if costs[0].size else (np.zeros(0, np.int64),) * 2
    walking, widths = rng.random(k) < 0.5, rng.uniform(0.05, 0.5, k)
    next_id = int(buffers["ids"][count - 1]) + 1 if count else 0
    step = (count, next_id, rows.astype(np.int64), cols.astype(np.int64), costs[0], *measured, may_start, walking,
            widths, 1.05, 5, (0.8, 0.4, 0.15, 0.6, 0.5, 0.15, 1.0, 0.5))
    (kept, next_id, floats, ints, flags), expected = (f(*c.values(), *step) for f, c in (
        (tkk.tracker_step, compiled), (tkk.tracker_step_arrays, arrays)))
    assert (kept, next_id) == expected[:2] and floats.shape == (kept, tkk.FLOATS)
    assert np.allclose(floats, expected[2], rtol=0.0, atol=1e-9)
    assert np.array_equal(ints, expected[3]) and np.array_equal(flags, expected[4])
    for name in buffers:
        assert np.allclose(compiled[name][:kept], arrays[name][:kept], rtol=0.0, atol=1e-9), name
    assert np.array_equal(ints[:, 0], compiled["ids"][:kept]) and np.all(np.diff(ints[:, 0]) > 0)  # ids in order


def test_the_measurement_checks_match_their_array_version():
    from detector import tracker_kernels as tkk

    rng = np.random.default_rng(4)
    z, r = rng.normal(0, 1, (5, 2)), np.tile(np.diag([0.04, 0.01]), (5, 1, 1))
    cases = {0: (z, r)}
    bad_z, not_finite, skew, negative = z.copy(), r.copy(), r.copy(), r.copy()
    bad_z[2, 1], not_finite[1, 0, 1], skew[3, 0, 1], negative[4, 1, 1] = np.nan, np.inf, 0.005, -0.01
    cases.update({1: (bad_z, r), 2: (z, not_finite), 3: (z, skew)})
    for expected, (positions, covariances) in cases.items():
        assert tkk.measurement_problem(positions, covariances) == expected
        assert tkk.measurement_problem_arrays(positions, covariances) == expected
    assert tkk.measurement_problem(z, negative) == tkk.measurement_problem_arrays(z, negative) == 3
    assert tkk.measurement_problem(np.zeros((0, 2)), np.zeros((0, 2, 2))) == 0
