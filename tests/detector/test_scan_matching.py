"""Point-to-line ICP against known geometry: exact motions recovered, drift bounded, degenerate scenes refused."""

import math

import numpy as np
import pytest

from detector.scan_matching import (
    FAR_FROM_PRIOR, FEW_PAIRS, FREE_DIRECTION, MatchConfig, ScanOdometry, match_scans,
)
from detector.transforms import compose, invert
from detector.segmentation import ScanGeometry
from tests.scenes import room_walls, scan

N = 360
GEOMETRY = ScanGeometry(-math.pi, 2 * math.pi / N, N)
ANGLES = -math.pi + 2 * math.pi / N * np.arange(N)
ROOM = room_walls(5.0, 3.0) + [(np.array([1.0, -1.0]), np.array([2.0, 0.5]))]


def test_one_match_recovers_the_sensor_motion_despite_a_walking_person():
    reference = scan(ANGLES, (0.0, 0.0, 0.0), [(2.5, 1.5, 0.3)], ROOM, 8.0)
    moved = (0.12, -0.05, 0.08)
    current = scan(ANGLES, moved, [(2.4, 1.6, 0.3)], ROOM, 8.0)
    result = match_scans(reference, current, GEOMETRY)
    assert result.converged
    assert np.allclose(result.pose[:2], moved[:2], atol=0.005)
    assert abs(result.pose[2] - moved[2]) < math.radians(0.2)


def test_odometry_over_fifty_noisy_scans_with_dropouts_drifts_under_two_percent():
    rng = np.random.default_rng(0)
    odometry = ScanOdometry(GEOMETRY)
    for k in range(50):
        truth = (0.05 * k, 0.01 * k, 0.02 * k)
        ranges = scan(ANGLES, truth, [(2.5 - 0.05 * k, 1.5, 0.3)], ROOM, 8.0) + rng.normal(0.0, 0.01, N)
        ranges[rng.random(N) < 0.3] = np.nan
        estimate = odometry.update(ranges)
    travelled = math.hypot(truth[0], truth[1])
    assert odometry.failures == 0
    assert math.hypot(estimate[0] - truth[0], estimate[1] - truth[1]) < 0.02 * travelled
    assert abs(estimate[2] - truth[2]) < math.radians(1.0)


CORRIDOR = [(np.array([-20.0, -1.0]), np.array([20.0, -1.0])), (np.array([-20.0, 1.0]), np.array([20.0, 1.0]))]


def test_a_corridor_leaves_the_motion_along_it_free_and_without_a_prior_the_match_fails():
    reference = scan(ANGLES, (0.0, 0.0, 0.0), [], CORRIDOR, 8.0)
    current = scan(ANGLES, (0.2, 0.0, 0.0), [], CORRIDOR, 8.0)
    result = match_scans(reference, current, GEOMETRY)
    assert not result.converged and result.failure == FREE_DIRECTION and not result.constrained
    odometry = ScanOdometry(GEOMETRY, predict=False, motion_sigma=(math.inf,) * 3)
    assert odometry.update(reference) == (0.0, 0.0, 0.0)
    assert odometry.update(current) is None and odometry.failures == 1
    assert odometry.failure_reasons == {FREE_DIRECTION: 1} and odometry.predictions == 0


def test_in_a_corridor_the_prior_gives_the_motion_along_it_and_the_walls_the_rest():
    """The walls fix the sideways offset and the turn; along the corridor the pose stays at the prior's."""
    truth = (0.2, 0.05, 0.03)
    reference = scan(ANGLES, (0.0, 0.0, 0.0), [], CORRIDOR, 8.0)
    current = scan(ANGLES, truth, [], CORRIDOR, 8.0)
    prior = (0.15, 0.0, 0.0)  # the predicted motion: right in nothing but the along-corridor part is not known
    result = match_scans(reference, current, GEOMETRY, prior, prior_sigma=(0.05, 0.05, 0.05))
    assert result.converged and not result.constrained
    assert result.pose[0] == pytest.approx(0.15, abs=0.005)
    assert result.pose[1] == pytest.approx(0.05, abs=0.002)
    assert result.pose[2] == pytest.approx(0.03, abs=math.radians(0.1))


def test_odometry_carries_the_velocity_through_a_corridor_without_features():
    """Posts along the first metres give the velocity; the bare corridor after them keeps it (the prior)."""
    posts = [(x, y, 0.1) for x, y in ((-0.5, -0.6), (0.5, 0.6), (1.5, -0.6), (2.5, 0.6))]
    odometry = ScanOdometry(GEOMETRY)
    for k in range(80):  # 1 m/s for 8 m; the 3 m view loses the last post 5.5 m in
        estimate = odometry.update(scan(ANGLES, (0.1 * k, 0.0, 0.0), posts, CORRIDOR, 3.0), 0.1 * k)
    assert odometry.failures == 0 and odometry.predictions == 0
    assert estimate[0] == pytest.approx(7.9, rel=0.05)
    assert abs(estimate[1]) < 0.01 and abs(estimate[2]) < math.radians(0.2)


def test_too_few_returns_fail_and_bad_shapes_raise():
    few = np.full(N, np.nan)
    few[:10] = 2.0
    assert not match_scans(few, few, GEOMETRY).converged
    with pytest.raises(ValueError, match=r"shape \(360,\)"):
        match_scans(np.ones(10), np.ones(N), GEOMETRY)
    with pytest.raises(ValueError, match="min_distance"):
        MatchConfig(min_distance=1.0, max_distance=0.5)


def test_a_sensor_standing_still_does_not_drift_over_many_noisy_scans():
    """Matches against a key scan, not the previous one: noise does not add up into a random walk."""
    rng = np.random.default_rng(1)
    odometry = ScanOdometry(GEOMETRY)
    clean = scan(ANGLES, (0.3, -0.2, 0.4), [], ROOM, 8.0)
    for _ in range(300):
        estimate = odometry.update(clean + rng.normal(0.0, 0.02, N))
    assert odometry.failures == 0
    assert math.hypot(estimate[0], estimate[1]) < 0.003 and abs(estimate[2]) < math.radians(0.1)


def test_a_match_that_settles_early_stops_early_at_the_narrowest_gate():
    reference = scan(ANGLES, (0.0, 0.0, 0.0), [], ROOM, 8.0)
    same = match_scans(reference, reference, GEOMETRY)
    assert same.converged and same.iterations < 5 and np.allclose(same.pose, 0.0, atol=1e-9)
    moved = (0.3, 0.1, 0.1)
    far = match_scans(reference, scan(ANGLES, moved, [], ROOM, 8.0), GEOMETRY)
    assert far.converged and np.allclose(far.pose, moved, atol=1e-3)


def test_key_scan_settings_are_checked():
    with pytest.raises(ValueError, match="key_distance"):
        ScanOdometry(GEOMETRY, key_distance=-1.0)
    with pytest.raises(ValueError, match="key_angle"):
        ScanOdometry(GEOMETRY, key_angle=4.0)


# ------------------------------------------------------------ a sparse outdoor view, a person followed
VIEW = ScanGeometry(-0.6, 0.00614, 245)
"""An 86 degree view of 245 beams, as a robot's front lidar outdoors."""


def sparse_run(person: bool, scans: int = 100) -> tuple[list[tuple[float, float, float]], list[np.ndarray]]:
    """A sensor driving at 0.7 m/s, turning gently, among thin posts seen up to 5.6 m away (a few each scan),
    noisy and with a fifth of the beams dropped; with ``person``, someone walking 1.7 m ahead of it."""
    rng = np.random.default_rng(0)
    posts = list(zip(rng.uniform(-2, 30, 150), rng.uniform(-6, 6, 150), rng.uniform(0.03, 0.12, 150)))
    wall = [(np.array([0.0, 7.0]), np.array([30.0, 7.0]))]
    poses, runs = [(0.0, 0.0, 0.0)], []
    for k in range(scans):
        x, y, yaw = poses[-1]
        if k:
            poses.append((x + 0.07 * math.cos(yaw), y + 0.07 * math.sin(yaw), yaw + 0.025 * math.cos(0.02 * k)))
            x, y, yaw = poses[-1]
        ahead = [(x + 1.7 * math.cos(yaw), y + 1.7 * math.sin(yaw), 0.2)] if person else []
        ranges = scan(VIEW.angles(), poses[-1], posts + ahead, wall, 5.6) + rng.normal(0.0, 0.01, VIEW.n_points)
        ranges[rng.random(VIEW.n_points) < 0.2] = np.nan
        runs.append(ranges)
    return poses, runs


def odometry_error(odometry: ScanOdometry, poses: list, runs: list) -> tuple[float, float]:
    """Position (m) and heading (rad) error of the last pose; inf if the odometry lost it."""
    for k, ranges in enumerate(runs):
        estimate = odometry.update(ranges, 0.1 * k)
    if estimate is None:
        return math.inf, math.inf
    truth = poses[-1]
    return math.hypot(estimate[0] - truth[0], estimate[1] - truth[1]), abs(math.remainder(estimate[2] - truth[2], math.tau))


@pytest.mark.parametrize(("person", "metres", "degrees"), [(False, 0.05, 2.0), (True, 0.4, 12.0)])
def test_a_sparse_view_of_posts_is_followed_over_seven_metres(person: bool, metres: float, degrees: float):
    """Alone among the posts the sensor is followed closely; with the person ahead, whose returns outnumber the
    posts', less so: the turn drifts where matches do not settle and the pose is predicted."""
    poses, runs = sparse_run(person)
    odometry = ScanOdometry(VIEW)
    position, heading = odometry_error(odometry, poses, runs)
    assert position < metres and heading < math.radians(degrees), (position, heading, odometry.failure_reasons)
    assert odometry.predictions <= 10  # matches that did not settle
    # without the prior and the prediction, matches of so few points fail and the odometry loses scans
    bare = ScanOdometry(VIEW, motion_sigma=(math.inf,) * 3, predict=False, co_moving_distance=math.inf)
    odometry_error(bare, poses, runs)
    assert bare.failures >= 4


def test_a_person_walking_along_ahead_is_left_out_and_does_not_hold_the_sensor_back():
    """Seen from the sensor the person stands still; matched, they would pull the motion towards none."""
    poses, runs = sparse_run(person=True)
    odometry = ScanOdometry(VIEW)
    position, heading = odometry_error(odometry, poses, runs)
    kept = ScanOdometry(VIEW, co_moving_distance=math.inf)
    kept_position, kept_heading = odometry_error(kept, poses, runs)
    assert odometry.co_moving > 10 * len(runs)  # ~20 returns a scan are the person's; dropouts beside them hide some
    assert position < 0.4 and heading < math.radians(12.0)
    assert kept_position > 2 * position and kept_heading > math.radians(40.0)


def test_matching_against_the_last_three_key_scans_follows_a_sparse_view_closer_than_against_one():
    poses, runs = sparse_run(person=False)
    position, _ = odometry_error(ScanOdometry(VIEW), poses, runs)
    one_position, _ = odometry_error(ScanOdometry(VIEW, map_keys=1), poses, runs)
    assert position < 0.05 and one_position > 3 * position


# ------------------------------------------------------------ prediction where the scans give nothing
def test_where_scans_give_nothing_the_velocity_fades_to_standing_still_over_the_coast_time():
    odometry = ScanOdometry(GEOMETRY, coast_time=1.0)
    for k in range(20):  # 0.5 m/s along x
        estimate = odometry.update(scan(ANGLES, (0.05 * k, 0.0, 0.0), [], ROOM, 8.0), 0.1 * k)
    assert not odometry.predicted and estimate[0] == pytest.approx(0.95, abs=0.005)
    blank = np.full(N, np.inf)
    for k in range(20, 35):
        estimate = odometry.update(blank, 0.1 * k)
        assert odometry.predicted and estimate is not None
    # steps of 0.05 m, then 0.045, 0.040, ... 0.005, then none: 0.05 * (1 + 0.9 + ... + 0.1) = 0.275 m past 0.95
    assert estimate[0] == pytest.approx(0.95 + 0.05 + 0.225, abs=0.005)
    assert odometry.predictions == odometry.failures == 15 and odometry.failure_reasons == {FEW_PAIRS: 15}
    assert odometry.matches == 34


def test_without_prediction_a_failed_match_gives_no_pose():
    odometry = ScanOdometry(GEOMETRY, predict=False)
    odometry.update(scan(ANGLES, (0.0, 0.0, 0.0), [], ROOM, 8.0))
    assert odometry.update(np.full(N, np.inf)) is None and not odometry.predicted
    assert odometry.failures == 1 and odometry.predictions == 0


def test_a_match_far_from_its_prior_fails():
    reference = scan(ANGLES, (0.0, 0.0, 0.0), [], ROOM, 8.0)
    current = scan(ANGLES, (0.2, 0.0, 0.0), [], ROOM, 8.0)
    near = match_scans(reference, current, GEOMETRY, (0.18, 0.0, 0.0), prior_sigma=(0.05, 0.05, 0.05))
    assert near.converged and near.pose[0] == pytest.approx(0.2, abs=0.005)
    far = match_scans(reference, current, GEOMETRY, (0.0, 0.0, 0.0), prior_sigma=(0.01, 0.01, 0.01))
    assert not far.converged and far.failure == FAR_FROM_PRIOR


# ------------------------------------------------------------ a real recording: the sensor stood still
def test_on_the_stationary_real_recording_the_odometry_stays_within_two_centimetres():
    from detector.bag import read_messages
    from tests.conftest import real_scan

    scans = list(read_messages(real_scan("leg_tracker_demo_stationary_simple_environment.bag"), ["/scan"]))
    first = scans[0]
    odometry = ScanOdometry(ScanGeometry(first.angle_min, first.angle_increment, first.ranges.shape[0]))
    worst_position = worst_heading = 0.0
    for message in scans:
        x, y, yaw = odometry.update(message.ranges, message.stamp)
        worst_position, worst_heading = max(worst_position, math.hypot(x, y)), max(worst_heading, abs(yaw))
    assert odometry.failures == 0
    assert worst_position < 0.02 and worst_heading < math.radians(0.5)


# ------------------------------------------------------------ settings
@pytest.mark.parametrize(
    ("make", "error", "message"),
    [
        (lambda: MatchConfig(point_sigma=0.0), ValueError, "point_sigma"),
        (lambda: MatchConfig(prior_gate=-1.0), ValueError, "prior_gate"),
        (lambda: MatchConfig(min_pairs=2), ValueError, "min_pairs"),
        (lambda: ScanOdometry(GEOMETRY, coast_time=-1.0), ValueError, "coast_time"),
        (lambda: ScanOdometry(GEOMETRY, scan_period=0.0), ValueError, "scan_period"),
        (lambda: ScanOdometry(GEOMETRY, predict="yes"), TypeError, "predict"),
        (lambda: ScanOdometry(GEOMETRY, motion_sigma=(0.1, 0.1)), ValueError, "three standard deviations"),
        (lambda: ScanOdometry(GEOMETRY, motion_sigma=(0.1, 0.0, 0.1)), ValueError, "prior_sigma y"),
        (lambda: ScanOdometry(GEOMETRY, co_moving_distance=0.0), ValueError, "co_moving_distance"),
        (lambda: ScanOdometry(GEOMETRY, co_moving_width=math.nan), ValueError, "co_moving_width"),
        (lambda: ScanOdometry(GEOMETRY, map_keys=0), ValueError, "map_keys"),
        (lambda: ScanOdometry(GEOMETRY, map_keys=2.5), TypeError, "map_keys"),
        (lambda: ScanOdometry(GEOMETRY).update(np.ones(N), math.nan), ValueError, "stamp"),
        (lambda: match_scans(np.ones(N), np.ones(N), GEOMETRY, prior_sigma=(0.1, -1.0, 0.1)), ValueError, "prior_sigma y"),
    ],
)
def test_bad_settings_are_refused_naming_the_field(make, error, message):
    with pytest.raises(error, match=message):
        make()


def test_a_few_posts_fix_the_motion_along_a_wall_that_outnumbers_them():
    """Over a hundred wall points fit at any shift along the wall; three posts' residuals must not be cut
    as outliers of the wall's."""
    wall = [(np.array([-3.0, 3.0]), np.array([13.0, 3.0]))]
    posts = [(1.0, -1.5, 0.1), (3.0, 1.2, 0.08), (4.5, -2.0, 0.12)]
    reference = scan(ANGLES, (0.0, 0.0, 0.0), posts, wall, 6.0)
    moved = (0.07, 0.0035, 0.0)
    result = match_scans(reference, scan(ANGLES, moved, posts, wall, 6.0), GEOMETRY)
    assert result.converged and result.constrained
    assert result.pose[0] == pytest.approx(0.07, abs=0.01)  # the posts' curved faces shift a little as seen
    assert np.allclose(result.pose[1:], moved[1:], atol=0.001)
