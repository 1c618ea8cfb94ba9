"""``mof detect`` end to end: real recordings, a written scene with known motion, and bad input."""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from agents.cli import main
from agents.cli.detect import detect_recording
from tests.conftest import real_scan
from detector import MovingObject

LEG_TRACKER = "leg_tracker_demo_stationary_simple_environment.bag"
TWO_SCANNERS = "obstacle_detector_scans_demo.bag"
# Mounting of the two scanners on their robot, from the recording's README (x, y, yaw).
FRONT_MOUNT = (0.23565, -0.0005, 0.0)
REAR_MOUNT = (-0.23832, 0.00542, 3.141592)
MOUNTS = ["--mount", "/front_scan=0.23565,-0.0005,0", "--mount", "/rear_scan=-0.23832,0.00542,3.141592"]
RANGE_MAX = 5.6  # both recordings' scanners
OBJECT_FIELDS = {f for f in MovingObject.__dataclass_fields__} | {"map_frame", "fixed_frame", "base_frame"}


def run_detect(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    status = main(["detect", *args])
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def json_lines(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines()]


def summary_numbers(text: str) -> dict[str, object]:
    """Counts of a printed summary: per-topic (read, rejected, arrays, objects) and the totals."""
    topics = {
        m["topic"]: tuple(int(m[k]) for k in ("read", "rejected", "arrays", "objects"))
        for m in re.finditer(
            r"^(?P<topic>/\S+) \[.*\]: (?P<read>\d+) read \(.*?\), (?:\d+ unreadable, )?(?P<rejected>\d+) rejected, "
            r"(?P<arrays>\d+) arrays \(.*?\), (?P<objects>\d+) objects$",
            text, re.MULTILINE,
        )
    }
    total = re.search(r"^reported: (\d+) arrays with (\d+) objects", text, re.MULTILINE)
    # a loaded machine may draw frames slower than the recording ran: "0.9x real time (slower ...)"
    speed = re.search(r"^wall time: ([\d.]+) s, ([\d.]+)x (?:faster than )?real time", text, re.MULTILINE)
    assert total and speed, text
    return {"topics": topics, "arrays": int(total[1]), "objects": int(total[2]), "speedup": float(speed[2])}


def rotate(pose: tuple[float, float, float], point: list[float]) -> np.ndarray:
    """``point`` of the sensor frame in the frame where the sensor has ``pose``."""
    x, y, yaw = pose
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([x + c * point[0] - s * point[1], y + s * point[0] + c * point[1]])


# ------------------------------------------------------------ real recordings
def test_leg_tracker_recording_gives_sound_json_lines_and_a_matching_summary(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "objects.jsonl"
    status, stdout, _ = run_detect([str(real_scan(LEG_TRACKER)), "--out", str(out)], capsys)
    assert status == 0
    lines = json_lines(out)
    summary = summary_numbers(stdout)
    assert summary["topics"] == {"/scan": (1265, 0, len(lines), sum(len(a["objects"]) for a in lines))}
    assert summary["arrays"] == len(lines) > 0
    assert summary["objects"] == sum(len(a["objects"]) for a in lines)
    assert summary["speedup"] > 1
    stamps = np.array([a["stamp"] for a in lines])
    assert np.all(np.diff(stamps) > 0)
    for array in lines:
        assert array["topic"] == array["origin_node_name"] == "/scan" and array["sensor_frame"] == "laser"
        assert array["objects"], "only arrays with objects are written"
        for obj in array["objects"]:
            assert set(obj) == OBJECT_FIELDS
            assert set(obj["frames"]) == {"laser", "base_link", "odom", "map"}
            assert obj["stamp"] == array["stamp"]
            assert 0.5 <= obj["confidence"] <= 1.0  # th_conf_min of the lidar preset
            assert 0.0 < obj["distance"] <= RANGE_MAX
            # the centre estimate lies at most about one width behind the visible surface
            assert np.hypot(*obj["position"]) <= RANGE_MAX + obj["seen_width"]
            # no tf and no mount: the sensor sits at base_link's origin; scan matching finds
            # the robot standing still (to a centimetre or so), and map is odom
            assert obj["frames"]["base_link"]["position"] == pytest.approx(obj["position"])
            np.testing.assert_allclose(obj["frames"]["map"]["position"], obj["position"], atol=0.03)
            assert obj["frames"]["map"]["position"] == obj["frames"]["odom"]["position"]
            assert obj["frames"]["map"]["speed"] >= 0.1  # th_speed_min
    assert "tf: none in the recording" in stdout
    assert "  base_link: 0,0,0 (no --mount); 1265 posed" in stdout
    assert "  odom: scan matching of this topic's scans (no odom in the tf tree); 1265 posed" in stdout
    assert "  map: as odom (no map in the tf tree); 1265 posed" in stdout


def test_two_scanners_are_fused_with_their_mounting_poses(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = str(real_scan(TWO_SCANNERS))
    fused_out, front_out = tmp_path / "fused.jsonl", tmp_path / "front.jsonl"
    status, stdout, _ = run_detect([bag, "--out", str(fused_out), *MOUNTS], capsys)
    assert status == 0
    lines = json_lines(fused_out)
    by_topic = {t: [a for a in lines if a["topic"] == t] for t in ("/front_scan", "/rear_scan", "fused")}
    assert len(lines) == sum(len(v) for v in by_topic.values()), "every line names its topic or 'fused'"
    summary = summary_numbers(stdout)
    assert {t: v[0] for t, v in summary["topics"].items()} == {"/front_scan": 331, "/rear_scan": 330}
    topic_lines = by_topic["/front_scan"] + by_topic["/rear_scan"]
    assert summary["arrays"] == len(topic_lines) == sum(v[2] for v in summary["topics"].values())
    assert summary["objects"] == sum(len(a["objects"]) for a in topic_lines)
    assert f"fused: {len(by_topic['fused'])} arrays" in stdout

    # Each topic's line is followed by the enhancer's version of it: the same objects, confidences raised or kept.
    raised = 0
    for line, fused in zip(lines[::2], lines[1::2]):
        assert line["topic"] == line["origin_node_name"] and fused["topic"] == "fused"
        assert (fused["stamp"], fused["origin_node_name"]) == (line["stamp"], line["origin_node_name"])
        mine = np.array([o["confidence"] for o in line["objects"]])
        theirs = np.array([o["confidence"] for o in fused["objects"]])
        assert [o["position"] for o in fused["objects"]] == [o["position"] for o in line["objects"]]
        assert np.all(theirs >= mine - 1e-12)
        raised += int((theirs > mine).sum())
    assert raised > 0, "the scanners confirmed none of each other's objects"
    assert f"{raised} objects with a confidence raised" in stdout

    for origin, mount in (("/front_scan", FRONT_MOUNT), ("/rear_scan", REAR_MOUNT)):
        assert by_topic[origin], "both scanners report objects"
        assert np.all(np.diff([a["stamp"] for a in by_topic[origin]]) > 0)
        for array in by_topic[origin]:
            for obj in array["objects"]:
                assert np.hypot(*obj["position"]) <= RANGE_MAX + obj["seen_width"]
                expected = rotate(mount, obj["position"])
                np.testing.assert_allclose(obj["frames"]["base_link"]["position"], expected, atol=1e-9)
                # scan matching finds the robot standing still, to within a centimetre or so
                np.testing.assert_allclose(obj["frames"]["map"]["position"], expected, atol=0.02)

    # The front scanner read alone gives exactly the front topic's lines, and no fused ones.
    status, _, _ = run_detect([bag, "--topic", "/front_scan", "--out", str(front_out), "--quiet", *MOUNTS[:2]], capsys)
    assert status == 0
    assert json_lines(front_out) == by_topic["/front_scan"]


def test_the_command_imports_neither_torch_nor_gymnasium_nor_matplotlib_nor_numba() -> None:
    """numba's start-up costs more than it saves on one recording (and ~60 MB): the plain path runs."""
    code = (
        "import sys; from agents.cli import main; "
        f"status = main(['detect', {str(real_scan(TWO_SCANNERS))!r}, '--quiet']); "
        "print(status, sorted(m for m in ('torch', 'gymnasium', 'matplotlib', 'numba') if m in sys.modules))"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.stdout.split("\n")[0] == "0 []", result.stderr


# --------------------------------------------------- a scene with known motion
STORE = get_typestore(Stores.LATEST)
T = STORE.types
N_BEAMS = 360
ANGLE_MIN, ANGLE_STEP = -math.pi, 2 * math.pi / N_BEAMS
BEAM_ANGLES = ANGLE_MIN + ANGLE_STEP * np.arange(N_BEAMS)
RADIUS, WALL = 0.3, 4.0


def centre_at(stamp: float) -> np.ndarray:
    """A 0.6 m disc crossing 2 m ahead of the sensor at 1 m/s to the left."""
    return np.array([2.0, -1.5 + 1.0 * (stamp - 100.0)])


def ranges_at(stamp: float) -> np.ndarray:
    """Ranges of every beam: the disc where it is hit, else a round wall of radius 4 m."""
    centre = centre_at(stamp)
    along = np.cos(BEAM_ANGLES) * centre[0] + np.sin(BEAM_ANGLES) * centre[1]
    disc = along**2 - (centre @ centre - RADIUS**2)
    hit = (disc >= 0) & (along > 0)
    ranges = np.full(N_BEAMS, WALL)
    ranges[hit] = np.minimum(WALL, along[hit] - np.sqrt(disc[hit]))
    return ranges


def _header(stamp: float, frame: str) -> object:
    sec = int(stamp)
    time = T["builtin_interfaces/msg/Time"](sec=sec, nanosec=round((stamp - sec) * 1e9))
    return T["std_msgs/msg/Header"](stamp=time, frame_id=frame)


def _scan(stamp: float, ranges: np.ndarray) -> object:
    return T["sensor_msgs/msg/LaserScan"](
        header=_header(stamp, "laser"), angle_min=ANGLE_MIN, angle_max=ANGLE_MIN + ANGLE_STEP * (len(ranges) - 1),
        angle_increment=ANGLE_STEP, time_increment=0.0, scan_time=0.1, range_min=0.05, range_max=8.0,
        ranges=ranges.astype(np.float32), intensities=np.zeros(0, dtype=np.float32),
    )


def _cloud(stamp: float) -> object:
    """The scene as a camera 0.2 m below the scan plane would see it (front half, points at z = 0.2)."""
    r = ranges_at(stamp)
    front = np.abs(BEAM_ANGLES) < math.pi / 2
    xyz = np.column_stack((r * np.cos(BEAM_ANGLES), r * np.sin(BEAM_ANGLES), np.full(N_BEAMS, 0.2)))[front]
    field = T["sensor_msgs/msg/PointField"]
    fields = [field(name=n, offset=4 * i, datatype=field.FLOAT32, count=1) for i, n in enumerate("xyz")]
    return T["sensor_msgs/msg/PointCloud2"](
        header=_header(stamp, "camera"), height=1, width=len(xyz), fields=fields, is_bigendian=False,
        point_step=12, row_step=12 * len(xyz), data=xyz.astype("<f4").view(np.uint8).reshape(-1), is_dense=True,
    )


STILL = ["--no-scan-matching"]
"""The scene's round wall leaves the sensor's turn free, so scan matching fails there: the sensor stands still."""


def write_scene(path: Path, *, cloud: bool, faults: bool = False) -> None:
    """30 scans at 10 Hz from t = 100 s (and clouds 0.05 s after each); ``faults`` spoils two scans."""
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        scans = writer.add_connection("/scan", "sensor_msgs/msg/LaserScan", typestore=STORE)
        clouds = writer.add_connection("/cloud", "sensor_msgs/msg/PointCloud2", typestore=STORE)
        for k in range(30):
            stamp = 100.0 + 0.1 * k
            ranges = ranges_at(stamp)
            if faults and k == 20:
                ranges = ranges[:-1]  # one beam short
            header_stamp = stamp - 0.1 if faults and k == 25 else stamp  # a repeated stamp
            writer.write(scans, round(stamp * 1e9), STORE.serialize_cdr(_scan(header_stamp, ranges), "sensor_msgs/msg/LaserScan"))
            if cloud:
                message = STORE.serialize_cdr(_cloud(stamp + 0.05), "sensor_msgs/msg/PointCloud2")
                writer.write(clouds, round((stamp + 0.05) * 1e9), message)


@pytest.fixture(scope="module")
def scene(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("scene") / "crossing"
    write_scene(path, cloud=True)
    return path


def test_a_crossing_object_is_found_where_and_as_fast_as_it_moves(
    scene: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out, frames = tmp_path / "objects.jsonl", tmp_path / "frames"
    status, stdout, _ = run_detect([str(scene), "--out", str(out), "--frames-dir", str(frames), *STILL], capsys)
    assert status == 0
    lines = json_lines(out)
    assert {a["origin_node_name"] for a in lines} == {"/scan", "/cloud"}
    assert {a["topic"] for a in lines} == {"/scan", "/cloud", "fused"}
    for array in lines:
        assert len(array["objects"]) == 1, "one object, and no static wall reported"
        obj = array["objects"][0]
        map_state = obj["frames"]["map"]
        # the default presets estimate the object's centre
        np.testing.assert_allclose(map_state["position"], centre_at(array["stamp"]), atol=0.1)
        np.testing.assert_allclose(map_state["velocity"], [0.0, 1.0], atol=0.15)
        assert obj["seen_width"] == pytest.approx(2 * RADIUS, abs=0.15)
    topic_lines = [a for a in lines if a["topic"] != "fused"]
    assert len(lines) == 2 * len(topic_lines)
    summary = summary_numbers(stdout)
    assert summary["arrays"] == len(topic_lines)
    pngs = sorted(frames.glob("*.png"))
    assert len(pngs) == len(topic_lines) and f"frames drawn: {len(topic_lines)}" in stdout
    from matplotlib.image import imread

    assert imread(pngs[0]).shape[:2] == (640, 640)


def test_the_paper_preset_reports_the_visible_surface_not_the_centre(
    scene: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "paper.jsonl"
    status, _, _ = run_detect([str(scene), "--topic", "/scan", "--config", "paper", "--out", str(out), *STILL], capsys)
    assert status == 0
    lines = json_lines(out)
    assert lines
    for array in lines:
        centre = centre_at(array["stamp"])
        # the paper's preset may also report pieces of the wall the object shadows
        obj = min(array["objects"], key=lambda o: np.hypot(*(np.array(o["position"]) - centre)))
        shortfall = np.hypot(*centre) - np.hypot(*obj["position"])
        assert 0.15 < shortfall < RADIUS + 0.05  # on the near side of the disc


def test_a_json_config_is_used_for_the_banks(
    scene: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = tmp_path / "bank.json"
    config.write_text(json.dumps({"bank_size": 3, "th_conf_min": 0.0, "track_layer": None}))
    status, stdout, _ = run_detect([str(scene), "--topic", "/scan", "--config", str(config), *STILL], capsys)
    assert status == 0
    assert "/scan [LaserScan, frame laser, bank 3]" in stdout
    # a bank of 3 reports from the third scan on (Algorithm 1's report: no track layer confirming tracks first)
    assert summary_numbers(stdout)["topics"]["/scan"][2] == 28


def test_json_lines_go_to_standard_output_and_the_summary_to_standard_error(
    scene: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    status, stdout, stderr = run_detect([str(scene), "--topic", "/scan", "--out", "-", *STILL], capsys)
    assert status == 0
    lines = [json.loads(line) for line in stdout.splitlines()]
    assert lines and summary_numbers(stderr)["arrays"] == len(lines)


def test_scans_the_bank_refuses_are_counted_and_the_first_reason_shown(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = tmp_path / "faulty"
    write_scene(bag, cloud=False, faults=True)
    status, stdout, _ = run_detect([str(bag)], capsys)
    assert status == 0
    assert summary_numbers(stdout)["topics"]["/scan"][:2] == (30, 2)
    assert re.search(r"first rejection: message 21 \(t = 102\.000 s\): .*360", stdout)


def test_the_progress_bar_counts_the_messages_to_read_on_standard_error(
    scene: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    summary = detect_recording(scene, progress=True)
    err = capsys.readouterr().err
    assert "0/60" in err and "msg" in err  # 30 scans + 30 clouds
    assert summary.arrays_written > 0


# ------------------------------------------------------------------ bad input
def test_a_missing_topic_names_the_topics_there(capsys: pytest.CaptureFixture[str]) -> None:
    status, _, stderr = run_detect([str(real_scan(TWO_SCANNERS)), "--topic", "/scan"], capsys)
    assert status == 2
    assert "'/scan' is not in" in stderr and "/front_scan" in stderr and "/rear_scan" in stderr


def test_a_recording_cut_before_its_first_message_is_an_error_naming_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    broken = tmp_path / "cut.bag"
    broken.write_bytes(real_scan(LEG_TRACKER).read_bytes()[:5_000])
    status, _, stderr = run_detect([str(broken), "--quiet"], capsys)
    assert status == 2 and "cut.bag" in stderr and "recovered no message" in stderr


def test_a_recording_that_is_not_there_is_an_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    status, _, stderr = run_detect([str(tmp_path / "absent.bag")], capsys)
    assert status == 2 and "absent.bag" in stderr and "does not exist" in stderr


@pytest.mark.parametrize(
    "mount", ["/scan=1,2", "/scan=1,2,x", "/scan:1,2,3", "=1,2,3", "/scan=1,2,nan"]
)
def test_a_malformed_mount_is_a_usage_error(mount: str, scene: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(["detect", str(scene), "--mount", mount])
    assert info.value.code == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith("mof detect: error: ") and "TOPIC=x,y,yaw" in line and "mof detect --help" in line


def test_a_mount_for_a_topic_not_read_is_an_error(scene: Path, capsys: pytest.CaptureFixture[str]) -> None:
    status, _, stderr = run_detect([str(scene), "--topic", "/scan", "--mount", "/cloud=0,0,0"], capsys)
    assert status == 2 and "'/cloud'" in stderr and "topics read: ['/scan']" in stderr


def test_two_different_mounts_for_one_topic_are_an_error(scene: Path, capsys: pytest.CaptureFixture[str]) -> None:
    status, _, stderr = run_detect([str(scene), "--mount", "/scan=0,0,0", "--mount", "/scan=1,0,0"], capsys)
    assert status == 2 and "--mount given twice for '/scan'" in stderr


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ('{"th_edge_maxx": 0.2}', "unknown BankConfig field"),
        ('{"th_conf_min": 2.0}', "th_conf_min must lie in"),
        ('{"th_pts_min": "four"}', "th_pts_min must be an integer"),
        ("[1, 2]", "must hold a JSON object"),
        ("{not json", "is not valid JSON"),
    ],
)
def test_a_bad_json_config_is_an_error_saying_what_is_wrong(
    content: str, message: str, scene: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = tmp_path / "bank.json"
    config.write_text(content)
    status, _, stderr = run_detect([str(scene), "--config", str(config)], capsys)
    assert status == 2 and message in stderr and f"--config file {str(config)!r}" in stderr


def test_an_unknown_config_name_lists_the_choices(scene: Path, capsys: pytest.CaptureFixture[str]) -> None:
    status, _, stderr = run_detect([str(scene), "--config", "fast"], capsys)
    assert status == 2 and "('default', 'paper')" in stderr


def test_a_bad_cloud_projection_file_is_refused_before_reading(
    scene: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    projection = tmp_path / "projection.json"
    projection.write_text('{"z_min": 1.0, "z_max": 0.0}')
    status, _, stderr = run_detect([str(scene), "--cloud-projection", str(projection)], capsys)
    assert status == 2 and "z_max" in stderr and "--cloud-projection file" in stderr


def test_clouds_default_to_the_projects_depth_camera_bins() -> None:
    from agents.cli.detect import DEFAULT_CLOUD_PROJECTION
    from detector.pointcloud import DEPTH_CAMERA_SURFACE

    assert DEFAULT_CLOUD_PROJECTION.items() >= DEPTH_CAMERA_SURFACE.items()


def test_mof_without_a_command_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main([])
    assert info.value.code == 2
    assert "detect" in capsys.readouterr().err
