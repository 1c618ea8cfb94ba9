"""A recording's /tf and /tf_static read into a tf tree: real scans written with known tf, ROS 1 and ROS 2.

The shared recordings carry no tf, so these tests write bags holding real
scans of one of them and a synthetic tf tree: a static laser mount on
``base_link``, ``odom -> base_link`` driving along a known straight,
turning path, and a fixed ``map -> odom`` offset.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np
import pytest

from rosbags.rosbag1 import Writer as Ros1Writer
from rosbags.rosbag2 import StoragePlugin, Writer as Ros2Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from detector.bag import BagReader, ScanMessage, list_topics, read_messages
from detector.bag_tf import read_tf
from detector.transforms import compose
from tests.conftest import real_scan

LEG_TRACKER = "leg_tracker_demo_stationary_simple_environment.bag"
LASERSCAN, TFMESSAGE = "sensor_msgs/msg/LaserScan", "tf2_msgs/msg/TFMessage"
MOUNT = (0.25, -0.1, 0.3)
"""The laser's pose in base_link (m, m, rad)."""
MAP_ODOM = (1.0, 2.0, 0.5)
"""odom's pose in map."""
VELOCITY = (0.3, 0.05, 0.1)
"""base_link's motion in odom (m/s, m/s, rad/s): a straight line in x, y and yaw, so interpolation is exact."""
Pose = tuple[float, float, float]
TF_RATE = 50.0

ROS1_STORE = get_typestore(Stores.ROS1_NOETIC)
ROS1_STORE.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", TFMESSAGE))
ROS2_STORE = get_typestore(Stores.LATEST)

Transform = tuple[str, str, float, tuple[float, float, float]]
"""parent, child, stamp (s), the child's pose in the parent."""


def base_in_odom(stamp: float, start: float, velocity: Pose = VELOCITY, origin: Pose = (0.0, 0.0, 0.0)) -> Pose:
    """Where the written odometry puts base_link at ``stamp``: at ``origin`` at ``start``, moving at ``velocity``."""
    t = stamp - start
    return (origin[0] + velocity[0] * t, origin[1] + velocity[1] * t, origin[2] + velocity[2] * t)


def laser_in(frame: str, stamp: float, start: float, velocity: Pose = VELOCITY, origin: Pose = (0.0, 0.0, 0.0)) -> Pose:
    """The laser's pose in ``frame`` (base_link, odom or map) at ``stamp``, from the known geometry."""
    if frame == "base_link":
        return MOUNT
    odom = compose(base_in_odom(stamp, start, velocity, origin), MOUNT)
    return odom if frame == "odom" else compose(MAP_ODOM, odom)


@dataclass(frozen=True)
class TfScene:
    """What to write: the real scans, and which parts of the tf tree (with what faults)."""

    scans: int | None = 40
    """How many of the recording's first scans (None: all)."""
    velocity: Pose = VELOCITY
    """base_link's motion in odom; (0, 0, 0) for the robot standing still, as the scans show it."""
    origin: Pose = (0.0, 0.0, 0.0)
    """base_link's pose in odom at the first scan."""
    base_frame: str = "base_link"
    """The robot's frame, as the tree names it."""
    static_mount: bool = True
    odometry: bool = True
    localisation: bool = True
    gap: tuple[float, float] | None = None
    """No odometry between these times (s after the first scan)."""
    late_start: float = 0.0
    """Odometry begins this long (s) after the first scan."""
    jump_back_at: int | None = None
    """The odometry transform of this index is written again, stamped 0.1 s earlier, after it."""


def real_scans(count: int | None, source: Path | None = None) -> list[ScanMessage]:
    """The first ``count`` scans (None: all) of ``source``'s first LaserScan topic, the leg tracker's by default."""
    source = source or real_scan(LEG_TRACKER)
    topic = next(t.name for t in list_topics(source) if t.msgtype == LASERSCAN)
    scans = []
    for msg in read_messages(source, [topic]):
        assert isinstance(msg, ScanMessage)
        scans.append(msg)
        if len(scans) == count:
            return scans
    if count is not None:
        raise AssertionError(f"the recording has fewer than {count} scans")
    return scans


def tf_messages(
    scene: TfScene, start: float, end: float, sensor: str = "laser"
) -> list[tuple[str, float, list[Transform]]]:
    """(topic, record time, transforms) of the scene's tf for scans from ``start`` to ``end`` in frame ``sensor``."""
    messages: list[tuple[str, float, list[Transform]]] = []
    if scene.static_mount:
        messages.append(("/tf_static", start, [(scene.base_frame, sensor, start, MOUNT)]))
    first = start - 0.013 + scene.late_start  # not in step with the scans
    count = int((end + 0.3 - first) * TF_RATE)  # map -> odom, at a fifth of the rate, past the last scan too
    for k in range(count):
        stamp = first + k / TF_RATE
        if scene.gap is not None and start + scene.gap[0] < stamp < start + scene.gap[1]:
            continue
        transforms: list[Transform] = []
        if scene.odometry:
            pose = base_in_odom(stamp, start, scene.velocity, scene.origin)
            transforms.append(("odom", scene.base_frame, stamp, pose))
        if scene.localisation and k % 10 == 0:
            transforms.append(("map", "odom", stamp, MAP_ODOM))
        if transforms:
            messages.append(("/tf", stamp, transforms))
        if scene.odometry and k == scene.jump_back_at:
            earlier = stamp - 0.1
            pose = base_in_odom(earlier, start, scene.velocity, scene.origin)
            messages.append(("/tf", stamp, [("odom", scene.base_frame, earlier, pose)]))
    return sorted(messages, key=lambda m: m[1])


def write_tf_recording(
    path: Path, scene: TfScene = TfScene(), *, ros1: bool = True, storage: str = "mcap", source: Path | None = None
) -> list[ScanMessage]:
    """A bag at ``path`` (ROS 1 ``.bag``, else a ROS 2 directory of ``storage``) of real scans and the scene's tf.

    The scans are those of ``source``'s first LaserScan topic (see :func:`real_scans`), written on
    ``/scan`` as they are, frame included. Returns the scans written.
    """
    scans = real_scans(scene.scans, source)
    start, end = scans[0].stamp, scans[-1].stamp
    records = [("/scan", s.stamp, _laserscan(s, ros1)) for s in scans]
    tf = tf_messages(scene, start, end, scans[0].frame_id)
    records += [(topic, stamp, _tfmessage(transforms, ros1)) for topic, stamp, transforms in tf]
    records.sort(key=lambda r: r[1])
    _write(path, records, ros1, storage)
    return scans


def _write(path: Path, records: Sequence[tuple[str, float, object]], ros1: bool, storage: str) -> None:
    store = ROS1_STORE if ros1 else ROS2_STORE
    types = {"/scan": LASERSCAN, "/tf": TFMESSAGE, "/tf_static": TFMESSAGE}
    if ros1:
        with Ros1Writer(path) as writer:
            connections = {t: writer.add_connection(t, m, typestore=store) for t, m in types.items()}
            for topic, stamp, msg in records:
                writer.write(connections[topic], round(stamp * 1e9), store.serialize_ros1(msg, types[topic]))
        return
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    with Ros2Writer(path, version=9, storage_plugin=plugin) as writer:
        connections = {t: writer.add_connection(t, m, typestore=store) for t, m in types.items()}
        for topic, stamp, msg in records:
            writer.write(connections[topic], round(stamp * 1e9), store.serialize_cdr(msg, types[topic]))


def _header(stamp: float, frame: str, ros1: bool) -> object:
    types = (ROS1_STORE if ros1 else ROS2_STORE).types
    sec = int(stamp)
    time = types["builtin_interfaces/msg/Time"](sec=sec, nanosec=round((stamp - sec) * 1e9))
    if ros1:
        return types["std_msgs/msg/Header"](seq=0, stamp=time, frame_id=frame)
    return types["std_msgs/msg/Header"](stamp=time, frame_id=frame)


def _laserscan(scan: ScanMessage, ros1: bool) -> object:
    types = (ROS1_STORE if ros1 else ROS2_STORE).types
    n = scan.ranges.shape[0]
    return types[LASERSCAN](
        header=_header(scan.stamp, scan.frame_id, ros1), angle_min=scan.angle_min,
        angle_max=scan.angle_min + scan.angle_increment * (n - 1), angle_increment=scan.angle_increment,
        time_increment=scan.time_increment, scan_time=0.1, range_min=scan.range_min, range_max=scan.range_max,
        ranges=scan.ranges.astype(np.float32), intensities=np.zeros(0, dtype=np.float32),
    )


def _tfmessage(transforms: Iterable[Transform], ros1: bool) -> object:
    types = (ROS1_STORE if ros1 else ROS2_STORE).types
    stamped = []
    for parent, child, stamp, (x, y, yaw) in transforms:
        stamped.append(types["geometry_msgs/msg/TransformStamped"](
            header=_header(stamp, parent, ros1), child_frame_id=child,
            transform=types["geometry_msgs/msg/Transform"](
                translation=types["geometry_msgs/msg/Vector3"](x=x, y=y, z=0.1),
                rotation=types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)),
            ),
        ))
    return types[TFMESSAGE](transforms=stamped)


def same_pose(a: Sequence[float], b: Sequence[float], tol: float = 1e-9) -> bool:
    """Equal positions and yaws (modulo a turn) to ``tol``."""
    return bool(np.allclose(a[:2], b[:2], atol=tol) and abs(math.remainder(a[2] - b[2], 2 * math.pi)) < tol)


# ---------------------------------------------------------------- tests
@pytest.mark.parametrize(("ros1", "storage"), [(True, ""), (False, "sqlite3"), (False, "mcap")])
def test_the_tree_of_a_written_recording_gives_the_known_geometry_at_every_scan(
    tmp_path: Path, ros1: bool, storage: str
) -> None:
    path = tmp_path / ("with_tf.bag" if ros1 else storage)
    scans = write_tf_recording(path, ros1=ros1, storage=storage)
    with BagReader(path) as bag:
        reading = read_tf(bag)
        assert [m.stamp for m in bag.messages()] == [s.stamp for s in scans]  # tf is not a sensor topic
    assert [(t.name, t.is_static_tf) for t in reading.topics] == [("/tf", False), ("/tf_static", True)]
    tree, start = reading.tree, scans[0].stamp
    assert tree.frames == ["base_link", "laser", "map", "odom"]
    assert tree.is_static("laser") and not tree.is_static("base_link")
    assert (reading.refused, reading.unreadable, reading.jumps()) == (0, 0, [])
    for scan in scans:
        for frame in ("base_link", "odom", "map"):
            assert same_pose(tree.lookup(frame, "laser", scan.stamp), laser_in(frame, scan.stamp, start))


def test_static_transforms_hold_for_all_time(tmp_path: Path) -> None:
    path = tmp_path / "mount_only.bag"
    scans = write_tf_recording(path, TfScene(scans=5, odometry=False, localisation=False))
    with BagReader(path) as bag:
        tree = read_tf(bag).tree
    assert tree.frames == ["base_link", "laser"]
    for stamp in (scans[0].stamp - 1000.0, scans[-1].stamp + 1000.0):
        assert same_pose(tree.lookup("base_link", "laser", stamp), MOUNT)


def test_a_transform_stamped_earlier_than_one_before_it_is_named(tmp_path: Path) -> None:
    path = tmp_path / "jump.bag"
    scans = write_tf_recording(path, TfScene(scans=10, jump_back_at=20))
    with BagReader(path) as bag:
        reading = read_tf(bag)
    (line,) = reading.jumps()
    assert line.startswith("1 transform(s) odom -> base_link stamped earlier than one before them (first ")
    assert "used in stamp order" in line
    # the late transform agrees with the path, so lookups are unchanged
    stamp = scans[5].stamp
    assert same_pose(reading.tree.lookup("odom", "laser", stamp), laser_in("odom", stamp, scans[0].stamp))


def test_a_transform_giving_a_frame_a_second_parent_is_refused_and_counted(tmp_path: Path) -> None:
    path = tmp_path / "two_parents.bag"
    scans = real_scans(3)
    start = scans[0].stamp
    records = [("/scan", s.stamp, _laserscan(s, True)) for s in scans]
    records += [
        ("/tf", start, _tfmessage([("odom", "base_link", start, (0.0, 0.0, 0.0))], True)),
        ("/tf", start + 0.01, _tfmessage([("map", "base_link", start + 0.01, (1.0, 0.0, 0.0)),
                                          ("odom", "base_link", start + 0.02, (0.1, 0.0, 0.0))], True)),
    ]
    _write(path, sorted(records, key=lambda r: r[1]), True, "")
    with BagReader(path) as bag:
        reading = read_tf(bag)
    assert (reading.transforms, reading.refused) == (2, 1)
    assert "/tf: frame 'base_link' already has parent 'odom'" in reading.first_refusal
    assert reading.tree.span("base_link") == pytest.approx((start, start + 0.02))


def test_a_recording_without_tf_gives_an_empty_tree() -> None:
    with BagReader(real_scan(LEG_TRACKER)) as bag:
        reading = read_tf(bag)
        assert bag.tf_topics == []
    assert (reading.topics, reading.transforms, reading.tree.frames) == ((), 0, [])


def test_the_older_ros1_tf_message_type_is_read_as_well(tmp_path: Path) -> None:
    store = get_typestore(Stores.ROS1_NOETIC)
    store.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", "tf/msg/tfMessage"))
    scans = real_scans(2)
    start = scans[0].stamp
    message = _tfmessage([("odom", "base_link", start, (1.0, 2.0, 0.3))], True)  # the same bytes as tf/tfMessage
    path = tmp_path / "old_tf.bag"
    with Ros1Writer(path) as writer:
        connection = writer.add_connection("/tf", "tf/msg/tfMessage", typestore=store)
        writer.write(connection, round(start * 1e9), ROS1_STORE.serialize_ros1(message, TFMESSAGE))
    with BagReader(path) as bag:
        assert [(t.name, t.msgtype) for t in bag.tf_topics] == [("/tf", "tf/msg/tfMessage")]
        tree = read_tf(bag).tree
    assert same_pose(tree.lookup("odom", "base_link", start), (1.0, 2.0, 0.3))


@pytest.mark.parametrize("layout", ["ros1", "cdr little-endian", "cdr big-endian"])
def test_transforms_read_straight_from_their_bytes_match_what_rosbags_decodes(layout: str) -> None:
    from detector.bag import _planar, _tf_cdr, _tf_ros1

    rng = np.random.default_rng(3)
    ros1 = layout == "ros1"
    transforms = [("/odom" if k % 2 else "map", f"frame_{k}" * (k + 1), 1e9 + rng.uniform(0, 100),
                   tuple(rng.uniform(-5, 5, 3))) for k in range(5)]
    message = _tfmessage(transforms, ros1)
    if ros1:
        raw, fast = bytes(ROS1_STORE.serialize_ros1(message, TFMESSAGE)), _tf_ros1
        decoded = ROS1_STORE.deserialize_ros1(raw, TFMESSAGE)
    else:
        raw = bytes(ROS2_STORE.serialize_cdr(message, TFMESSAGE, little_endian=layout.endswith("little-endian")))
        fast, decoded = _tf_cdr, ROS2_STORE.deserialize_cdr(raw, TFMESSAGE)
    assert fast(raw) == [_planar(t) for t in decoded.transforms]
    got = fast(raw)
    assert [(p, c) for p, c, _, _ in got] == [(p.lstrip("/"), c) for p, c, _, _ in transforms]
    for (_, _, stamp, pose), (_, _, want_stamp, want) in zip(got, transforms):
        assert stamp == pytest.approx(want_stamp, abs=1e-9) and same_pose(pose, want)
    with pytest.raises((ValueError, struct.error)):  # cut short: rosbags then decides
        fast(raw[:-3] if ros1 else raw[:30])
