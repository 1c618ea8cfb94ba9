"""The options beyond the paper, each measured against the paper-faithful preset on the same scans."""

import math

import numpy as np
import pytest

from detector import Bank, BankConfig
from tests.scenes import driving_scene, room_walls, scan, score_scene, spinning_crossing_scene

N = 360
STEP = 2 * math.pi / N
ANGLES = -math.pi + STEP * np.arange(N)
ALGORITHM_1 = {"track_layer": None}
"""The options below (but sweep compensation) are Algorithm 1's: they act without the track layer."""


def bank(config):
    return Bank(config, angle_min=-math.pi, angle_increment=STEP, n_points=N, range_max=8.0)


def score_driving(config, yaw_rate):
    """Detection rate, false reports per scan and median velocity error of a drive among walkers."""
    rate, false, _, velocity_error = score_scene(bank(config), driving_scene(ANGLES, speed=1.0, yaw_rate=yaw_rate))
    return rate, false, velocity_error


@pytest.mark.parametrize("yaw_rate", [0.0, 1.0])
@pytest.mark.parametrize("layer", ["track layer", "Algorithm 1"])
def test_driving_robot_finds_people_and_not_the_static_world(yaw_rate, layer):
    """Algorithm 1 with every option beats the paper's settings on every count; the track layer finds more
    (Algorithm 1 loses walkers behind pillars) and reports a few static things as moving while their
    tracks' velocities settle."""
    tracks = layer == "track layer"
    ours = score_driving(BankConfig.lidar(bank_size=6, **({} if tracks else ALGORITHM_1)), yaw_rate)
    paper = score_driving(BankConfig.paper_laserscan(bank_size=6), yaw_rate)
    rate, false, velocity_error = ours
    if tracks:
        assert rate >= 0.85 and rate > paper[0] and false <= 0.25 and velocity_error <= 0.12
        return
    assert rate >= 0.75
    assert false <= 0.2
    assert velocity_error <= 0.1
    assert false < 0.5 * paper[1]
    assert velocity_error < paper[2]


def test_ego_compensation_keeps_tracking_through_fast_turns():
    turning = BankConfig.lidar(bank_size=6, **ALGORITHM_1)
    with_compensation = score_driving(turning, 1.0)[0]
    without = score_driving(turning.replace(ego_compensation=False), 1.0)[0]
    assert with_compensation > without + 0.2


def test_shadow_suppression_keeps_walls_behind_a_walker_still():
    """In a room open behind the sensor (a closed room around it is one run of more than half a turn, which
    the centre estimate leaves out), the walker's shadow makes the walls next to it seem to move."""
    rng = np.random.default_rng(3)
    walls = room_walls(3.0, 3.0)[:3]
    scans = []
    for k in range(40):
        t = k / 11
        person = (2.0, -2.0 + 1.0 * t)  # 0.7 m in front of the wall at x = 3
        ranges = scan(ANGLES, circles=[(*person, 0.3)], walls=walls) + rng.normal(0.0, 0.01, N)
        scans.append((t, ranges, np.array(person)))

    def run(config):
        b = bank(config)
        found = false = reported_scans = 0
        for t, ranges, person in scans:
            out = b.add_scan(t, ranges, poses=dict.fromkeys(("base_link", "odom", "map"), (0.0, 0.0, 0.0)))
            if not b.ready:
                continue
            reported_scans += 1
            near = [np.linalg.norm(o.frames["map"].position - person) < 0.5 for o in out]
            found += any(near)
            false += near.count(False)
        return found / reported_scans, false / reported_scans

    suppressed = run(BankConfig.lidar(bank_size=6, **ALGORITHM_1))
    plain = run(BankConfig.lidar(bank_size=6, shadow_suppression=False, **ALGORITHM_1))
    paper = run(BankConfig.paper_laserscan(bank_size=6))
    assert suppressed[0] == 1.0 and plain[0] == 1.0
    assert paper[1] > 0.2 and plain[1] > 0.5  # the wall next to the shadow "moves"
    assert suppressed[1] <= 0.05


def test_move_beams_keeps_a_still_object_with_a_flickering_edge_beam_still():
    """A still 0.7 m object 5 m away whose edge beams graze it: with range noise they come and go, the run's
    centre jumps by half a beam gap and, over the bank's span, seems to move at about 0.2 m/s."""
    rng = np.random.default_rng(5)
    poses = dict.fromkeys(("base_link", "odom", "map"), (0.0, 0.0, 0.0))

    def reports(config, centre_at):
        b = bank(config)
        count = scans = 0
        for k in range(60):
            t = k / 11
            ranges = scan(ANGLES, circles=[(*centre_at(t), 0.35)], walls=[]) + rng.normal(0.0, 0.01, N)
            out = b.add_scan(t, ranges, poses=poses)
            if b.ready:
                scans += 1
                count += len(out)
        return count / scans

    def still(t):
        return (5.0, 0.0)

    def walking(t):
        return (5.0, -1.5 + 0.5 * t)

    ours = BankConfig.lidar(bank_size=6, **ALGORITHM_1)
    assert reports(ours.replace(move_beams=0.0), still) > 0.05
    assert reports(ours, still) == 0.0
    assert reports(ours, walking) >= 0.95


SPIN = 1 / (N * 11.0)  # a 360-beam lidar turning at 11 Hz: 0.25 ms from beam to beam


def score_spinning(config, time_increment, *, speed, **scene):
    """Detection rate and median position and velocity errors of a bank told ``time_increment``."""
    b = Bank(config, angle_min=-math.pi, angle_increment=STEP, n_points=N, range_max=8.0,
             time_increment=time_increment)
    rate, _, position, velocity = score_scene(b, spinning_crossing_scene(ANGLES, speed=speed, time_increment=SPIN, **scene))
    return rate, position, velocity


@pytest.mark.parametrize("speed", [1.0, 2.0])
def test_sweep_compensation_reports_a_spinning_lidars_objects_at_the_stamp(speed):
    config = BankConfig.lidar(bank_size=6, **ALGORITHM_1)
    rate, position_error, velocity_error = score_spinning(config, SPIN, speed=speed)
    _, naive_position, naive_velocity = score_spinning(config.replace(sweep_compensation=False), SPIN, speed=speed)
    assert rate == 1.0 and position_error < 0.03 and velocity_error < 0.06
    # Beam 180 (straight ahead) comes 45 ms after the stamp: the walker has gone on by 45 ms x speed.
    assert naive_position == pytest.approx(speed * 180 * SPIN, abs=0.03)
    assert position_error < 0.5 * naive_position and naive_velocity < 0.1


def test_sweep_compensation_on_a_driving_turning_sensor():
    config, motion = BankConfig.lidar(bank_size=6, **ALGORITHM_1), {"speed": 2.0, "sensor_speed": 0.5, "yaw_rate": 0.5}
    rate, position_error, velocity_error = score_spinning(config, SPIN, **motion)
    _, naive_position, _ = score_spinning(config.replace(sweep_compensation=False), SPIN, **motion)
    # The posed frames place the sensor-frame correction with the stamp's pose: shifting each frame by its own
    # velocity instead would leave the sensor's motion during the sweep in them (0.065 m here).
    assert rate == 1.0 and position_error < 0.03 and velocity_error < 0.1
    assert position_error < 0.5 * naive_position


@pytest.mark.parametrize("motion", [{"speed": 2.0}, {"speed": 2.0, "sensor_speed": 0.5, "yaw_rate": 0.5}])
def test_the_track_layer_takes_each_measurement_at_its_beams_time(motion):
    """The track layer's sweep compensation: returns placed where the sensor was, measurements at their time."""
    config = BankConfig.lidar(bank_size=6)
    rate, position_error, velocity_error = score_spinning(config, SPIN, **motion)
    _, naive_position, _ = score_spinning(config.replace(sweep_compensation=False), SPIN, **motion)
    assert rate == 1.0 and position_error < 0.045 and velocity_error < 0.1
    assert position_error < 0.75 * naive_position


def test_a_scan_may_give_its_own_time_increment():
    scene = list(spinning_crossing_scene(ANGLES, speed=2.0))  # beams taken at once
    still, told = bank(BankConfig.lidar(bank_size=6)), Bank(
        BankConfig.lidar(bank_size=6), angle_min=-math.pi, angle_increment=STEP, n_points=N, range_max=8.0,
        time_increment=SPIN,
    )
    reports = 0
    for t, ranges, pose, *_ in scene:
        a, b = still.add_scan(t, ranges, {"map": pose}), told.add_scan(t, ranges, {"map": pose}, time_increment=0.0)
        assert len(a) == len(b)
        if len(a):
            assert np.array_equal(a.frames["map"].positions, b.frames["map"].positions)
            reports += 1
    assert reports > 10


def test_sweep_compensation_is_an_improvement_and_time_increment_is_checked():
    assert BankConfig.lidar().sweep_compensation and not BankConfig.paper_laserscan().sweep_compensation
    make = lambda ti: Bank(BankConfig.lidar(), angle_min=-math.pi, angle_increment=STEP, n_points=N,  # noqa: E731
                           time_increment=ti)
    with pytest.raises(ValueError, match=r"time_increment must be a finite number \(s\) .* got nan"):
        make(math.nan)
    with pytest.raises(ValueError, match=r"at most 1 s \(LaserScan's time_increment, not its scan_time\), got 0.1"):
        make(0.1)
    with pytest.raises(TypeError, match="time_increment must be a number of seconds, got 'fast'"):
        make(SPIN).add_scan(0.0, np.full(N, 2.0), time_increment="fast")
    with pytest.raises(TypeError, match="sweep_compensation must be a bool"):
        BankConfig(sweep_compensation="yes")


def fast_crossing(config, *, yaw_rate=0.0, speed=4.0, distance=2.0):
    """Scans with the bank full in which a walker (r 0.3 m) crossing ``distance`` m ahead at ``speed`` is
    reported where it is, and the median error of its map velocity, seen by a lidar at 11 Hz driving at
    1 m/s along +x while turning at ``yaw_rate``."""
    b = bank(config)
    found = scans = 0
    errors = []
    for k in range(int(6.0 / speed * 11) + 1):
        t = k / 11
        walker, pose = (distance, -3.0 + speed * t), (1.0 * t, 0.0, yaw_rate * t)
        out = b.add_scan(t, scan(ANGLES, sensor=pose, circles=[(*walker, 0.3)], walls=room_walls(7.0, 5.0)),
                         poses={"odom": pose, "map": pose})
        if not b.ready:
            continue
        scans += 1
        near = [o for o in out if np.linalg.norm(np.subtract(o.frames["map"].position, walker)) < 0.5]
        if near:
            found += 1
            errors.append(np.linalg.norm(np.subtract(near[0].frames["map"].velocity, (0.0, speed))))
    return found / scans, float(np.median(errors)) if errors else math.inf


@pytest.mark.parametrize("yaw_rate", [0.0, 1.0, -1.0])
def test_predictive_seeding_keeps_a_fast_walker_tracked(yaw_rate):
    """At 4 m/s, 2 m ahead, the walker's middle beam moves by more than half its run from scan to scan
    near the closest approach: seeded at its own beam it is lost there, carried by its motion it is not."""
    config = BankConfig.lidar(bank_size=6, **ALGORITHM_1)
    rate, velocity_error = fast_crossing(config, yaw_rate=yaw_rate)
    without, _ = fast_crossing(config.replace(predictive_seeding=False), yaw_rate=yaw_rate)
    assert without <= 0.35
    assert rate >= 0.8 and velocity_error < 0.1


def test_predictive_seeding_changes_nothing_for_walkers_their_own_seed_keeps():
    config = BankConfig.lidar(bank_size=6, **ALGORITHM_1)
    rate, velocity_error = fast_crossing(config, speed=2.0)
    assert (rate, velocity_error) == fast_crossing(config.replace(predictive_seeding=False), speed=2.0)
    assert rate > 0.5 and velocity_error < 0.1
