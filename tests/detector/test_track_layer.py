"""The track layer against simulated walkers on legs with known truth: found, one track each, walls left out."""

import json
import math

import numpy as np
import pytest

from detector.track_layer import TrackLayer, TrackLayerConfig
from mof_env.gait import Gait, GaitConfig
from tests.scenes import room_walls, scan

N = 720
INC = 2 * math.pi / N
ANGLES = -math.pi + INC * np.arange(N)
WALLS = room_walls(6.0, 4.0)
START = np.array([[-5.0, 1.0], [3.0, -3.5], [4.0, 3.0]])
VELOCITY = np.array([[1.0, 0.0], [0.0, 0.6], [-1.3, -0.3]])
DT = 0.1


def tracker() -> TrackLayer:
    return TrackLayer(TrackLayerConfig(), angle_min=-math.pi, angle_increment=INC, n_points=N,
                         range_min=0.1, range_max=8.0)


def walk(people=START, velocity=VELOCITY, steps=100, drop=0.0, sensor_at=lambda t: (-2.0, -0.5, 0.0), seed=0):
    """Walkers on two legs in a walled room, scanned at 10 Hz; yields (t, truth, sensor pose, ranges)."""
    rng = np.random.default_rng(seed)
    headings = np.arctan2(velocity[:, 1], velocity[:, 0])
    gait = Gait(GaitConfig(), people, headings)
    for k in range(steps):
        t = DT * k
        for sub in range(1, 11):  # the gait at 100 Hz
            feet = gait.update(DT / 10, people + velocity * (t - DT + sub * DT / 10), velocity, headings)
        sensor = sensor_at(t)
        ranges = scan(ANGLES, sensor, [(x, y, 0.06) for x, y in feet.reshape(-1, 2)], WALLS, 8.0)
        ranges = ranges + rng.normal(0.0, 0.01, N)
        ranges[rng.random(N) < drop] = np.nan
        yield t, people + velocity * t, sensor, ranges


def score(steps=100, **kwargs):
    """Recall of moving tracks within 0.5 m, false moving tracks per scan and the median velocity error."""
    people = tracker()
    found = ghosts = scored = 0
    errors = []
    for k, (t, truth, sensor, ranges) in enumerate(walk(steps=steps, **kwargs)):
        out = people.add_scan(t, ranges, sensor)
        if k < 20:  # the static memory and the tracks settle
            continue
        scored += 1
        positions, velocities = out.positions[out.moving], out.velocities[out.moving]
        d = np.hypot(*(positions[None, :, :] - truth[:, None, :]).transpose(2, 0, 1))  # (people, tracks)
        for i in range(len(truth)):
            if d.shape[1] and d[i].min() < 0.5:
                found += 1
                errors.append(float(np.hypot(*(velocities[d[i].argmin()] - VELOCITY[i]))))
        ghosts += int((d.min(axis=0) > 0.5).sum()) if d.shape[1] else 0
    return found / (scored * len(START)), ghosts / scored, float(np.median(errors))


def test_walkers_on_legs_are_found_with_their_velocities_and_walls_are_not():
    recall, ghosts, velocity_error = score()
    assert recall >= 0.85
    assert ghosts <= 0.05
    assert velocity_error <= 0.2


def test_a_moving_turning_sensor_finds_them_too():
    recall, ghosts, velocity_error = score(sensor_at=lambda t: (-2.0 + 0.5 * t, -0.5, 0.15 * t))
    assert recall >= 0.8 and ghosts <= 0.2 and velocity_error <= 0.25


def test_each_walker_keeps_one_track_id():
    people = tracker()
    ids = [set() for _ in START]
    for k, (t, truth, sensor, ranges) in enumerate(walk(steps=80)):
        out = people.add_scan(t, ranges, sensor)
        if k < 20:
            continue
        for i, p in enumerate(truth):
            d = np.hypot(*(out.positions - p).T)
            if d.size and d.min() < 0.4:
                ids[i].add(int(out.ids[d.argmin()]))
    assert all(1 <= len(s) <= 2 for s in ids)


def test_legs_are_paired_into_persons():
    people = tracker()
    for t, truth, sensor, ranges in walk(steps=30):
        measured = people.measure(t, ranges, sensor)
    assert (measured.legs == 2).sum() >= 1
    pairs = measured.positions[measured.legs == 2]
    assert np.all(np.hypot(*(pairs[:, None, :] - truth[None, :, :]).transpose(2, 0, 1)).min(axis=1) < 0.3)


def _far_walker_found(track_beams: int, steps: int = 80) -> float:
    """Share of scans (after two seconds) in which a walker 4.8-5.6 m from a 360-beam lidar has a moving
    track within 0.5 m: at that range each leg falls between beams or gives one return, which, without
    ``min_object_width``, starts no track."""
    n = 360
    angles = -math.pi + 2 * math.pi / n * np.arange(n)
    layer = TrackLayer(TrackLayerConfig(track_beams=track_beams, min_object_width=None), angle_min=-math.pi,
                       angle_increment=2 * math.pi / n, n_points=n, range_min=0.1, range_max=8.0)
    start, velocity = np.array([[-3.0, 4.8]]), np.array([[1.0, 0.0]])
    gait, rng, found = Gait(GaitConfig(), start, np.zeros(1)), np.random.default_rng(0), 0
    for k in range(steps):
        t = DT * k
        for sub in range(1, 11):
            feet = gait.update(DT / 10, start + velocity * (t - DT + sub * DT / 10), velocity, np.zeros(1))
        ranges = scan(angles, (0.0, 0.0, 0.0), [(x, y, 0.06) for x, y in feet.reshape(-1, 2)], room_walls(9.0, 7.0), 8.0)
        out = layer.add_scan(t, ranges + rng.normal(0.0, 0.01, n), (0.0, 0.0, 0.0))
        d = np.hypot(*(out.positions[out.moving] - (start[0] + velocity[0] * t)).T)
        found += k >= 20 and bool(len(d)) and d.min() < 0.5
    return found / (steps - 20)


def test_legs_of_one_return_keep_a_far_walker_tracked():
    assert _far_walker_found(track_beams=1) >= 0.95
    assert _far_walker_found(track_beams=2) <= 0.75  # without them the track is lost between scans of two


def _two_return_legs(min_object_width: float | None) -> tuple[bool, bool, bool]:
    """On a 360-beam lidar (1 degree: an object 0.12 m wide spans 1.4 beams at 5 m, 6.9 at 1 m), with
    ``min_beams`` 3, legs of two returns each: whether a pair 5 m away starts a track, whether a lone one
    5 m away is measured at all, and whether a pair 1 m away starts a track."""
    n = 360
    layer = TrackLayer(TrackLayerConfig(min_beams=3, min_object_width=min_object_width, static=None),
                       angle_min=-math.pi, angle_increment=2 * math.pi / n, n_points=n, range_min=0.1, range_max=8.0)
    ranges = np.full(n, np.inf)
    ranges[[90, 91, 94, 95]], ranges[[92, 93]] = 5.0, 7.0  # a pair of legs at (0, -5), the background between
    ranges[[180, 181]] = 5.0  # a lone leg at (5, 0)
    ranges[[270, 271, 274, 275]], ranges[[272, 273]] = 1.0, 3.0  # a pair at (0, 1)
    measured = layer.measure(0.0, ranges)

    def near(x: float, y: float) -> np.ndarray:
        return np.hypot(measured.positions[:, 0] - x, measured.positions[:, 1] - y) < 0.4

    far_pair, near_pair = near(0.0, -5.0) & (measured.legs == 2), near(0.0, 1.0) & (measured.legs == 2)
    assert far_pair.sum() == 1 and near_pair.sum() == 1
    return bool(measured.starts[far_pair][0]), bool(near(5.0, 0.0).any()), bool(measured.starts[near_pair][0])


def test_min_object_width_lets_far_legs_of_few_returns_start_a_track_as_a_pair():
    assert _two_return_legs(None) == (False, False, False)  # min_beams at every range
    assert _two_return_legs(0.12) == (True, False, False)  # two beams span 0.12 m at 5 m, not at 1 m; alone: no
    assert _two_return_legs(0.3) == (False, False, False)  # 3.4 beams at 5 m: still min_beams


def test_a_wall_broken_by_dropouts_becomes_static_and_is_not_measured():
    people = tracker()
    counts = []
    for t, truth, sensor, ranges in walk(people=np.zeros((0, 2)), velocity=np.zeros((0, 2)), steps=60, drop=0.5):
        counts.append(len(people.measure(t, ranges, sensor).positions))
    assert counts[0] >= 3  # at first the pieces of walls between dropouts look like objects
    assert np.mean(counts[-20:]) <= 0.2


def test_bad_input():
    people = tracker()
    with pytest.raises(ValueError, match=r"shape \(720,\)"):
        people.add_scan(0.0, np.ones(10))
    people.add_scan(0.0, np.full(N, np.inf))
    with pytest.raises(ValueError, match="not after"):
        people.add_scan(0.0, np.full(N, np.inf))
    with pytest.raises(ValueError, match="track_layer.leg_width"):
        TrackLayerConfig(leg_width=2.0)
    with pytest.raises(ValueError, match="track_layer.track_beams"):
        TrackLayerConfig(min_beams=2, track_beams=3)


def test_without_a_pose_nothing_is_left_out_as_static():
    """A person followed at a fixed distance stands still relative to the sensor: without a pose, still measured."""
    people = tracker()
    legs = [(1.5, 0.1, 0.06), (1.5, -0.1, 0.06)]
    for k in range(40):
        measured = people.measure(DT * k, scan(ANGLES, (0.0, 0.0, 0.0), legs, WALLS, 8.0), None)
    assert (measured.legs == 2).sum() == 1
    with_pose = tracker()
    for k in range(40):
        measured = with_pose.measure(DT * k, scan(ANGLES, (0.0, 0.0, 0.0), legs, WALLS, 8.0), (0.0, 0.0, 0.0))
    assert (measured.legs == 2).sum() == 0  # in a world frame, standing still for 4 s is static


def test_a_wall_seen_obliquely_by_a_coarse_lidar_stays_one_segment():
    """A 1-degree lidar 3 m from a wall spaces its returns 0.14-0.27 m apart 50-62 degrees off its normal:
    one segment (too wide for an object), not leg-sized pieces that slide along the wall as the sensor moves."""
    n = 360
    layer = TrackLayer(TrackLayerConfig(), angle_min=-math.pi, angle_increment=2 * math.pi / n, n_points=n,
                       range_max=8.0)
    angles = -math.pi + 2 * math.pi / n * np.arange(n)
    wall = [(np.array([-8.0, 3.0]), np.array([8.0, 3.0]))]
    ranges = scan(angles, (0.0, 0.0, 0.0), [], wall, 8.0)
    oblique = (angles > math.radians(140)) & (angles < math.radians(152))
    seen = np.where(oblique, ranges, np.inf)
    assert len(layer.measure(0.0, seen, (0.0, 0.0, 0.0))) == 0  # wider than max_width: structure

    def pieces(grazing_angle: float) -> int:
        config = TrackLayerConfig(grazing_angle=grazing_angle, max_width=100.0, min_beams=1, static=None)
        return len(TrackLayer(config, angle_min=-math.pi, angle_increment=2 * math.pi / n, n_points=n,
                              range_max=8.0).measure(0.0, seen, (0.0, 0.0, 0.0)))

    assert pieces(TrackLayerConfig().grazing_angle) == 1
    assert pieces(math.pi / 2) >= 5  # a fixed threshold breaks it up


def test_a_bank_with_the_track_layer_reports_moving_tracks_with_ids_covariances_and_frames():
    from detector import Bank, BankConfig

    config = BankConfig.lidar()
    assert config.track_layer == TrackLayerConfig() and BankConfig.lidar(track_layer={}) == config
    assert BankConfig.paper_laserscan().track_layer is None and BankConfig.camera().track_layer is None
    assert BankConfig.from_dict(config.to_dict()) == config
    with pytest.raises(ValueError, match="unknown TrackLayerConfig field"):
        BankConfig.lidar(track_layer={"legs": True})
    with pytest.raises(TypeError, match="track_layer must be a TrackLayerConfig"):
        BankConfig(track_layer=3)
    bank = Bank(config, angle_min=-math.pi, angle_increment=INC, n_points=N, range_min=0.1, range_max=8.0,
                sensor_frame="laser")
    ids, errors = [set() for _ in START], []
    for k, (t, truth, sensor, ranges) in enumerate(walk(steps=60, sensor_at=lambda t: (-2.0 + 0.5 * t, -0.5, 0.1 * t))):
        out = bank.add_scan(t, ranges, poses={"base_link": (0.1, 0.0, 0.0), "odom": sensor, "map": sensor})
        assert out.track_ids is not None and out.position_covariances.shape == (len(out), 2, 2)
        if k < 20 or not len(out):
            continue
        world = out.frame("map")
        for i, p in enumerate(truth):
            d = np.hypot(*(world.positions - p).T)
            if d.min() < 0.5:
                ids[i].add(int(out.track_ids[d.argmin()]))
                errors.append(np.hypot(*(world.velocities[d.argmin()] - VELOCITY[i])))
        # the sensor frame is the map frame seen from the sensor's pose
        x, y, yaw = sensor
        c, s = math.cos(yaw), math.sin(yaw)
        local = (world.positions - (x, y)) @ np.array([[c, -s], [s, c]])
        np.testing.assert_allclose(out.positions, local, atol=1e-9)
        np.testing.assert_allclose(out.frame("base_link").positions, out.positions + (0.1, 0.0), atol=1e-9)
    assert all(1 <= len(s) <= 2 for s in ids) and np.median(errors) < 0.25
    record = json.loads(out.to_json())["objects"][0]
    assert record["track_id"] >= 0 and len(record["position_covariance"]) == 2
    assert np.all(np.linalg.eigvalsh(out.velocity_covariances) > 0)


def test_an_object_across_the_seam_of_a_full_circle_is_one_segment():
    """Beams 0 and n-1 are neighbours on a 360-degree lidar: a disc straight along angle 0 is one measurement."""
    layer = TrackLayer(TrackLayerConfig(), angle_min=0.0, angle_increment=INC, n_points=N, range_max=8.0)
    angles = INC * np.arange(N)
    measured = layer.measure(0.0, scan(angles, (0.0, 0.0, 0.0), [(2.0, 0.0, 0.3)], [], 8.0))
    assert len(measured) == 1
    first, last = measured.beams[0]
    assert first > N - 30 and last < 30  # from before the seam to after it
    assert measured.positions[0] == pytest.approx([2.0, 0.0], abs=0.03)
    assert measured.widths[0] == pytest.approx(0.6, abs=0.05)


def test_the_track_layer_keeps_the_frame_of_its_first_scan_and_coasts_through_scans_without_it():
    from detector import Bank, BankConfig

    bank = Bank(BankConfig.lidar(track_layer={}), angle_min=-math.pi, angle_increment=INC, n_points=N,
                range_min=0.1, range_max=8.0)
    scans = list(walk(steps=40))
    for k, (t, truth, sensor, ranges) in enumerate(scans[:30]):
        out = bank.add_scan(t, ranges, poses={"odom": sensor})
    before = set(out.track_ids.tolist())
    assert len(before) >= 2
    t, truth, sensor, ranges = scans[30]
    out = bank.add_scan(t, ranges)  # no odom pose: the scan cannot be placed, the tracks coast
    assert set(out.track_ids.tolist()) <= before and len(out) >= 2
    assert len(bank.track_layer.measured) == 0
    later = bank.add_scan(scans[31][0], scans[31][3], poses={"odom": scans[31][2]})
    assert set(later.track_ids.tolist()) & before


def test_tracks_in_odom_stay_still_when_localization_corrects_the_map_pose():
    from detector import Bank, BankConfig

    bank = Bank(BankConfig.lidar(), angle_min=-math.pi, angle_increment=INC, n_points=N, range_min=0.1,
                range_max=8.0)
    ghosts = []
    for k, (t, truth, sensor, ranges) in enumerate(walk(people=np.zeros((0, 2)), velocity=np.zeros((0, 2)),
                                                        steps=80)):
        jump = 0.3 * (k // 10 % 2)  # every second, the map pose is corrected by 0.3 m, back and forth
        out = bank.add_scan(t, ranges, poses={"odom": sensor, "map": (sensor[0] + jump, sensor[1], sensor[2])})
        ghosts.append(len(out))
    assert sum(ghosts) == 0


def test_the_people_report_keeps_a_person_standing_still_and_the_moving_one_does_not():
    still = np.array([[1.0, 2.0]])
    people = np.vstack((START[:1], still))
    velocity = np.vstack((VELOCITY[:1], np.zeros((1, 2))))
    layers = {report: TrackLayer(TrackLayerConfig(report=report), angle_min=-math.pi, angle_increment=INC,
                                 n_points=N, range_min=0.1, range_max=8.0) for report in ("moving", "people")}
    for t, truth, sensor, ranges in walk(people=people, velocity=velocity, steps=40):
        reported = {}
        for report, layer in layers.items():
            tracks = layer.add_scan(t, ranges, sensor)
            keep, confidence = layer.reported(tracks)
            reported[report] = tracks.positions[keep]
    def near(positions, point):
        return bool(len(positions)) and np.hypot(*(positions - point).T).min() < 0.3
    assert near(reported["people"], still[0]) and not near(reported["moving"], still[0])
    assert near(reported["people"], truth[0]) and near(reported["moving"], truth[0])
    assert len(reported["people"]) == 2  # no wall is a person
