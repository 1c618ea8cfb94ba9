"""The lidar failure model against its definition: detection by intensity, mixed edge returns, quantisation, encodings."""

import math

import numpy as np
import pytest

from mof_env.lidar_faults import SURFACES, LidarFaults, apply_faults, surface

FAULTS = LidarFaults()


def probability(r, incidence=0.0, name="white_wall", faults=FAULTS):
    s = surface(name)
    r = np.atleast_1d(np.asarray(r, dtype=float))
    return faults.return_probability(r, np.full(r.shape, incidence), np.full(r.shape, s.reflectivity),
                                     np.full(r.shape, s.glossiness))


def test_a_white_surface_returns_half_the_time_at_the_detection_range():
    one = np.ones(1)
    assert FAULTS.return_probability(np.array([FAULTS.detection_range]), 0 * one, one, 0 * one)[0] == pytest.approx(0.5)
    # reflectivity 0.85 at that range: the log-normal threshold's share below ln(0.85)
    expected = 0.5 + 0.5 * math.erf(math.log(0.85) / (FAULTS.detection_spread * math.sqrt(2)))
    assert probability(FAULTS.detection_range)[0] == pytest.approx(expected)


def test_returns_fade_with_range_incidence_and_darkness():
    ranges = np.array([1.0, 3.0, 5.0, 8.0])
    white, dark = probability(ranges), probability(ranges, name="dark_fabric")
    assert np.all(np.diff(white) <= 0) and np.all(np.diff(dark) <= 0)
    assert np.all(dark <= white) and dark[-1] < 0.01 < 0.9 < white[-2]
    assert probability(5.0, incidence=math.radians(80))[0] < probability(5.0)[0]
    assert probability(3.0, incidence=math.pi / 2)[0] == 0.0  # grazing: nothing comes back


def test_glass_returns_only_near_its_normal():
    assert probability(1.0, 0.0, "glass")[0] > 0.9
    assert probability(1.0, math.radians(30), "glass")[0] < 0.05


def test_nothing_hit_is_never_a_return():
    assert probability(np.inf)[0] == 0.0


def test_mixed_returns_lie_between_the_two_sides_of_an_edge_and_only_there():
    rng = np.random.default_rng(1)
    faults = LidarFaults(mixed_probability=1.0, detection_range=1000.0, resolution=0.0)
    exact = np.r_[np.full(10, 2.0), np.full(10, 5.0)]
    out = apply_faults(exact, np.zeros(20), np.ones(20), np.zeros(20), faults, rng, 0.1, 8.0)
    assert 2.0 < out[10] < 5.0  # the far beam at the edge
    assert np.array_equal(np.delete(out, 10), np.delete(exact, 10))


def test_quantisation_and_no_return_encodings():
    rng = np.random.default_rng(2)
    exact = np.array([1.23456, 2.5, np.inf, 0.05, 9.0])
    for code, expected in (("inf", math.inf), ("zero", 0.0), ("max", 8.001)):
        faults = LidarFaults(detection_range=1000.0, mixed_probability=0.0, no_return=code)
        out = apply_faults(exact, np.zeros(5), np.ones(5), np.zeros(5), faults, rng, 0.1, 8.0)
        assert out[0] == pytest.approx(1.235) and out[1] == 2.5
        assert np.all((out[2:] == expected))
    faults = LidarFaults(detection_range=1000.0, mixed_probability=0.0, no_return="nan")
    assert np.isnan(apply_faults(exact, np.zeros(5), np.ones(5), np.zeros(5), faults, rng, 0.1, 8.0)[2:]).all()


def test_dropouts_match_the_probability_over_many_beams():
    rng = np.random.default_rng(3)
    exact = np.full(20000, 6.0)
    trousers = SURFACES["trousers"]
    faults = LidarFaults(mixed_probability=0.0)
    out = apply_faults(exact, np.zeros(exact.size), np.full(exact.size, trousers.reflectivity), np.zeros(exact.size),
                       faults, rng, 0.1, 8.0)
    expected = probability(6.0, name="trousers")[0]
    assert np.isfinite(out).mean() == pytest.approx(expected, abs=0.02)


@pytest.mark.parametrize(
    "make, fragment",
    [(lambda: surface("velvet"), "surface must be one of"),
     (lambda: LidarFaults(mixed_probability=1.5), "faults.mixed_probability"),
     (lambda: LidarFaults(no_return="minus"), "faults.no_return must be one of"),
     (lambda: LidarFaults(detection_range=-1.0), "faults.detection_range")],
)
def test_bad_settings_name_the_field_and_the_valid_values(make, fragment):
    with pytest.raises(ValueError, match=fragment):
        make()


def test_the_compiled_and_the_array_edge_finders_agree_bit_for_bit():
    from mof_env.lidar_faults import mixed_edges_arrays, mixed_edges_loop

    rng = np.random.default_rng(7)
    for _ in range(50):
        r = np.where(rng.random(360) < 0.1, np.inf, rng.uniform(0.1, 9.0, 360))
        r[rng.random(360) < 0.3] = 2.0
        r[rng.random(360) < 0.02] = np.nan
        chance = rng.random(359)
        arrays, loop = mixed_edges_arrays(r, chance, 0.5, 0.3), mixed_edges_loop(r, chance, 0.5, 0.3)
        assert len(arrays[0]) > 10
        for a, b in zip(arrays, loop):
            np.testing.assert_array_equal(a, b)
