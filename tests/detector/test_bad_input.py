"""Bad input to a bank: a clear error or a documented handling, and the bank left as it was."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from detector import Bank, BankConfig, ConstantConfidence, bank_size_for_rate
from tests.scenes import scan

N = 360
STEP = 2 * math.pi / N
ANGLES = -math.pi + STEP * np.arange(N)
POSES = dict.fromkeys(("base_link", "odom", "map"), (0.0, 0.0, 0.0))


def make_bank(track_layer=None, **kwargs):
    """A bank of Algorithm 1 (which reports from its fourth scan), or of the track layer (``{}``)."""
    return Bank(BankConfig.lidar(bank_size=4, track_layer=track_layer), angle_min=-math.pi, angle_increment=STEP,
                n_points=N, range_min=0.15, range_max=8.0, **kwargs)


def feed(bank, times, y0=-0.5):
    out = None
    for t in times:
        out = bank.add_scan(t, scan(ANGLES, circles=[(2.0, y0 + 1.0 * t, 0.35)]), POSES)
    return out


def snapshot(bank):
    slots = [(s.stamp, s.ranges.copy()) for s in bank._slots]
    if bank.track_layer is None:
        return slots
    tracker = bank.track_layer.tracker
    return slots + [(tracker.stamp, tracker._x.copy()), (len(tracker), tracker._ids.copy())]


def assert_unchanged(bank, before):
    after = snapshot(bank)
    assert len(after) == len(before)
    for (t0, r0), (t1, r1) in zip(before, after):
        assert t0 == t1 and np.array_equal(r0, r1)


@pytest.mark.parametrize(
    "ranges, error, fragment",
    [
        (np.ones(N - 1), ValueError, "expected 360 ranges"),
        (np.ones((N, 1)), ValueError, "expected 360 ranges"),
        (np.array(["1.0"] * N), TypeError, "real numbers"),
        (np.full(N, 1.0 + 0j), TypeError, "real numbers"),
    ],
)
@pytest.mark.parametrize("track_layer", [None, {}], ids=["algorithm 1", "track layer"])
def test_malformed_ranges_raise_and_leave_the_bank_intact(ranges, error, fragment, track_layer):
    bank = make_bank(track_layer)
    feed(bank, [0.1 * k for k in range(8)])
    before = snapshot(bank)
    with pytest.raises(error, match=fragment):
        bank.add_scan(0.8, ranges)
    assert_unchanged(bank, before)


def test_negative_ranges_raise():
    bank = make_bank()
    feed(bank, [0.0])
    before = snapshot(bank)
    ranges = np.full(N, 3.0)
    ranges[17] = -1.0
    with pytest.raises(ValueError, match="negative range -1.0 at beam 17"):
        bank.add_scan(0.1, ranges)
    assert_unchanged(bank, before)


def test_nan_inf_and_out_of_range_readings_are_no_returns():
    clean = make_bank()
    noisy = make_bank()
    times = [0.1 * k for k in range(4)]
    for t in times:
        ranges = scan(ANGLES, circles=[(2.0, -0.5 + t, 0.35)])
        clean_out = clean.add_scan(t, ranges, POSES)
        corrupted = ranges.copy()
        background = ~np.isfinite(ranges)
        corrupted[background] = np.tile([np.nan, np.inf, -np.inf, 0.05, 9.0], N)[: background.sum()]
        noisy_out = noisy.add_scan(t, corrupted, POSES)
    assert len(clean_out) == len(noisy_out) == 1
    assert noisy_out[0].position == clean_out[0].position
    assert np.isinf(noisy.newest_ranges[np.isnan(corrupted)]).all()


@pytest.mark.parametrize("stamp", [0.1, 0.05])
def test_a_stamp_not_after_the_previous_one_raises(stamp):
    bank = make_bank()
    feed(bank, [0.0, 0.1])
    before = snapshot(bank)
    with pytest.raises(ValueError, match="not after the previous scan"):
        bank.add_scan(stamp, np.full(N, 3.0))
    assert_unchanged(bank, before)
    assert len(feed(bank, [0.2, 0.3])) == 1  # the stream goes on


@pytest.mark.parametrize("stamp, error", [(math.nan, ValueError), (math.inf, ValueError), ("0.3", TypeError), (None, TypeError)])
def test_bad_stamps_raise(stamp, error):
    with pytest.raises(error, match="stamp"):
        make_bank().add_scan(stamp, np.full(N, 3.0))


@pytest.mark.parametrize(
    "poses, error, fragment",
    [
        ({"map": (0.0, 0.0)}, ValueError, "pose of frame 'map'"),
        ({"map": (0.0, math.nan, 0.0)}, ValueError, "finite"),
        ({"map": "origin"}, TypeError, "three numbers"),
        ([(0.0, 0.0, 0.0)], TypeError, "mapping"),
        ({"": (0.0, 0.0, 0.0)}, TypeError, "non-empty"),
    ],
)
def test_bad_poses_raise_and_leave_the_bank_intact(poses, error, fragment):
    bank = make_bank()
    feed(bank, [0.0])
    before = snapshot(bank)
    with pytest.raises(error, match=fragment):
        bank.add_scan(0.1, np.full(N, 3.0), poses)
    assert_unchanged(bank, before)


def test_a_scan_geometry_change_mid_stream_raises():
    bank = make_bank()
    record = SimpleNamespace(stamp=0.0, angle_min=-math.pi, angle_increment=STEP, ranges=np.full(N, 3.0))
    bank.add_laserscan(record)
    changed = SimpleNamespace(stamp=0.1, angle_min=-math.pi / 2, angle_increment=STEP, ranges=np.full(N, 3.0))
    with pytest.raises(ValueError, match="geometry changed mid-stream"):
        bank.add_laserscan(changed)
    fewer = SimpleNamespace(stamp=0.1, angle_min=-math.pi, angle_increment=STEP, ranges=np.full(N - 10, 3.0))
    with pytest.raises(ValueError, match="geometry changed"):
        bank.add_laserscan(fewer)
    assert len(bank._slots) == 1


@pytest.mark.parametrize(
    "kwargs, fragment",
    [
        (dict(n_points=1), "n_points"),
        (dict(angle_increment=0.0), "angle_increment"),
        (dict(angle_increment=0.1), "more than a full turn"),
        (dict(range_min=5.0, range_max=1.0), "range_min"),
        (dict(angle_min=1e300), "angle_min must lie within a turn of 0"),  # every beam at one angle
        (dict(angle_min=-7.0), "angle_min must lie within a turn of 0"),
    ],
)
def test_bad_geometry_raises(kwargs, fragment):
    args = dict(angle_min=-math.pi, angle_increment=STEP, n_points=N) | kwargs
    with pytest.raises(ValueError, match=fragment):
        Bank(BankConfig.lidar(), **args)


def test_a_bad_confidence_function_is_reported():
    bank = make_bank(confidence=lambda *args: math.nan)
    with pytest.raises(ValueError, match="confidence function"):
        feed(bank, [0.1 * k for k in range(4)])


def test_config_must_be_a_bank_config():
    with pytest.raises(TypeError, match="BankConfig"):
        Bank({"alpha": 1.0}, angle_min=0.0, angle_increment=STEP, n_points=N)


def automatic_bank():
    return Bank(BankConfig.lidar(), angle_min=-math.pi, angle_increment=STEP, n_points=N, range_max=8.0)


def test_a_rate_asking_for_too_big_a_bank_raises_before_the_scan_is_stored():
    """100 scans 1 us apart would make a bank of 500,001 scans (1.4 GB of links)."""
    from detector.config import MAX_BANK_SIZE

    bank = automatic_bank()
    for k in range(99):
        bank.add_scan(k * 1e-6, np.full(N, 3.0))
    before = snapshot(bank)
    with pytest.raises(ValueError, match=f"1e\\+06 Hz.*MAX_BANK_SIZE = {MAX_BANK_SIZE}"):
        bank.add_scan(99e-6, np.full(N, 3.0))
    assert_unchanged(bank, before)
    assert bank.size is None and bank._count == 99
    bank.add_scan(10.0, np.full(N, 3.0))  # a sane rate from here on: ~10 Hz over the 100 scans
    assert bank.size == bank_size_for_rate(99 / 10.0, 0.5)


@pytest.mark.parametrize("gap", [1e-8, 5e-324])
def test_scans_closer_than_the_shortest_gap_raise_and_leave_the_bank_intact(gap):
    bank = automatic_bank()
    bank.add_scan(0.0, np.full(N, 3.0))
    before, count = snapshot(bank), bank._count
    with pytest.raises(ValueError, match="not after the previous scan's 0.0 by at least 1e-07 s"):
        bank.add_scan(gap, np.full(N, 3.0))
    assert_unchanged(bank, before)
    assert bank._count == count


@pytest.mark.parametrize("stamp", [1e300, -1e11])
def test_stamps_beyond_the_limit_raise(stamp):
    with pytest.raises(ValueError, match="within \\+-1e\\+10"):
        make_bank().add_scan(stamp, np.full(N, 3.0))


@pytest.mark.parametrize("pose", [(1e308, 0.0, 0.0), (0.0, -2e8, 0.0), (0.0, 0.0, 1e7)])
def test_huge_poses_raise(pose):
    bank = make_bank()
    feed(bank, [0.0])
    before = snapshot(bank)
    with pytest.raises(ValueError, match="pose of frame 'map' must have \\|x\\| and \\|y\\| <= 1e\\+08 m"):
        bank.add_scan(0.1, np.full(N, 3.0), {"map": pose})
    assert_unchanged(bank, before)


def test_a_static_room_seen_from_the_largest_poses_moves_nowhere():
    """Poses at the limit still give finite outputs, and no object in an empty static room."""
    from tests.scenes import room_walls

    bank = Bank(BankConfig.lidar(bank_size=4), angle_min=-math.pi, angle_increment=STEP, n_points=N, range_max=8.0,
                confidence=ConstantConfidence(1.0))
    far = {"odom": (-1e8, 1e8, 1e6), "map": (1e8, -1e8, -1e6)}
    walls = scan(ANGLES, walls=room_walls(5.0, 4.0))
    outputs = [bank.add_scan(0.1 * k, walls, far) for k in range(6)]
    assert all(len(out) == 0 for out in outputs)
    moving = bank.add_scan(0.6, scan(ANGLES, circles=[(2.0, 0.5, 0.35)], walls=room_walls(5.0, 4.0)), far)
    for out in [moving] + [bank.add_scan(0.6 + 0.1 * k, scan(ANGLES, circles=[(2.0, 0.5 + 0.1 * k, 0.35)]), far)
                           for k in range(1, 5)]:
        for name in out.frames:
            columns = out.frame(name)
            assert np.isfinite(columns.positions).all() and np.isfinite(columns.velocities).all()
    assert len(out) == 1 and np.isfinite(out.frame("map").velocities).all()


@pytest.mark.parametrize(
    "ranges, error", [(None, TypeError), (1.0, ValueError), ("3.0", TypeError), ({"a": 1.0}, TypeError),
                      ((r for r in np.full(N, 3.0)), TypeError)],
)
def test_a_laserscan_with_malformed_ranges_raises_what_add_scan_raises(ranges, error):
    bank = make_bank()
    feed(bank, [0.0])
    before = snapshot(bank)
    record = SimpleNamespace(stamp=0.1, angle_min=-math.pi, angle_increment=STEP, ranges=ranges)
    with pytest.raises(error, match="ranges"):
        bank.add_laserscan(record)
    with pytest.raises(error, match="ranges"):
        bank.add_scan(0.1, ranges)
    assert_unchanged(bank, before)


def test_a_laserscan_without_its_fields_or_with_bad_angles_raises_a_type_error():
    bank = make_bank()
    with pytest.raises(TypeError, match="no attribute.*angle_increment"):
        bank.add_laserscan(SimpleNamespace(stamp=0.0, angle_min=-math.pi, ranges=np.full(N, 3.0)))
    with pytest.raises(TypeError, match="angle_min must be a number"):
        bank.add_laserscan(SimpleNamespace(stamp=0.0, angle_min=None, angle_increment=STEP, ranges=np.full(N, 3.0)))
    assert len(bank._slots) == 0


def test_a_pose_in_the_sensors_own_frame_raises():
    bank = make_bank(sensor_frame="laser")
    feed(bank, [0.0])
    before = snapshot(bank)
    with pytest.raises(ValueError, match="sensor's own frame 'laser'"):
        bank.add_scan(0.1, np.full(N, 3.0), {"laser": (0.0, 0.0, 0.0), "map": (0.0, 0.0, 0.0)})
    assert_unchanged(bank, before)


@pytest.mark.parametrize("size", [3, None])
def test_a_scan_whose_confidence_fails_is_forgotten(size):
    """The confidence function fails on one scan's objects: that scan raises and the bank is as before it."""
    failing = 0.45

    def confidence(obj, config, dt, width_old, transform_ok):
        return math.nan if obj.stamp == failing else 0.9

    config = BankConfig.lidar(bank_size=size, rate_messages=3)
    banks = [Bank(config, angle_min=-math.pi, angle_increment=STEP, n_points=N, range_max=8.0, confidence=confidence)
             for _ in range(2)]
    outputs = [[], []]
    for t in [0.1 * k for k in range(9)]:
        for bank, out in zip(banks, outputs):
            out.append(bank.add_scan(t, scan(ANGLES, circles=[(2.0, -0.5 + 1.0 * t, 0.35)]), POSES).to_json())
        if t == 0.4:
            before = snapshot(banks[0])
            with pytest.raises(ValueError, match="confidence function"):
                banks[0].add_scan(failing, scan(ANGLES, circles=[(2.0, -0.5 + 1.0 * failing, 0.35)]), POSES)
            assert_unchanged(banks[0], before)
    assert outputs[0] == outputs[1] and sum('"objects":[{' in o for o in outputs[0]) >= 4
