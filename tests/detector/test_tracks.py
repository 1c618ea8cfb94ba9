"""The track layer against known motion: velocities, stable ids through crossings and dropouts, bookkeeping, refusals."""

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from detector import track_kernels as tk
from detector import tracks
from detector.tracks import TrackConfig, Tracker

DT = 0.1


def run(truth, steps=40, noise=0.03, drop=lambda k, i: False, config=TrackConfig(), seed=0):
    """Feed ``truth(t)`` -> (K, 2) positions with noise; returns the tracker and every scan's TrackArray."""
    rng = np.random.default_rng(seed)
    tracker, reports = Tracker(config), []
    for k in range(steps):
        t = DT * k
        z = truth(t) + rng.normal(0.0, noise, truth(t).shape)
        keep = [i for i in range(len(z)) if not drop(k, i)]
        reports.append(tracker.update(t, z[keep]))
    return tracker, reports


def test_constant_velocity_walkers_are_tracked_with_their_velocities():
    _, reports = run(lambda t: np.array([[1.0 * t, 0.0], [5.0, 5.0 - 0.5 * t], [2.0, 2.0]]))
    last = reports[-1]
    assert len(last) == 3 and last.confirmed.all()
    order = np.argsort(last.ids)
    assert np.allclose(last.velocities[order], [[1.0, 0.0], [0.0, -0.5], [0.0, 0.0]], atol=0.25)
    assert list(last.moving[order]) == [True, True, False]
    assert np.all(np.linalg.eigvalsh(last.position_covariances) > 0)
    assert np.all(np.sqrt(last.position_covariances[:, 0, 0]) < 0.05)


def test_ids_survive_two_walkers_crossing():
    def truth(t):  # two people crossing at t = 2 s, 0.6 m apart in y when they pass
        return np.array([[-2.0 + 1.0 * t, 0.3], [2.0 - 1.0 * t, -0.3]])

    _, reports = run(truth, steps=40, noise=0.02)
    for report in reports[5:]:
        order = np.argsort(report.ids)
        assert report.positions[order][0, 1] > 0 > report.positions[order][1, 1]
    assert set(reports[-1].ids) == set(reports[5].ids) == {0, 1}


def test_a_track_coasts_through_missed_scans_and_is_deleted_after_max_coast():
    dropped = set(range(20, 23))  # 0.3 s unseen: within max_coast
    _, reports = run(lambda t: np.array([[1.0 * t, 0.0]]), steps=30, drop=lambda k, i: k in dropped)
    assert all(len(r) == 1 and r.ids[0] == 0 for r in reports)
    assert all(r.measurement[0] == -1 for r in reports[20:23])
    assert np.allclose(reports[22].positions[0], [2.2, 0.0], atol=0.15)  # predicted along its velocity
    tracker, reports = run(lambda t: np.array([[1.0 * t, 0.0]]), steps=30, drop=lambda k, i: k >= 15)
    assert len(reports[-1]) == 0 and len(tracker) == 0


def test_tentative_tracks_need_confirm_hits_and_die_after_tentative_coast():
    hits = TrackConfig().confirm_hits
    _, reports = run(lambda t: np.array([[0.0, 0.0]]), steps=hits + 1)
    assert [bool(r.confirmed[0]) for r in reports] == [False] * (hits - 1) + [True, True]
    _, reports = run(lambda t: np.array([[0.0, 0.0]]), steps=4, drop=lambda k, i: k == 1)  # one miss: 0.1 s
    assert reports[1].ids.tolist() == [0] and reports[3].ids.tolist() == [0]
    _, reports = run(lambda t: np.array([[0.0, 0.0]]), steps=5, drop=lambda k, i: k in (1, 2))  # 0.2 s
    assert len(reports[2]) == 0 and reports[3].ids.tolist() == [1]  # a new id: ids are never reused
    strict = TrackConfig(tentative_coast=0.0)
    _, reports = run(lambda t: np.array([[0.0, 0.0]]), steps=3, drop=lambda k, i: k == 1, config=strict)
    assert len(reports[1]) == 0 and reports[2].ids.tolist() == [1]


def test_a_measurement_outside_the_gate_starts_a_new_track():
    tracker = Tracker()
    for k in range(5):
        tracker.update(DT * k, np.array([[0.0, 0.0]]))
    report = tracker.update(0.5, np.array([[2.0, 0.0]]))
    assert sorted(report.ids.tolist()) == [0, 1]
    assert report.measurement[report.ids == 0][0] == -1


def test_per_measurement_noise_sets_the_position_uncertainty():
    tracker = Tracker()
    report = tracker.update(0.0, np.zeros((2, 2)) + [[0, 0], [3, 3]], noise=np.array([0.01, 0.2]))
    assert np.allclose(np.sqrt(report.position_covariances[:, 0, 0]), [0.01, 0.2])


@pytest.mark.parametrize(
    "stamp, positions, noise, error, fragment",
    [(0.0, np.zeros((1, 2)), None, ValueError, "not after"),
     (1.0, np.zeros((2, 3)), None, ValueError, r"shape \(K, 2\)"),
     (1.0, np.array([[np.nan, 0.0]]), None, ValueError, "finite"),
     (1.0, np.zeros((1, 2)), np.array([-1.0]), ValueError, "positive finite"),
     (True, np.zeros((1, 2)), None, TypeError, "stamp must be a number")],
)
def test_bad_input_is_refused_and_leaves_the_tracks_as_they_were(stamp, positions, noise, error, fragment):
    tracker = Tracker()
    tracker.update(0.0, np.zeros((1, 2)))
    with pytest.raises(error, match=fragment):
        tracker.update(stamp, positions, noise)
    assert len(tracker) == 1 and tracker.stamp == 0.0


def test_bad_settings_name_the_field():
    with pytest.raises(ValueError, match="tracks.gate"):
        TrackConfig(gate=0.0)
    with pytest.raises(TypeError, match="TrackConfig"):
        Tracker({"gate": 3.0})


def test_measurements_taken_after_the_stamp_update_the_track_where_it_was_then():
    """A spinning sensor's measurement 50 ms after the stamp of a walker at 2 m/s lies 0.1 m on."""
    tracker = Tracker(TrackConfig(measurement_noise=0.01))
    for k in range(30):
        t = DT * k
        tracker.update(t, np.array([[2.0 * (t + 0.05), 0.0]]), delays=np.array([0.05]))
    out = tracker.update(3.0, np.array([[6.1, 0.0]]), delays=np.array([0.05]))
    assert out.positions[0] == pytest.approx([6.0, 0.0], abs=0.01)
    assert out.velocities[0] == pytest.approx([2.0, 0.0], abs=0.05)
    with pytest.raises(ValueError, match="delays must be 1 finite times"):
        tracker.update(3.1, np.array([[6.3, 0.0]]), delays=np.array([np.nan]))


def test_a_covariance_long_along_a_wall_leaves_the_velocity_along_it_unknown():
    """A wall piece whose measured centre slides along the wall (x): that velocity stays too uncertain to move."""
    along = np.array([[[2.0**2, 0.0], [0.0, 0.05**2]]])
    tracker = Tracker()
    for k in range(20):
        out = tracker.update(DT * k, np.array([[0.1 * k, 3.0]]), along)
    assert not out.moving[0]
    assert out.velocity_covariances[0, 0, 0] > 5 * out.velocity_covariances[0, 1, 1]
    isotropic = Tracker()
    for k in range(20):
        plain = isotropic.update(DT * k, np.array([[0.1 * k, 3.0]]))
    assert plain.moving[0]
    with pytest.raises(ValueError, match="symmetric and positive definite"):
        tracker.update(2.5, np.array([[0.0, 3.0]]), np.array([[[1.0, 2.0], [0.0, 1.0]]]))


def test_two_tracks_of_one_object_merge_and_two_objects_passing_do_not():
    """A walker's two legs a step apart, moving alike, become one track; people passing each other stay two."""
    def legs(t):  # two measurements 0.45 m apart along the way, both at 1 m/s
        return np.array([[1.0 * t, 0.0], [1.0 * t + 0.45, 0.05]])

    _, reports = run(legs, steps=20, noise=0.02)
    assert reports[-1].confirmed.sum() == 1  # the other leg keeps starting tentative tracks
    _, reports = run(legs, steps=20, noise=0.02, config=TrackConfig(merge_distance=0.0))
    assert reports[-1].confirmed.sum() == 2


def _slowing(config, slow=0.3, steps=60, walker=True):
    """A track at 1 m/s that slows to ``slow`` m/s at scan 30 (noiseless): its moving flags from scan 25."""
    tracker, flags, x = Tracker(config), [], 0.0
    for k in range(steps):
        x += (1.0 if k < 30 else slow) * DT
        out = tracker.update(DT * k, np.array([[x, 0.0]]), walkers=np.array([walker]))
        flags.append(bool(out.moving[0]))
    return flags[25:]


def test_a_walkers_moving_track_stays_moving_down_to_still_sigmas_and_a_stopped_one_does_not():
    # 1 m/s passes 3 sigmas of its speed (~0.23 m/s); 0.3 m/s does not, but passes min_speed
    kept = _slowing(TrackConfig(moving_sigmas=3.0, still_sigmas=0.0))
    dropped = _slowing(TrackConfig(moving_sigmas=3.0, still_sigmas=3.0))
    assert all(kept)
    assert dropped[:5] == [True] * 5 and not any(dropped[-20:])
    stopped = _slowing(TrackConfig(moving_sigmas=3.0, still_sigmas=0.0), slow=0.0)
    assert not any(stopped[-20:])
    not_a_walker = _slowing(TrackConfig(moving_sigmas=3.0, still_sigmas=0.0), walker=False)
    assert not_a_walker == dropped  # what was never seen as a walker gets no such grace


def test_measurements_that_may_not_start_tracks_only_update_confirmed_ones():
    tracker = Tracker()
    weak = np.array([False])
    tracker.update(0.0, np.array([[1.0, 0.0]]), starts=weak)
    assert len(tracker) == 0  # it starts nothing
    hits = TrackConfig().confirm_hits
    tracker.update(0.1, np.array([[1.0, 0.0]]))  # a tentative track ...
    out = tracker.update(0.2, np.array([[1.0, 0.0]]), starts=weak)
    assert out.measurement.tolist() == [-1]  # ... is not updated by it
    for k in range(hits):
        out = tracker.update(0.3 + 0.1 * k, np.array([[1.0, 0.0]]))
    assert out.confirmed[0]
    out = tracker.update(0.9, np.array([[1.0, 0.0], [3.0, 0.0]]), starts=np.array([False, False]))
    assert out.measurement.tolist() == [0] and len(out) == 1  # the confirmed track takes it; the other is dropped
    with pytest.raises(ValueError, match="starts must be 1 booleans"):
        tracker.update(1.0, np.array([[1.0, 0.0]]), starts=np.array([1]))
    with pytest.raises(ValueError, match="walkers must be 1 booleans"):
        tracker.update(1.0, np.array([[1.0, 0.0]]), walkers=np.array([True, False]))
    assert tracker.stamp == 0.9


def test_still_sigmas_above_moving_sigmas_is_refused():
    with pytest.raises(ValueError, match="tracks.still_sigmas"):
        TrackConfig(moving_sigmas=1.0, still_sigmas=1.5)


class ReferenceTracker:
    """The tracker's rules in whole-array steps on arrays that grow and shrink each scan: the oracle for
    :class:`Tracker`'s buffers and compiled steps."""

    def __init__(self, config: TrackConfig) -> None:
        self.c, self.stamp, self.next_id = config, None, 0
        self.x, self.p, self.last_seen, self.width = np.zeros((0, 4)), np.zeros((0, 4, 4)), np.zeros(0), np.zeros(0)
        self.ids, self.hits = np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
        self.moving, self.walker = np.zeros(0, dtype=bool), np.zeros(0, dtype=bool)

    def update(self, stamp, z, r, tau, starts, walkers, widths) -> dict:
        c = self.c
        if self.stamp is not None:
            tk.predict_arrays(self.x, self.p, stamp - self.stamp, c.acceleration_noise)
        self.stamp = stamp
        tracks, paired = self._assign(z, r, tau, starts)
        if len(tracks):
            tk.kalman_update_arrays(self.x, self.p, tracks, z[paired], r[paired], tau[paired])
        measurement = np.full(len(self.x), -1, dtype=np.int64)
        measurement[tracks] = paired
        self.walker[tracks] |= walkers[paired]
        self.width[tracks], self.hits[tracks], self.last_seen[tracks] = widths[paired], self.hits[tracks] + 1, stamp
        new = np.setdiff1d(np.flatnonzero(starts), paired)
        p = np.zeros((len(new), 4, 4))
        p[:, :2, :2], p[:, 2, 2], p[:, 3, 3] = r[new], c.initial_speed**2, c.initial_speed**2
        columns = dict(x=np.column_stack((z[new], np.zeros((len(new), 2)))), p=p,
                       ids=np.arange(self.next_id, self.next_id + len(new)), hits=np.ones(len(new), dtype=np.int64),
                       last_seen=np.full(len(new), stamp), moving=np.zeros(len(new), dtype=bool),
                       walker=walkers[new], width=widths[new])
        self.next_id += len(new)
        measurement = np.concatenate((measurement, new))
        for name, rows in columns.items():
            setattr(self, name, np.concatenate((getattr(self, name), rows)))
        keep = tk.survivors_arrays(self.x, self.hits, self.ids, stamp - self.last_seen, c.confirm_hits, c.max_coast,
                                   c.tentative_coast, c.merge_distance, c.merge_speed)
        for name in columns:
            setattr(self, name, getattr(self, name)[keep])
        speed, sigma = tk.speeds_arrays(self.x, self.p)
        confirmed = self.hits >= c.confirm_hits
        sigmas = np.where(self.moving & self.walker, c.still_sigmas, c.moving_sigmas)
        self.moving = confirmed & (speed > c.min_speed) & (speed > sigmas * sigma)
        return dict(ids=self.ids, positions=self.x[:, :2], velocities=self.x[:, 2:],
                    position_covariances=self.p[:, :2, :2], velocity_covariances=self.p[:, 2:, 2:], speed_sigmas=sigma,
                    confirmed=confirmed, moving=self.moving, measurement=measurement[keep], hits=self.hits,
                    widths=self.width, walkers=self.walker)

    def _assign(self, z, r, tau, starts):
        none = np.zeros(0, dtype=np.int64)
        if not len(self.x) or not len(z):
            return none, none
        m2 = tk.gate_costs_arrays(self.x, self.p, z, r, tau, self.c.gate, self.c.max_gate_distance)
        allowed = np.isfinite(m2)
        allowed[np.ix_(self.hits < self.c.confirm_hits, ~starts)] = False
        rows, cols = linear_sum_assignment(np.where(allowed, m2, 1e9))
        good = allowed[rows, cols]
        return rows[good], cols[good]


def _busy_scene(steps: int = 80, seed: int = 11):
    """Per scan: stamp, positions, covariances, delays, starts, walkers, widths of walkers crossing, stopping,
    a person's two legs, clutter that comes and goes and missed measurements."""
    rng = np.random.default_rng(seed)
    start = rng.uniform(-3.0, 3.0, (6, 2))
    velocity = rng.uniform(-1.2, 1.2, (6, 2))
    velocity[5] = 0.0
    for k in range(steps):
        t = 0.09 * k + rng.uniform(0.0, 0.01)
        truth = start + velocity * min(t, 4.0 if k % 2 else 6.0)
        truth = np.vstack((truth, truth[0] + (0.4, 0.1), rng.uniform(-4.0, 4.0, (rng.integers(0, 4), 2))))
        seen = rng.random(len(truth)) > 0.15
        z = truth[seen] + rng.normal(0.0, 0.03, (seen.sum(), 2))
        root = rng.normal(0.0, 0.08, (len(z), 2, 2))
        r = root @ root.transpose(0, 2, 1) + 0.002 * np.eye(2)
        yield (t, z, r, rng.uniform(0.0, 0.05, len(z)), rng.random(len(z)) > 0.2, rng.random(len(z)) > 0.5,
               rng.uniform(0.05, 0.6, len(z)))


@pytest.mark.parametrize("compiled", [True, False], ids=["kernels", "whole-array twins"])
def test_the_tracker_gives_the_reference_tracks_scan_after_scan(monkeypatch, compiled):
    monkeypatch.setattr(tracks, "COMPILED", compiled)
    config = TrackConfig(confirm_hits=3)
    tracker, reference, ids, moved = Tracker(config), ReferenceTracker(config), set(), 0
    for t, z, r, tau, starts, walkers, widths in _busy_scene():
        out = tracker.update(t, z, r, tau, starts, walkers, widths)
        expected = reference.update(t, z, r, tau, starts, walkers, widths)
        for name, value in expected.items():
            got = getattr(out, name)
            assert got.shape == value.shape and got.dtype == value.dtype, name
            assert np.allclose(got, value, rtol=0.0, atol=1e-9), name
        ids |= set(out.ids.tolist())
        moved += int(out.moving.sum())
    assert len(ids) > 2 * len(out) and moved > 50  # tracks came and went; many moved
