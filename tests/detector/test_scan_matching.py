"""Point-to-line ICP against known geometry: exact motions recovered, drift bounded, degenerate scenes refused."""

import math

import numpy as np
import pytest

from detector.scan_matching import MatchConfig, ScanOdometry, match_scans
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


def test_a_corridor_leaves_the_motion_along_it_free_and_the_match_fails():
    corridor = [(np.array([-20.0, -1.0]), np.array([20.0, -1.0])), (np.array([-20.0, 1.0]), np.array([20.0, 1.0]))]
    reference = scan(ANGLES, (0.0, 0.0, 0.0), [], corridor, 8.0)
    current = scan(ANGLES, (0.2, 0.0, 0.0), [], corridor, 8.0)
    assert not match_scans(reference, current, GEOMETRY).converged
    odometry = ScanOdometry(GEOMETRY)
    assert odometry.update(reference) == (0.0, 0.0, 0.0)
    assert odometry.update(current) is None and odometry.failures == 1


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
