"""``mof detect`` with real frames: poses from a recording's tf, --mount where it lacks the mount, scan matching
where it has no odometry, and what the summary says of a tree with missing frames, gaps or jumps back in time."""

from __future__ import annotations

import math
import re
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from agents.cli import main
from agents.cli.detect import SensorPoses, TopicTally
from detector.bag import BagReader, CloudMessage, ScanMessage
from detector.bag_tf import read_tf
from detector.transforms import TransformTree
from tests.agents.test_detect_command import json_lines, rotate, run_detect, summary_numbers, write_scene
from tests.scenes import room_walls, scan
from tests.detector.test_bag_tf import (
    MOUNT, TF_RATE, TfScene, laser_in, same_pose, tf_messages, write_tf_recording,
)

STANDING = TfScene(scans=120, velocity=(0.0, 0.0, 0.0), origin=(2.0, -1.0, 0.7))
"""The robot standing still, as the real scans show it, at a known pose in odom."""


def poses_given(path: Path, mount: tuple[float, float, float] | None = None, scan_matching: bool = True,
                tf_frames: dict[str, str] | None = None) -> tuple[list[ScanMessage], list[dict], TopicTally]:
    """Every scan of ``path`` and the poses :class:`SensorPoses` gives the bank for it."""
    with BagReader(path) as bag:
        tree = read_tf(bag).tree
        scans = [m for m in bag.messages() if isinstance(m, ScanMessage)]
    source = SensorPoses(tree, mount, scan_matching, tf_frames=tf_frames)
    tally = TopicTally("sensor_msgs/msg/LaserScan")
    return scans, [source.at(scan, tally) for scan in scans], tally


# ------------------------------------------------------------ poses from tf
@pytest.mark.parametrize(("ros1", "storage"), [(True, ""), (False, "mcap")])
def test_the_banks_get_the_sensor_poses_the_tf_tree_gives(tmp_path: Path, ros1: bool, storage: str) -> None:
    path = tmp_path / ("driving.bag" if ros1 else "driving")
    write_tf_recording(path, TfScene(scans=30), ros1=ros1, storage=storage)
    scans, poses, tally = poses_given(path)
    start = scans[0].stamp
    for scan, given in zip(scans, poses):
        assert set(given) == {"base_link", "odom", "map"}
        for frame, pose in given.items():
            assert same_pose(pose, laser_in(frame, scan.stamp, start)), (frame, scan.stamp)
    assert {f: (t.source, t.posed, t.missing) for f, t in tally.frames.items()} == {
        "base_link": ("tf (base_link -> laser)", 30, 0),
        "odom": ("tf (odom -> laser)", 30, 0),
        "map": ("tf (map -> laser)", 30, 0),
    }
    assert tally.notes == []


def test_objects_are_reported_where_the_tf_puts_the_sensor(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bag = tmp_path / "standing.bag"
    scans = write_tf_recording(bag, STANDING)
    out = tmp_path / "objects.jsonl"
    status, stdout, _ = run_detect([str(bag), "--out", str(out)], capsys)
    assert status == 0
    lines = json_lines(out)
    assert lines and summary_numbers(stdout)["arrays"] == len(lines)
    assert "tf: /tf (" in stdout and "frames base_link, laser, map, odom" in stdout
    for frame, source in (("base_link", "base_link -> laser"), ("odom", "odom -> laser"), ("map", "map -> laser")):
        assert f"  {frame}: tf ({source}); {len(scans)} posed" in stdout
    start = scans[0].stamp
    for array in lines:
        for obj in array["objects"]:
            for frame in ("base_link", "odom", "map"):
                pose = laser_in(frame, array["stamp"], start, STANDING.velocity, STANDING.origin)
                np.testing.assert_allclose(obj["frames"][frame]["position"], rotate(pose, obj["position"]), atol=1e-9)


# ------------------------------------------------------------ a tree lacking parts
def test_a_mount_missing_from_the_tree_comes_from_the_mount_option(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = tmp_path / "no_mount.bag"
    write_tf_recording(bag, TfScene(scans=20, static_mount=False))
    scans, poses, tally = poses_given(bag, MOUNT)
    for scan, given in zip(scans, poses):
        for frame in ("base_link", "odom", "map"):
            assert same_pose(given[frame], laser_in(frame, scan.stamp, scans[0].stamp))
    assert tally.frames["odom"].source == "tf (odom -> base_link) with the mount --mount"

    status, stdout, _ = run_detect([str(bag)], capsys)  # no --mount either: said, and the origin used
    assert status == 0
    assert ("  the tf tree does not link base_link and the sensor's frame 'laser' (frames: base_link, map, odom): "
            "the mount is 0,0,0 (no --mount)") in stdout
    assert "  base_link: 0,0,0 (no --mount); 20 posed" in stdout


def test_a_tree_naming_the_robot_base_footprint_is_read_with_the_tf_frame_option(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = tmp_path / "footprint.bag"
    write_tf_recording(bag, TfScene(scans=20, base_frame="base_footprint"))
    scans, poses, tally = poses_given(bag, tf_frames={"base_link": "base_footprint"})
    for scan, given in zip(scans, poses):
        for frame in ("base_link", "odom", "map"):
            assert same_pose(given[frame], laser_in(frame, scan.stamp, scans[0].stamp))
    assert tally.frames["base_link"].source == "tf (base_footprint -> laser)" and tally.notes == []

    status, stdout, _ = run_detect([str(bag)], capsys)  # without it: base_link is not in the tree
    assert status == 0
    assert "the tf tree does not link base_link and the sensor's frame 'laser'" in stdout
    assert "  odom: tf (odom -> laser); 20 posed" in stdout


@pytest.mark.parametrize(
    ("options", "message"),
    [
        (["--tf-frame", "base=base_footprint"], "--tf-frame expects FRAME=NAME with FRAME one of"),
        (["--tf-frame", "map="], "--tf-frame expects FRAME=NAME"),
        (["--tf-frame", "odom=a", "--tf-frame", "odom=b"], "--tf-frame given twice for 'odom'"),
        (["--tf-frame", "odom=world", "--tf-frame", "map=world"], "--tf-frame gives one tf frame to several"),
    ],
)
def test_a_bad_tf_frame_option_is_a_usage_error(
    options: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = tmp_path / "driving.bag"
    write_tf_recording(bag, TfScene(scans=3))
    try:
        status, _, stderr = run_detect([str(bag), *options], capsys)
    except SystemExit as exit:  # argparse refuses what its type parser refuses
        status, stderr = exit.code, capsys.readouterr().err
    assert status == 2 and message in stderr


def test_a_mount_option_is_ignored_where_the_tree_has_the_mount(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = tmp_path / "driving.bag"
    write_tf_recording(bag, TfScene(scans=10))
    status, stdout, _ = run_detect([str(bag), "--mount", "/scan=1,2,3"], capsys)
    assert status == 0
    assert "  --mount ignored: the tf tree has base_link -> laser" in stdout
    assert "  base_link: tf (base_link -> laser); 10 posed" in stdout


def test_without_odometry_in_the_tree_scan_matching_estimates_the_motion(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = tmp_path / "mount_only.bag"
    write_tf_recording(bag, TfScene(scans=60, odometry=False, localisation=False))
    scans, poses, tally = poses_given(bag)
    assert tally.frames["odom"].source == "scan matching of this topic's scans (no odom in the tf tree)"
    assert tally.frames["map"].source == "as odom (no map in the tf tree)"
    for given in poses:
        assert given["base_link"] == pytest.approx(MOUNT)
        # odom starts at the first scan's base_link pose; the robot stands still
        assert same_pose(given["odom"], MOUNT, tol=0.01) and given["map"] == given["odom"]
    assert tally.frames["odom"].posed == 60

    status, stdout, _ = run_detect([str(bag), "--no-scan-matching"], capsys)
    assert status == 0
    assert "  odom: standing still: as base_link (no odom in the tf tree; scan matching off); 60 posed" in stdout


def test_where_scan_matching_fails_the_pose_is_predicted_and_the_summary_says_how_many() -> None:
    """A robot driving at 0.5 m/s in a room, then five scans without a return: their poses carry the
    velocity on, fading to standing still; the odom line counts them and says why the matches failed."""
    n = 360
    angles = -math.pi + 2 * math.pi / n * np.arange(n)

    def message(k: int, ranges: np.ndarray) -> ScanMessage:
        return ScanMessage("/scan", 100.0 + 0.1 * k, "laser", -math.pi, 2 * math.pi / n, 0.02, 8.0, ranges)

    room = [message(k, scan(angles, (0.05 * k, 0.0, 0.0), [], room_walls(5.0, 3.0), 8.0)) for k in range(10)]
    blank = [message(k, np.full(n, np.inf)) for k in range(10, 15)]
    source, tally = SensorPoses(None, None), TopicTally("sensor_msgs/msg/LaserScan")
    poses = [source.at(m, tally) for m in room + blank]
    assert [round(p["odom"][0], 3) for p in poses[9:]] == pytest.approx([0.45, 0.5, 0.545, 0.585, 0.62, 0.65], abs=0.003)
    assert all(p["map"] == p["odom"] for p in poses)
    assert tally.frames["odom"].line("odom") == (
        "  odom: scan matching of this topic's scans (no odom in the tf tree), of which 5 predicted where the "
        "match failed (5 too few pairs): the last matched velocity, fading to standing still over 1 s; 15 posed"
    )


# ------------------------------------------------------------ gaps, ranges and jumps
def scans_between(scans: list[ScanMessage], low: float, high: float) -> int:
    return sum(low < s.stamp < high for s in scans)


def test_scans_in_a_tf_gap_get_no_pose_past_it_and_are_counted(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = tmp_path / "gap.bag"
    scene = TfScene(scans=60, gap=(2.0, 3.0))
    scans = write_tf_recording(bag, scene)
    start = scans[0].stamp
    written = [t for _, _, ts in tf_messages(scene, start, scans[-1].stamp) for t in ts]

    def gap_of(child: str) -> tuple[float, float]:
        stamps = [t[2] for t in written if t[1] == child]
        return max(t for t in stamps if t <= start + 2.0), min(t for t in stamps if t >= start + 3.0)

    odom_gap, map_gap = gap_of("base_link"), gap_of("odom")  # map -> odom is written at a fifth of the rate
    in_odom_gap = {s.stamp for s in scans if odom_gap[0] < s.stamp < odom_gap[1]}
    in_map_gap = in_odom_gap | {s.stamp for s in scans if map_gap[0] < s.stamp < map_gap[1]}
    assert len(in_odom_gap) >= 9
    status, stdout, _ = run_detect([str(bag)], capsys)
    assert status == 0
    for frame, inside in (("odom", len(in_odom_gap)), ("map", len(in_map_gap))):
        assert f"  {frame}: tf ({frame} -> laser); {60 - inside} posed, {inside} without a pose (first t = " in stdout
    before, after = odom_gap
    assert f"a gap of {after - before:.3f} s ({before:.3f} to {after:.3f} s) is longer than max_gap 0.5 s" in stdout
    assert "  base_link: tf (base_link -> laser); 60 posed" in stdout

    status, stdout, _ = run_detect([str(bag), "--tf-max-gap", "2"], capsys)  # interpolated across
    assert status == 0 and "  odom: tf (odom -> laser); 60 posed\n" in stdout


def test_scans_before_the_first_transform_get_no_pose_rather_than_an_extrapolated_one(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = tmp_path / "late.bag"
    scans = write_tf_recording(bag, TfScene(scans=30, late_start=0.35, localisation=False))
    first_tf = scans[0].stamp - 0.013 + 0.35
    early = sum(s.stamp < first_tf for s in scans)
    assert early >= 3
    status, stdout, _ = run_detect([str(bag)], capsys)
    assert status == 0
    line = next(line for line in stdout.splitlines() if line.startswith("  odom:"))
    assert line.startswith(f"  odom: tf (odom -> laser); {30 - early} posed, {early} without a pose (first t = ")
    assert f"it has transforms from {first_tf:.3f} to" in line


def test_transforms_that_jump_back_in_time_are_named(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bag = tmp_path / "jump.bag"
    scans = write_tf_recording(bag, TfScene(scans=20, jump_back_at=40))
    stamp = scans[0].stamp - 0.013 + 40 / TF_RATE
    status, stdout, _ = run_detect([str(bag)], capsys)
    assert status == 0
    assert (f"  1 transform(s) odom -> base_link stamped earlier than one before them (first {stamp - 0.1:.3f} s "
            f"after {stamp:.3f} s): used in stamp order") in stdout


@pytest.mark.parametrize("gap", ["0", "-1", "nan", "inf"])
def test_a_bad_tf_max_gap_is_a_usage_error(gap: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bag = tmp_path / "driving.bag"
    write_tf_recording(bag, TfScene(scans=3))
    status, _, stderr = run_detect([str(bag), "--tf-max-gap", gap], capsys)
    assert status == 2 and "--tf-max-gap" in stderr


def test_the_help_documents_the_frame_options(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["detect", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "--no-scan-matching" in text and "--tf-max-gap" in text and "--tf-frame" in text and "/tf_static" in text
    assert "(default: 0.5)" in text


def test_a_cloud_in_an_optical_frame_gets_the_pose_of_the_camera_looking_along_its_z_axis() -> None:
    def transform(parent: str, child: str, xyz: tuple[float, float, float], q: tuple[float, float, float, float]):
        return SimpleNamespace(
            header=SimpleNamespace(frame_id=parent, stamp=SimpleNamespace(sec=0, nanosec=0)), child_frame_id=child,
            transform=SimpleNamespace(translation=SimpleNamespace(x=xyz[0], y=xyz[1], z=xyz[2]),
                                      rotation=SimpleNamespace(x=q[0], y=q[1], z=q[2], w=q[3])))

    tree = TransformTree()
    yaw = 0.5
    turned = (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))
    tree.add_transform(transform("base_link", "camera_link", (0.1, 0.2, 0.5), turned), static=True)
    # REP 103's optical frame of a level camera: z forward, x right, y down
    tree.add_transform(transform("camera_link", "camera_optical_frame", (0.0, 0.0, 0.0), (-0.5, 0.5, -0.5, 0.5)),
                       static=True)
    cloud = CloudMessage("/cloud", 1.0, "camera_optical_frame", np.zeros((0, 3)))
    tally = TopicTally("sensor_msgs/msg/PointCloud2")
    poses = SensorPoses(tree, None).at(cloud, tally)
    assert same_pose(poses["base_link"], (0.1, 0.2, yaw))
    assert "'camera_optical_frame' is an optical frame: its tf poses turned to x forward (its z axis)" in tally.notes
    assert tally.frames["odom"].source.startswith("standing still")
    # told the cloud is not optical, the frame's own axes are kept
    plain = SensorPoses(tree, None, optical=False).at(cloud, TopicTally("sensor_msgs/msg/PointCloud2"))
    assert same_pose(plain["base_link"], (0.1, 0.2, yaw - math.pi / 2))


def test_arrays_without_a_map_pose_are_not_fused_and_the_summary_counts_them() -> None:
    from agents.cli.detect import DetectSummary, _fuse, _TopicRun
    from detector import Bank, BankConfig, ConfidenceEnhancer
    from detector.bag import BagTopic
    from tests.scenes import driving_scene

    n = 360
    angles = -math.pi + 2 * math.pi / n * np.arange(n)
    bank = Bank(BankConfig.lidar(bank_size=6), angle_min=-math.pi, angle_increment=2 * math.pi / n, n_points=n,
                range_max=8.0)
    run = _TopicRun(BagTopic("/front", "sensor_msgs/msg/LaserScan", 40), BankConfig.lidar(), {}, {})
    enhancer = ConfidenceEnhancer(["/front", "/rear"])
    fused = unfused = 0
    for k, (t, ranges, pose, *_) in enumerate(driving_scene(angles, scans=40)):
        poses = {"base_link": (0.0, 0.0, 0.0), "odom": pose} | ({} if 15 <= k < 25 else {"map": pose})  # a map gap
        array = bank.add_scan(t, ranges, poses=poses)
        if not len(array):
            continue
        if _fuse(enhancer, run, array) is None:
            unfused += 1
            assert "map" not in array.frames
        else:
            fused += 1
    assert fused > 0 and unfused > 0 and run.tally.unfused == unfused
    summary = DetectSummary(Path("two.bag"), {"/front": run.tally}, 0, 0, 0, 0, 0, 4.0, 1.0)
    assert f"  {unfused} arrays without a map pose were not fused with the other topics" in summary.lines()
