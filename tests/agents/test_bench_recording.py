"""``mof bench recording``: scores on written recordings whose geometry is known, and bad input."""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag1 import Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from agents.bench import recording
from agents.bench.recording import Detections, Truth, bench_recording, fitted_slopes, read_truth, score
from detector import BankConfig
from tests.conftest import real_scan
from tests.scenes import scan

STORE = get_typestore(Stores.ROS1_NOETIC)
STORE.register(get_types_from_msg("geometry_msgs/Pose pose\nuint32 id\n", "leg_tracker/msg/Person"))
STORE.register(get_types_from_msg("Header header\nPerson[] people\n", "leg_tracker/msg/PersonArray"))
LASERSCAN = "sensor_msgs/msg/LaserScan"
PERSON = "leg_tracker/msg/Person"
PERSON_ARRAY = "leg_tracker/msg/PersonArray"
STRING = "std_msgs/msg/String"
TRUTH = "/ground_truth_people_tracks"

ANGLES = np.deg2rad(np.arange(-90.0, 90.25, 0.5))
RANGE_MAX = 8.0
RATE = 10.0
SCANS = 40
FIRST_RECORD = 100.0
HEADER_OFFSET = -50.0
"""Scan header stamps run on another clock than the record times, as on the development recording."""
WALLS = [(np.array([5.0, -4.0]), np.array([5.0, 4.0])), (np.array([0.5, 3.5]), np.array([5.0, 3.5]))]
RADIUS = 0.25
WALKER_ID, HIDDEN_ID = 7, 9
HIDDEN = (5.8, 1.0)
"""A person standing behind the wall at x = 5 m: in the truth, never in a scan."""


def walker(k: int) -> tuple[float, float]:
    """Centre of the walking disc at scan ``k``: 2.5 m ahead, crossing from right to left at 1 m/s."""
    return 2.5, -2.0 + k / RATE


def scan_time(k: int) -> float:
    return FIRST_RECORD + k / RATE


def _laserscan(k: int, frame: str = "laser") -> object:
    ranges = scan(ANGLES, circles=[(*walker(k), RADIUS)], walls=WALLS, range_max=RANGE_MAX)
    stamp = scan_time(k) + HEADER_OFFSET
    header = STORE.types["std_msgs/msg/Header"](
        seq=k, stamp=STORE.types["builtin_interfaces/msg/Time"](sec=int(stamp), nanosec=round(stamp % 1 * 1e9)),
        frame_id=frame,
    )
    return STORE.types[LASERSCAN](
        header=header, angle_min=float(ANGLES[0]), angle_max=float(ANGLES[-1]), angle_increment=float(np.deg2rad(0.5)),
        time_increment=0.0, scan_time=1 / RATE, range_min=0.05, range_max=RANGE_MAX,
        ranges=ranges.astype(np.float32), intensities=np.zeros(0, dtype=np.float32),
    )


def _person(pid: int, xy: tuple[float, float]) -> object:
    types = STORE.types
    pose = types["geometry_msgs/msg/Pose"](
        position=types["geometry_msgs/msg/Point"](x=xy[0], y=xy[1], z=0.0),
        orientation=types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
    )
    return types[PERSON](pose=pose, id=pid)


def write_bag(
    path: Path, people: dict[int, object] | None = None, *, truth_topic: str | None = TRUTH,
    truth_frame: str | None = None, extra_truth: list[tuple[float, int, tuple[float, float]]] = (),
) -> Path:
    """A ROS 1 bag: ``SCANS`` scans of the walker before the walls and, 0.05 s after each, the truth;
    also a ``/chatter`` string.

    ``people`` maps an id to ``walker`` (the disc's centre) or a fixed (x, y); default: the walker alone.
    ``truth_frame``: publish the truth as one ``PersonArray`` per scan with that header frame.
    ``extra_truth``: further (record time, id, (x, y)) Person messages.
    """
    people = {WALKER_ID: walker} if people is None else people
    messages: list[tuple[float, str, object, str]] = []
    for k in range(SCANS):
        messages.append((scan_time(k), "/scan", _laserscan(k), LASERSCAN))
        here = [_person(pid, where(k) if callable(where) else where) for pid, where in people.items()]
        if truth_topic is None:
            continue
        if truth_frame is None:
            messages += [(scan_time(k) + 0.05, truth_topic, p, PERSON) for p in here]
        else:
            header = STORE.types["std_msgs/msg/Header"](
                seq=k, stamp=STORE.types["builtin_interfaces/msg/Time"](sec=0, nanosec=0), frame_id=truth_frame,
            )
            messages.append((scan_time(k) + 0.05, truth_topic, STORE.types[PERSON_ARRAY](header=header, people=here), PERSON_ARRAY))
    messages += [(t, TRUTH, _person(pid, xy), PERSON) for t, pid, xy in extra_truth]
    messages.append((FIRST_RECORD, "/chatter", STORE.types[STRING](data="hello"), STRING))
    with Writer(path) as writer:
        connections = {}
        for _, topic, _, msgtype in messages:
            if topic not in connections:
                connections[topic] = writer.add_connection(topic, msgtype, typestore=STORE)
        for t, topic, msg, msgtype in sorted(messages, key=lambda m: m[0]):
            writer.write(connections[topic], round(t * 1e9), STORE.serialize_ros1(msg, msgtype))
    return path


def run_command(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    """``mof bench`` with this module's sub-command registered, as ``agents.cli.bench`` registers it."""
    parser = argparse.ArgumentParser(prog="mof bench")
    recording.register(parser.add_subparsers())
    args = parser.parse_args(["recording", *argv])
    status = args.handler(args)
    captured = capsys.readouterr()
    return status, captured.out, captured.err


# ------------------------------------------------------------ scores the geometry implies
def test_a_walker_the_detector_sees_is_matched_in_every_scan_after_the_bank_fills(tmp_path: Path) -> None:
    result = bench_recording(write_bag(tmp_path / "walk.bag"))
    m, bank = result.metrics, result.detections.bank_size
    assert bank is not None
    assert m.scored_scans == m.truth_objects == SCANS
    # While it measures the scan rate and fills its bank a detector reports nothing; afterwards the
    # walker is matched in every scan.
    first = int(result.detections.scan_index.min())
    assert first <= round(BankConfig.lidar().rate_window * RATE) + bank
    assert m.matches == SCANS - first and m.misses == first
    assert m.recall == pytest.approx(m.matches / SCANS)
    assert m.false_reports_per_scan <= 0.05
    # The detector sees the near side of a 0.25 m disc and estimates its centre from it.
    assert m.motp < 0.1
    assert m.velocity_error_median is not None and m.velocity_error_median < 0.2
    # The track layer's ids: one walker, one id, no identity switch.
    assert result.detections.track_ids and len(set(result.detections.ids.tolist())) == 1
    assert m.switches == 0
    assert m.mota == pytest.approx(1 - (m.misses + m.false_reports + m.switches) / SCANS)
    assert m.moda == pytest.approx(1 - (m.misses + m.false_reports) / SCANS)


def test_detections_without_track_ids_get_fresh_ids_and_switch_every_scan(tmp_path: Path) -> None:
    """Algorithm 1 (the paper's settings) reports no tracks: every match after the first is a switch."""
    result = bench_recording(write_bag(tmp_path / "walk.bag"), config="paper")
    m = result.metrics
    assert not result.detections.track_ids and m.matches > 0
    assert m.switches == m.matches - 1
    assert m.mota == pytest.approx(1 - (m.misses + m.false_reports + m.switches) / SCANS)


def test_a_person_behind_the_wall_is_missed_in_every_scan(tmp_path: Path) -> None:
    both = bench_recording(write_bag(tmp_path / "both.bag", {WALKER_ID: walker, HIDDEN_ID: HIDDEN})).metrics
    walker_only = bench_recording(write_bag(tmp_path / "walk.bag")).metrics
    assert both.truth_objects == 2 * SCANS
    assert both.matches == walker_only.matches
    assert both.misses == walker_only.misses + SCANS
    assert both.recall == pytest.approx(walker_only.recall / 2)

    hidden = bench_recording(write_bag(tmp_path / "hidden.bag", {HIDDEN_ID: HIDDEN})).metrics
    assert hidden.recall == 0.0 and hidden.matches == 0 and hidden.misses == SCANS
    assert hidden.false_reports == hidden.detections > 0
    assert hidden.motp is None or not np.isfinite(hidden.motp)
    assert hidden.velocity_error_median is None


def test_a_gate_narrower_than_the_detectors_offset_matches_nothing(tmp_path: Path) -> None:
    path = write_bag(tmp_path / "walk.bag")
    wide_result = bench_recording(path, gate=0.5)
    wide = wide_result.metrics
    closest = float(np.nanmin(wide_result.per_scan.mean_distance))  # one detection per scan: its distance
    narrow = bench_recording(path, gate=closest / 2).metrics
    assert wide.matches > 0 and narrow.matches == 0
    assert narrow.false_reports == wide.false_reports + wide.matches


def test_truth_labels_the_last_scan_recorded_before_it(tmp_path: Path) -> None:
    extra = [
        (FIRST_RECORD - 0.02, 3, (1.0, 1.0)),  # before the first scan: dropped
        (scan_time(4) + 0.09, 3, (1.0, 2.0)),  # just before scan 5: labels scan 4
        (scan_time(4) + 0.095, 3, (1.0, 3.0)),  # the same id again for scan 4: the latest is kept
    ]
    path = write_bag(tmp_path / "walk.bag", extra_truth=extra)
    truth = read_truth(path, "/scan", TRUTH)
    assert truth.dropped_before_first_scan == 1 and truth.duplicates_replaced == 1
    assert truth.frame == "laser" and not truth.frame_from_header
    np.testing.assert_allclose(truth.scan_times, np.arange(SCANS) / RATE, atol=1e-9)
    walker_rows = truth.ids == WALKER_ID
    np.testing.assert_array_equal(truth.scan_index[walker_rows], np.arange(SCANS))
    np.testing.assert_allclose(truth.positions[walker_rows], [walker(k) for k in range(SCANS)])
    (late,) = np.flatnonzero(truth.ids == 3)
    assert truth.scan_index[late] == 4
    np.testing.assert_allclose(truth.positions[late], (1.0, 3.0))


def test_truth_velocity_is_a_linear_fit_over_each_detections_span() -> None:
    times = np.arange(0.0, 2.0, 0.125)  # exact in binary, so that window ends fall on positions
    values = np.stack((0.5 * times ** 2, -1.0 * times), axis=1)
    ends = times[4:]
    begins = ends - 0.5
    slopes = fitted_slopes(times, values, begins, ends)
    for slope, begin, end in zip(slopes, begins, ends):
        window = (times >= begin) & (times <= end)
        np.testing.assert_allclose(slope, np.polyfit(times[window], values[window], 1)[0], atol=1e-9)
        # For a constant acceleration the fit gives the velocity at the span's middle.
        np.testing.assert_allclose(slope, (0.5 * (begin + end), -1.0), atol=1e-9)
    # Too few positions in the span, or too little of it covered: no velocity.
    sparse = fitted_slopes(times[::4], values[::4], begins, ends)
    assert np.isnan(sparse).all()
    clustered = fitted_slopes(np.array([0.0, 0.01, 0.02, 0.03]), np.zeros((4, 2)), np.array([-0.47]), np.array([0.03]))
    assert np.isnan(clustered).all()
    assert np.isnan(fitted_slopes(times, values, np.array([5.0]), np.array([5.5]))).all()


def scored_by_hand(hypothesis_ids: list[int]) -> tuple:
    """Two people 2 m apart over three scans, each detected 0.1 m off, with the given hypothesis ids."""
    truth_positions = np.array([[1.0, 1.0], [1.0, -1.0]] * 3)
    truth = Truth(
        scan_times=np.array([0.0, 0.1, 0.2]), scan_index=np.repeat([0, 1, 2], 2), ids=np.array([1, 2] * 3),
        positions=truth_positions, frame="laser", frame_from_header=False, messages=6,
        dropped_before_first_scan=0, duplicates_replaced=0,
    )
    detections = Detections(
        scan_index=np.repeat([0, 1, 2], 2), ids=np.array(hypothesis_ids), positions=truth_positions + [0.1, 0.0],
        velocities=np.zeros((6, 2)), spans=np.full(6, 0.1), track_ids=True, pose_lines=[], rejected_scans=0, first_rejection="",
        bank_size=2, seconds=0.0,
    )
    return score(truth, detections, 0.5)


def test_kept_track_ids_count_no_switch_and_swapped_ones_two() -> None:
    kept, _, _ = scored_by_hand([10, 20, 10, 20, 10, 20])
    assert (kept.matches, kept.misses, kept.false_reports, kept.switches) == (6, 0, 0, 0)
    assert kept.mota == pytest.approx(1.0) and kept.motp == pytest.approx(0.1)
    swapped, per_scan, (truth_rows, detection_rows) = scored_by_hand([10, 20, 10, 20, 20, 10])
    assert swapped.switches == 2 and swapped.mota == pytest.approx(1 - 2 / 6)
    np.testing.assert_array_equal(per_scan.switches, [0, 0, 2])
    np.testing.assert_array_equal(np.sort(truth_rows), np.arange(6))
    np.testing.assert_array_equal(truth_rows, detection_rows)  # each detection sits beside its truth row


# ------------------------------------------------------------ the command and its outputs
def test_the_command_writes_summary_table_matches_and_plot(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = write_bag(tmp_path / "walk.bag", {WALKER_ID: walker, HIDDEN_ID: HIDDEN})
    out = tmp_path / "out"
    status, stdout, _ = run_command([str(path), "--out", str(out), "--config", "paper", "--gate", "0.4"], capsys)
    assert status == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["recording"] == "walk.bag" and summary["config"] == "paper" and summary["gate_m"] == 0.4
    assert summary["command"].startswith("mof bench recording walk.bag ") and str(path) not in summary["command"]
    assert summary["duration_s"] == pytest.approx((SCANS - 1) / RATE)
    assert summary["truth_ids"] == [WALKER_ID, HIDDEN_ID]
    metrics = summary["metrics"]
    assert metrics["truth_objects"] == 2 * SCANS and metrics["recall"] <= 0.5
    assert set(summary["targets"]) == {"recall", "false_reports_per_scan", "velocity_error_median", "mota"}
    assert summary["targets"]["recall"]["met"] is False
    assert "alignment" in summary["rules"] and any("fresh id" in n for n in summary["notes"])
    table = (out / "summary.md").read_text()
    assert "| recall (matched truth / truth) |" in table and "| MOTA |" in table and table.startswith(stdout.split("written:")[0])
    with (out / "matches.csv").open() as stream:
        rows = list(csv.DictReader(stream))
    assert len(rows) == SCANS
    assert sum(int(r["matches"]) for r in rows) == metrics["matches"]
    assert sum(int(r["misses"]) for r in rows) == metrics["misses"]
    assert all(int(r["truth"]) == 2 for r in rows)
    assert (out / "tracks.png").stat().st_size > 10_000


def test_no_plot_skips_the_figure(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    status, _, _ = run_command([str(write_bag(tmp_path / "walk.bag")), "--out", str(out), "--no-plot"], capsys)
    assert status == 0 and (out / "summary.json").exists() and not (out / "tracks.png").exists()


# ------------------------------------------------------------ bad input: one line, exit 2, nothing written
def assert_refused(argv: list[str], out: Path, capsys: pytest.CaptureFixture[str], *expected: str) -> str:
    status, stdout, stderr = run_command([*argv, "--out", str(out)], capsys)
    assert status == 2 and stdout == ""
    assert stderr.startswith("mof bench recording: error: ") and stderr.count("\n") == 1
    for text in expected:
        assert text in stderr
    assert not out.exists()
    return stderr


def test_a_recording_without_the_truth_topic_names_the_topics_there(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = write_bag(tmp_path / "plain.bag", truth_topic=None)
    message = assert_refused([str(path)], tmp_path / "out", capsys, TRUTH, "/scan (sensor_msgs/msg/LaserScan)", "--truth-topic")
    assert "nothing was written" in message


def test_a_real_recording_without_annotations_is_refused_naming_its_scan_topic(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = real_scan("leg_tracker_demo_stationary_simple_environment.bag")
    assert_refused([str(path)], tmp_path / "out", capsys, TRUTH, "/scan (sensor_msgs/msg/LaserScan)")


def test_an_unknown_scan_topic_names_the_laserscan_topics(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = write_bag(tmp_path / "walk.bag")
    assert_refused([str(path), "--scan-topic", "/front"], tmp_path / "out", capsys, "'/front'", "/scan (40 msgs)")
    assert_refused([str(path), "--scan-topic", TRUTH], tmp_path / "out", capsys, "not a LaserScan topic")


def test_a_recording_without_laserscans_is_refused_naming_its_topics(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "talk.bag"
    with Writer(path) as writer:
        chatter = writer.add_connection("/chatter", STRING, typestore=STORE)
        writer.write(chatter, 1, STORE.serialize_ros1(STORE.types[STRING](data="hello"), STRING))
    assert_refused([str(path)], tmp_path / "out", capsys, "no LaserScan topic", f"/chatter ({STRING})")


def test_two_laserscan_topics_need_a_choice(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "two.bag"
    with Writer(path) as writer:
        for topic in ("/front", "/rear"):
            connection = writer.add_connection(topic, LASERSCAN, typestore=STORE)
            writer.write(connection, round(scan_time(0) * 1e9), STORE.serialize_ros1(_laserscan(0), LASERSCAN))
    assert_refused([str(path)], tmp_path / "out", capsys, "2 LaserScan topics", "/front (1 msgs), /rear (1 msgs)", "--scan-topic")


def test_truth_in_another_frame_is_refused_naming_both_frames(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = write_bag(tmp_path / "map.bag", truth_frame="map")
    assert_refused([str(path)], tmp_path / "out", capsys, "['map']", "'laser'", "nothing was scored")
    # The same annotations in the scans' frame are scored.
    same = bench_recording(write_bag(tmp_path / "laser.bag", truth_frame="laser"))
    assert same.truth.frame_from_header and same.metrics.matches > 0


def test_a_truth_topic_of_another_type_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = write_bag(tmp_path / "walk.bag")
    assert_refused([str(path), "--truth-topic", "/chatter"], tmp_path / "out", capsys, STRING, "leg_tracker/msg/Person")
    assert_refused([str(path), "--truth-topic", "/scan"], tmp_path / "out", capsys, "is the scan topic", LASERSCAN)


def test_truth_that_labels_no_scan_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = write_bag(tmp_path / "early.bag", {}, extra_truth=[(FIRST_RECORD - 1.0, 3, (1.0, 0.0))])
    assert_refused([str(path)], tmp_path / "out", capsys, "no position labels a scan")


@pytest.mark.parametrize(
    ("options", "expected"),
    [
        (["--gate", "0"], "--gate must lie in (0.0, 100.0]"),
        (["--gate", "nan"], "--gate"),
        (["--config", "fast"], "--config must be one of"),
    ],
)
def test_bad_options_are_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str], options: list[str], expected: str) -> None:
    assert_refused([str(write_bag(tmp_path / "walk.bag")), *options], tmp_path / "out", capsys, expected)


def test_a_missing_recording_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert_refused([str(tmp_path / "nowhere.bag")], tmp_path / "out", capsys, "nowhere.bag", "does not exist")


def test_a_truncated_recording_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = write_bag(tmp_path / "walk.bag")
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    assert_refused([str(path)], tmp_path / "out", capsys, "walk.bag", "corrupt, truncated or unsupported")


@pytest.mark.parametrize(("module", "expected"), [("motmetrics", "pip install moving-objects-flow[bench]"), ("matplotlib", "--no-plot")])
def test_a_missing_library_is_named_before_anything_runs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, module: str, expected: str,
) -> None:
    path = write_bag(tmp_path / "walk.bag")
    monkeypatch.setitem(sys.modules, module, None)  # makes `import module` raise ImportError
    assert_refused([str(path)], tmp_path / "out", capsys, expected)


def test_the_sensor_is_posed_as_mof_detect_poses_it(tmp_path: Path) -> None:
    """Without tf the scans are matched (a sensor standing still: every scan posed), or taken as still."""
    path = write_bag(tmp_path / "walk.bag")
    matched = bench_recording(path)
    still = bench_recording(path, scan_matching=False)
    assert any(line.startswith("odom: scan matching") for line in matched.detections.pose_lines)
    assert any(line.startswith("odom: standing still") for line in still.detections.pose_lines)
    assert any(note.startswith("sensor pose in odom: scan matching") for note in matched.notes)
    assert still.metrics.recall == pytest.approx(matched.metrics.recall, abs=0.05)
