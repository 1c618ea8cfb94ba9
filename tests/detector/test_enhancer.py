"""Algorithm 2: confidence enhancement across sources, on two banks seeing one scene."""

import math

import numpy as np
import pytest

from detector import Bank, BankConfig, ConfidenceEnhancer, ConstantConfidence
from tests.scenes import scan

N = 360
STEP = 2 * math.pi / N
ANGLES = -math.pi + STEP * np.arange(N)


def two_sources(confidences=(0.6, 0.7), offset=(0.0, 0.0), stamp_shift=0.0):
    """Two lidars, the second mounted ``offset`` from the first, seeing one walker; latest arrays (Algorithm 1's
    banks, which report from their fourth scan)."""
    banks = [
        Bank(BankConfig.lidar(bank_size=4, th_conf_min=0.0, track_layer=None), angle_min=-math.pi, angle_increment=STEP,
             n_points=N, name=name, confidence=ConstantConfidence(c))
        for name, c in zip(("front", "rear"), confidences)
    ]
    outs = [None, None]
    for k in range(4):
        t = 0.1 * k
        person = (2.0, -0.5 + t)
        for i, (b, dx) in enumerate(zip(banks, (0.0, offset[0]))):
            sensor = (dx, offset[1] * i, 0.0)
            ranges = scan(ANGLES, sensor=sensor, circles=[(*person, 0.3)])
            outs[i] = b.add_scan(t + stamp_shift * i, ranges, poses={"map": sensor, "odom": sensor, "base_link": sensor})
    return outs


def test_matching_objects_gain_the_mean_confidence_of_their_matches():
    front, rear = two_sources(offset=(0.02, 0.0))
    assert len(front) == len(rear) == 1
    enhancer = ConfidenceEnhancer(["front", "rear"])
    first = enhancer.add("front", front)
    assert first.confidence[0] == pytest.approx(0.6)  # nothing cached from the other source yet
    second = enhancer.add("rear", rear)
    assert second.confidence[0] == pytest.approx(min(1.0, 0.7 + 0.6))
    again = enhancer.add("front", front)
    assert again.confidence[0] == pytest.approx(min(1.0, 0.6 + 0.7))
    assert enhancer.latest("front") is front


def test_three_sources_average_their_matches_and_cap_at_one():
    front, rear = two_sources(confidences=(0.2, 0.3))
    enhancer = ConfidenceEnhancer(["a", "b", "c"])
    enhancer.add("a", front)
    enhancer.add("b", rear)
    third = enhancer.add("c", front.with_confidence(np.array([0.1])))
    assert third.confidence[0] == pytest.approx(0.1 + (0.2 + 0.3) / 2)
    capped = ConfidenceEnhancer(["a", "b"])
    capped.add("a", front.with_confidence(np.array([0.9])))
    assert capped.add("b", rear.with_confidence(np.array([0.8]))).confidence[0] == 1.0


def test_objects_too_far_apart_or_too_late_do_not_match():
    front, rear = two_sources()
    moved = ConfidenceEnhancer(["front", "rear"], th_pos=0.1)
    shifted = rear.select(np.array([True]))
    positions = shifted.frame("map").positions
    positions += [0.3, 0.0]  # 0.3 m away in map: no match
    moved.add("front", front)
    assert moved.add("rear", shifted).confidence[0] == pytest.approx(0.7)
    late_front, late_rear = two_sources(stamp_shift=0.25)
    late = ConfidenceEnhancer(["front", "rear"])
    late.add("front", late_front)
    assert late.add("rear", late_rear).confidence[0] == pytest.approx(0.7)


def test_bad_use_is_reported():
    front, _ = two_sources()
    with pytest.raises(ValueError, match="distinct"):
        ConfidenceEnhancer(["a", "a"])
    with pytest.raises(ValueError, match="th_pos"):
        ConfidenceEnhancer(["a", "b"], th_pos=-1)
    enhancer = ConfidenceEnhancer(["a", "b"])
    with pytest.raises(ValueError, match="unknown source 'c'"):
        enhancer.add("c", front)
    no_map = Bank(BankConfig.lidar(bank_size=2, th_conf_min=0.0, track_layer=None), angle_min=-math.pi, angle_increment=STEP,
                  n_points=N, confidence=ConstantConfidence(1.0))
    out = None
    for k in range(2):
        out = no_map.add_scan(0.1 * k, scan(ANGLES, circles=[(2.0, -0.5 + 0.1 * k, 0.3)]))
    assert len(out) == 1
    with pytest.raises(ValueError, match="without the 'map' frame"):
        enhancer.add("a", out)


def test_extrapolation_matches_sources_that_are_not_in_step():
    """Two scanners 80 ms apart see a walker at 2 m/s: 16 cm apart unless moved to one stamp."""
    banks = [
        Bank(BankConfig.lidar(bank_size=4, th_conf_min=0.0, track_layer=None), angle_min=-math.pi, angle_increment=STEP,
             n_points=N, name=name, confidence=ConstantConfidence(0.5))
        for name in ("a", "b")
    ]
    outs = [None, None]
    for k in range(5):
        for i, b in enumerate(banks):
            t = 0.1 * k + 0.08 * i
            ranges = scan(ANGLES, circles=[(2.0, -1.0 + 2.0 * t, 0.3)])
            outs[i] = b.add_scan(t, ranges, poses=dict.fromkeys(("map", "odom", "base_link"), (0.0, 0.0, 0.0)))
    a, b = outs
    assert len(a) == len(b) == 1
    gap = np.linalg.norm(a.frame("map").positions[0] - b.frame("map").positions[0])
    assert 0.12 < gap < 0.2
    for enhancer, raised in ((ConfidenceEnhancer(["a", "b"]), 1.0), (ConfidenceEnhancer.paper(["a", "b"]), 0.5)):
        enhancer.add("a", a)
        assert enhancer.add("b", b).confidence[0] == pytest.approx(raised)


@pytest.mark.parametrize("array", [[1, 2], None, {"map": [0.0, 0.0]}, np.zeros((1, 2))])
def test_an_enhancer_given_something_else_than_an_array_raises_a_type_error(array):
    enhancer = ConfidenceEnhancer(["cam", "lidar"])
    with pytest.raises(TypeError, match="source 'cam': expected a MovingObjectArray"):
        enhancer.add("cam", array)
    assert enhancer.latest("cam") is None


@pytest.mark.parametrize("confidence", [math.nan, -0.1, 1.5, math.inf])
def test_confidences_outside_zero_to_one_are_rejected_and_not_cached(confidence):
    front, rear = two_sources()
    enhancer = ConfidenceEnhancer(["front", "rear"])
    enhancer.add("rear", rear)
    with pytest.raises(ValueError, match="source 'front': confidences must lie in \\[0, 1\\]"):
        enhancer.add("front", front.with_confidence(np.array([confidence])))
    assert enhancer.latest("front") is None
    assert enhancer.add("rear", rear).confidence[0] == pytest.approx(0.7)  # nothing to match: unchanged


def test_non_finite_positions_or_stamps_are_rejected():
    front, _ = two_sources()
    enhancer = ConfidenceEnhancer(["front", "rear"])
    broken = front.select(np.array([True]))
    broken.frame("map").velocities[0, 0] = math.nan
    with pytest.raises(ValueError, match="positions and velocities in 'map' must be finite"):
        enhancer.add("front", broken)
    with pytest.raises(ValueError, match="stamp must be finite"):
        enhancer.add("front", front._replace(stamp=math.inf))
    for kwargs, error in ((dict(th_dt=math.nan), ValueError), (dict(frame=3), TypeError),
                          (dict(extrapolate="no"), TypeError), (dict(th_vel="1"), TypeError)):
        with pytest.raises(error):
            ConfidenceEnhancer(["a"], **kwargs)
