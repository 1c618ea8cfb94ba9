"""``mof detect``: find moving objects in the LaserScan / PointCloud2 topics of a recording.

One bank per topic, the confidence enhancer when there are several, one JSON
line per reported array (each topic's, and the fused one), optional PNG
frames and a GIF of them, and a summary with rates and speed.

Each sensor's pose in ``base_link``, ``odom`` and ``map`` comes from the
recording's ``/tf`` and ``/tf_static``, interpolated at each message's stamp,
where the tree has it (see :class:`SensorPoses`): the mount from ``--mount``
(else the origin) where the tree lacks it, ``odom`` from scan matching where
the tree has no odometry, and ``map`` as ``odom`` where it has no map.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import os
import re
import signal
import sys
import threading
import time
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Iterator, Mapping, NoReturn, Sequence, TextIO

from agents.cli import json_object_file

if TYPE_CHECKING:
    from detector import Bank, BankConfig, ConfidenceEnhancer, MovingObjectArray
    from detector.bag import BadMessage, BagReader, BagTopic, Recovery, SensorMessage
    from detector.bag_tf import TfReading
    from detector.scan_matching import ScanOdometry
    from detector.transforms import TransformTree
    from detector.visual import FrameDrawer, GifWriter

    PoseOf = Callable[[SensorMessage, dict[str, "Pose2D"]], "Pose2D | str"]
    """How one frame's pose is found for a message, given the poses found before it: the pose, or why none."""

Pose2D = tuple[float, float, float]
CONFIG_CHOICES = ("default", "paper")
WORLD_AND_BASE_FRAMES = ("base_link", "odom", "map")
FUSED = "fused"
"""The ``topic`` of the JSON lines holding the confidence enhancer's arrays."""
DEFAULT_CLOUD_PROJECTION: dict[str, float | int] = dict(
    z_min=-0.1, z_max=0.5, leaf=0.02, n_bins=360, surface_depth=0.15, surface_growth=0.012,
)
"""Point clouds: keep points from 0.1 m below to 0.5 m above the sensor, 2 cm voxels, 180 deg in 360 bins,
each bin the mean of its nearest surface (``detector.pointcloud.DEPTH_CAMERA_SURFACE``)."""
DEFAULT_VIDEO_FPS = 10.0
DEFAULT_TF_MAX_GAP = 0.5
"""Longest time (s) between two transforms of a tf edge that a pose is interpolated across."""
EXIT_DAMAGED, EXIT_USAGE = 1, 2
EXIT_INTERRUPTED = 128 + signal.SIGINT
EXIT_BROKEN_PIPE = 128 + signal.SIGPIPE
"""What a shell reports for a tool ended by SIGPIPE (as ``cat`` is when its reader goes away)."""


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``detect`` subcommand to the ``mof`` parser."""
    parser = subparsers.add_parser(
        "detect",
        help="find moving objects in a ROS 1 / ROS 2 / MCAP recording",
        description=(
            "Run one detector bank per LaserScan / PointCloud2 topic of BAG (a ROS 1 .bag, a ROS 2 "
            "bag directory, or a .db3 / .mcap file), fuse the topics' confidences when there are "
            "several, and print a summary. Each sensor's pose in base_link, odom and map comes from "
            "the recording's /tf and /tf_static, interpolated at each message's stamp (never "
            "extrapolated); where the tree lacks the sensor's mount, from --mount (else base_link's "
            "origin); where it has no odom, from scan matching of each LaserScan topic (the robot "
            "taken as standing still with --no-scan-matching, and for point clouds); where it has "
            "no map, map is odom. The summary says where each frame came from."
        ),
        epilog=(
            "exit status: 0 done; 1 the recording is damaged past where it could be read (the summary "
            f"covers what was read); 2 a bad argument or input; {EXIT_INTERRUPTED} interrupted (Ctrl-C; "
            f"the summary so far is printed); {EXIT_BROKEN_PIPE} the reader of standard output went away."
        ),
    )
    parser.add_argument("bag", type=Path, metavar="BAG", help="the recording")
    parser.add_argument(
        "--topic", dest="topics", action="append", default=[], metavar="T",
        help="a topic to read (repeatable; default: every LaserScan and PointCloud2 topic)",
    )
    parser.add_argument(
        "--out", metavar="FILE",
        help=(
            "write one JSON line per reported object array to FILE ('-': standard output), each with "
            f"its 'topic' (or '{FUSED}' for the enhancer's arrays when several topics are read) "
            "(default: none)"
        ),
    )
    parser.add_argument(
        "--frames-dir", type=Path, metavar="DIR",
        help="draw a PNG per reported array into DIR, created if missing (needs matplotlib; default: none)",
    )
    parser.add_argument(
        "--video", type=Path, metavar="FILE.gif",
        help=(
            "write the frames (as --frames-dir draws them) to an animated GIF; other formats such as "
            ".mp4 would need an ffmpeg backend and are refused (needs matplotlib; default: none)"
        ),
    )
    parser.add_argument(
        "--video-fps", type=float, default=DEFAULT_VIDEO_FPS, metavar="FPS",
        help="frames per second of --video (default: %(default)s)",
    )
    parser.add_argument(
        "--config", default="default", metavar="paper|default|FILE.json",
        help=(
            "bank settings: 'default' (this project's lidar/camera presets), 'paper' (the "
            "paper's Table 1), or a JSON object of BankConfig fields used for every topic "
            "(default: '%(default)s')"
        ),
    )
    parser.add_argument(
        "--mount", dest="mounts", action="append", type=parse_mount, default=[],
        metavar="TOPIC=x,y,yaw",
        help=(
            "pose of TOPIC's sensor in base_link (m, m, rad; repeatable), used where the tf tree lacks "
            "it (default: the tree's, else 0,0,0)"
        ),
    )
    parser.add_argument(
        "--no-scan-matching", dest="scan_matching", action="store_false",
        help=(
            "where the tf tree has no odom, take the robot as standing still instead of estimating "
            "each LaserScan sensor's motion by scan matching (default: scan matching)"
        ),
    )
    parser.add_argument(
        "--tf-frame", dest="tf_frames", action="append", type=parse_tf_frame, default=[],
        metavar="FRAME=NAME",
        help=(
            "the tf tree's name NAME for FRAME (base_link, odom or map; repeatable), such as "
            "base_link=base_footprint; the objects' frames keep their names (default: the same names)"
        ),
    )
    parser.add_argument(
        "--tf-max-gap", type=float, default=DEFAULT_TF_MAX_GAP, metavar="SECONDS",
        help=(
            "longest time between two transforms of a tf edge that a pose is interpolated across; a "
            "message in a longer gap gets no pose in the frames past it, counted in the summary "
            "(default: %(default)s)"
        ),
    )
    parser.add_argument(
        "--cloud-projection", type=Path, metavar="FILE.json",
        help=(
            "PointCloud2 topics: a JSON object of CloudProjection fields (default: "
            + ", ".join(f"{k}={v}" for k, v in DEFAULT_CLOUD_PROJECTION.items())
            + "; optical when the frame's name ends in 'optical_frame')"
        ),
    )
    parser.add_argument(
        "--quiet", action="store_true",
        help=(
            "no progress bar and no summary (default: the summary; the bar shows only when standard "
            "error is a terminal)"
        ),
    )
    parser.set_defaults(handler=run)

    def one_line_error(message: str) -> NoReturn:
        # argparse would print the usage first: a user's mistake is one line here, as every other.
        parser.exit(EXIT_USAGE, f"{parser.prog}: error: {message} (see {parser.prog} --help)\n")

    parser.error = one_line_error  # type: ignore[method-assign]


def run(args: argparse.Namespace) -> int:
    """Handle ``mof detect``; returns the exit status (see the parser's epilog)."""
    # On a recording, numba's start-up (~0.5 s, ~160 MB) costs more than its kernels save:
    # run the detector's plain path unless MOF_NO_NUMBA is set (to "" for the compiled one).
    os.environ.setdefault("MOF_NO_NUMBA", "1")
    try:
        return _run(args)
    except BrokenPipeError:
        _discard_standard_output()
        return EXIT_BROKEN_PIPE
    except KeyboardInterrupt:  # before or after reading, where stopping at once is clean
        print("mof detect: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


def _run(args: argparse.Namespace) -> int:
    from detector.bag import BagReader

    started = time.perf_counter()
    try:
        configs = load_configs(args.config)
        projection = load_projection(args.cloud_projection)
        mounts = _mount_table(args.mounts)
        pose_options = PoseOptions(args.scan_matching, args.tf_max_gap, _tf_frame_table(args.tf_frames))
        _check_outputs(args)
    except (ValueError, TypeError, OSError, ImportError) as err:  # config fields of the wrong type raise TypeError
        return _fail(err)
    with ExitStack() as stack:
        try:
            reader = stack.enter_context(BagReader(args.bag))
            chosen = _choose(reader, args.topics, mounts)
            out = stack.enter_context(_open_output(args.out))
            sink = stack.enter_context(_Sink.open(out, args.frames_dir, args.video, args.video_fps))
        except (ValueError, OSError, ImportError) as err:
            return _fail(err)
        progress = not args.quiet and sys.stderr.isatty()
        with _stop_on_interrupt() as stopped:
            summary = _detect(
                reader, chosen, configs, projection, mounts, pose_options, sink, progress, stopped, started
            )
    if not args.quiet:
        stream = sys.stderr if args.out == "-" else sys.stdout
        print("\n".join(summary.lines()), file=stream)
    sys.stdout.flush()  # a reader gone away shows here, inside the handler of a broken pipe
    if summary.interrupted:
        return EXIT_INTERRUPTED
    if summary.damage:
        print(f"mof detect: error: {summary.damage}", file=sys.stderr)
        return EXIT_DAMAGED
    return 0


def _fail(err: Exception) -> int:
    print(f"mof detect: error: {err}", file=sys.stderr)
    return EXIT_USAGE


def _discard_standard_output() -> None:
    """Point standard output at the null device, so the interpreter's last flush finds no broken pipe."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):  # standard output is not a file descriptor: nothing is left to flush
        pass


@contextmanager
def _stop_on_interrupt() -> Iterator[Callable[[], bool]]:
    """While inside, a first Ctrl-C (SIGINT) asks the run to stop between messages; a second ends it at once.

    Yields a function telling whether a stop was asked. Outside the main thread
    (no signal handlers there) it never is.
    """
    asked: list[bool] = []
    if threading.current_thread() is not threading.main_thread():
        yield lambda: False
        return

    def ask(signum: int, frame: object) -> None:
        asked.append(True)
        signal.signal(signal.SIGINT, signal.default_int_handler)

    previous = signal.signal(signal.SIGINT, ask)
    try:
        yield lambda: bool(asked)
    finally:
        signal.signal(signal.SIGINT, previous)


# ------------------------------------------------------------------ arguments
def parse_mount(text: str) -> tuple[str, Pose2D]:
    """Parse ``TOPIC=x,y,yaw`` (metres, metres, radians)."""
    topic, sep, values = text.rpartition("=")
    parts = values.split(",")
    try:
        pose = tuple(float(p) for p in parts)
    except ValueError:
        pose = ()
    if not sep or not topic or len(pose) != 3 or not all(math.isfinite(v) for v in pose):
        raise argparse.ArgumentTypeError(
            f"--mount expects TOPIC=x,y,yaw with three finite numbers (m, m, rad), got {text!r}"
        )
    return topic, (pose[0], pose[1], pose[2])


def parse_tf_frame(text: str) -> tuple[str, str]:
    """Parse ``FRAME=NAME`` (FRAME one of base_link, odom, map; NAME a tf frame)."""
    frame, sep, name = text.partition("=")
    name = name.strip().lstrip("/")
    if not sep or frame not in WORLD_AND_BASE_FRAMES or not name or any(c.isspace() for c in name):
        raise argparse.ArgumentTypeError(
            f"--tf-frame expects FRAME=NAME with FRAME one of {list(WORLD_AND_BASE_FRAMES)} and NAME a tf "
            f"frame's name, got {text!r}"
        )
    return frame, name


def _tf_frame_table(pairs: Sequence[tuple[str, str]]) -> dict[str, str]:
    table: dict[str, str] = {}
    for frame, name in pairs:
        if table.get(frame, name) != name:
            raise ValueError(f"--tf-frame given twice for {frame!r} with different names")
        table[frame] = name
    return table


def _mount_table(mounts: Sequence[tuple[str, Pose2D]]) -> dict[str, Pose2D]:
    table: dict[str, Pose2D] = {}
    for topic, pose in mounts:
        if topic in table and table[topic] != pose:
            raise ValueError(f"--mount given twice for {topic!r} with different poses")
        table[topic] = pose
    return table


def load_configs(choice: str) -> dict[str, BankConfig]:
    """Bank settings per message type for ``--config`` (``default``, ``paper`` or a JSON file)."""
    from detector import BankConfig
    from detector.bag import LASERSCAN, POINTCLOUD2

    if choice == "default":
        return {LASERSCAN: BankConfig.lidar(), POINTCLOUD2: BankConfig.camera()}
    if choice == "paper":
        return {LASERSCAN: BankConfig.paper_laserscan(), POINTCLOUD2: BankConfig.paper_pointcloud()}
    if Path(choice).suffix.lower() != ".json":
        raise ValueError(f"--config must be one of {CONFIG_CHOICES} or a .json file, got {choice!r}")
    values = json_object_file(Path(choice), "--config", "BankConfig")
    try:
        config = BankConfig.from_dict(values)
    except (ValueError, TypeError) as err:
        raise type(err)(f"--config file {choice!r}: {err}") from None
    return {LASERSCAN: config, POINTCLOUD2: config}


def load_projection(path: Path | None) -> dict[str, object]:
    """CloudProjection fields for ``--cloud-projection`` (the defaults updated by the file's)."""
    if path is None:
        return dict(DEFAULT_CLOUD_PROJECTION)
    from detector.pointcloud import CloudProjection

    values = dict(DEFAULT_CLOUD_PROJECTION) | json_object_file(path, "--cloud-projection", "CloudProjection")
    try:
        CloudProjection.from_dict(values)  # fail before reading the recording, not at its first cloud
    except (ValueError, TypeError) as err:
        raise type(err)(f"--cloud-projection file {str(path)!r}: {err}") from None
    return values




def _check_outputs(args: argparse.Namespace) -> None:
    """Refuse output paths that cannot be written, before anything is created."""
    from detector.validation import check_number

    if args.out not in (None, "-"):
        out = Path(args.out)
        if out.is_dir():
            raise ValueError(f"--out {str(out)!r} is a directory; give a file name")
        _check_parent("--out", out, args.bag)
    if args.frames_dir is not None and args.frames_dir.exists() and not args.frames_dir.is_dir():
        raise ValueError(f"--frames-dir {str(args.frames_dir)!r} exists and is not a directory")
    check_number("--video-fps", args.video_fps, 0.5, 100.0)
    if args.video is not None:
        from detector.visual import check_video_path

        try:
            check_video_path(args.video)
        except ValueError as err:
            raise ValueError(f"--video: {err}") from None
        _check_parent("--video", args.video, args.bag)
    if (args.frames_dir is not None or args.video is not None) and importlib.util.find_spec("matplotlib") is None:
        raise ImportError("--frames-dir and --video need matplotlib: pip install moving-objects-flow[plot]")


def _check_parent(option: str, path: Path, recording: Path) -> None:
    """Refuse an output file whose directory is missing, or that is the recording itself."""
    parent = path.parent
    if not parent.is_dir():
        raise ValueError(f"{option} {str(path)!r}: directory {str(parent)!r} does not exist")
    if path.exists() and path.resolve() == recording.resolve():
        raise ValueError(f"{option} {str(path)!r} is the recording being read; give another file")


def _choose(reader: BagReader, topics: Sequence[str], mounts: Mapping[str, Pose2D]) -> list[BagTopic]:
    """The topics to read, checked against the mounts given."""
    chosen = reader.select(topics)
    names = [t.name for t in chosen]
    unknown = sorted(set(mounts) - set(names))
    if unknown:
        raise ValueError(f"--mount names topic(s) {unknown} that are not being read; topics read: {names}")
    return chosen


@dataclass(frozen=True)
class PoseOptions:
    """Where sensor poses may come from: scan matching where the tf tree has no odom, tf's longest gap (s),
    and the tf tree's names of the frames."""

    scan_matching: bool = True
    tf_max_gap: float = DEFAULT_TF_MAX_GAP
    tf_frames: Mapping[str, str] = field(default_factory=dict)
    """The tf tree's names of base_link, odom and map, where they differ (``--tf-frame``)."""

    def __post_init__(self) -> None:
        from detector.validation import check_bool, check_choice, check_number

        check_bool("--no-scan-matching", self.scan_matching)
        check_number("--tf-max-gap", self.tf_max_gap, 0.0, 3600.0, low_open=True)
        for frame, name in self.tf_frames.items():
            check_choice("--tf-frame FRAME", frame, WORLD_AND_BASE_FRAMES)
            if not isinstance(name, str) or not name:
                raise TypeError(f"--tf-frame {frame}= needs a tf frame's name, got {name!r}")
        names = list(self.tf_frames.values())
        if len(set(names)) != len(names):
            raise ValueError(f"--tf-frame gives one tf frame to several frames: {dict(self.tf_frames)}")


# ------------------------------------------------------------------ the run
@dataclass
class FrameTally:
    """Where one frame's sensor poses came from for a topic, and the messages that got none."""

    source: str = ""
    posed: int = 0
    missing: int = 0
    first_missing: str = ""

    def line(self, frame: str) -> str:
        """One summary line: the frame, its source, and the messages without a pose with the first reason."""
        text = f"  {frame}: {self.source}; {self.posed} posed"
        if self.missing:
            text += f", {self.missing} without a pose (first {self.first_missing})"
        return text


@dataclass
class TopicTally:
    """What happened to one topic during a run."""

    msgtype: str
    frame_id: str = ""
    messages: int = 0
    unreadable: int = 0
    first_unreadable: str = ""
    rejected: int = 0
    first_rejection: str = ""
    arrays: int = 0
    objects: int = 0
    bank_size: int | None = None
    frames: dict[str, FrameTally] = field(default_factory=dict)
    """Per frame (base_link, odom, map), where the sensor's poses came from."""
    notes: list[str] = field(default_factory=list)
    """What the tf tree lacked for this topic, and what was done instead."""
    unfused: int = 0
    """Arrays with objects but no map pose (in a tf gap), not fused with the other topics."""


@dataclass(frozen=True)
class DetectSummary:
    """Counts, rates and timing of one ``mof detect`` run."""

    bag: Path
    topics: Mapping[str, TopicTally]
    arrays_written: int
    objects_written: int
    fused_arrays: int
    """Arrays of the confidence enhancer (one per topic array, when several topics are read)."""
    raised_confidences: int
    """Objects whose confidence the enhancer raised."""
    frames_drawn: int
    recording_span: float
    """Time from the first to the last message read (s)."""
    wall_time: float
    """Time this run took, opening the recording included (s)."""
    messages_to_read: int = 0
    recovery: Recovery | None = None
    """Set when the recording is a damaged ROS 1 bag read up to its damage."""
    interrupted: bool = False
    damage: str = ""
    """Why reading stopped before the end of the recording, when its storage broke."""
    tf: TfReading | None = None
    """The recording's tf tree and what went into it."""

    @property
    def speedup(self) -> float:
        """How many times faster than real time the recording was processed."""
        return self.recording_span / self.wall_time if self.wall_time > 0 else math.inf

    def lines(self) -> list[str]:
        """The summary as printed, one line per item."""
        span = self.recording_span
        out = [f"recording: {self.bag.name} ({span:.1f} s)"]
        if self.recovery is not None:
            out.append(self.recovery.describe())
        if self.tf is not None:
            out.extend(tf_lines(self.tf))
        for name, t in self.topics.items():
            kind = t.msgtype.rsplit("/", 1)[-1]
            unreadable = f"{t.unreadable} unreadable, " if t.unreadable else ""
            out.append(
                f"{name} [{kind}, frame {t.frame_id or '?'}, bank {t.bank_size or '-'}]: "
                f"{t.messages} read ({_rate(t.messages, span)}), {unreadable}{t.rejected} rejected, "
                f"{t.arrays} arrays ({_rate(t.arrays, span)}), {t.objects} objects"
            )
            if t.first_unreadable:
                out.append(f"  first unreadable (skipped): {t.first_unreadable}")
            if t.first_rejection:
                out.append(f"  first rejection: {t.first_rejection}")
            out.extend(f"  {note}" for note in t.notes)
            out.extend(tally.line(frame) for frame, tally in t.frames.items())
            if t.unfused:
                out.append(f"  {t.unfused} arrays without a map pose were not fused with the other topics")
        out.append(
            f"reported: {self.arrays_written} arrays with {self.objects_written} objects "
            f"({_rate(self.arrays_written, span)})"
        )
        if self.fused_arrays:
            out.append(
                f"fused: {self.fused_arrays} arrays, {self.raised_confidences} objects with a confidence "
                "raised by another topic"
            )
        if self.frames_drawn:
            out.append(f"frames drawn: {self.frames_drawn}")
        out.append(f"wall time: {self.wall_time:.3f} s, {speed_text(self.speedup, span)}")
        read = sum(t.messages + t.unreadable for t in self.topics.values())
        if self.interrupted:
            out.append(
                f"interrupted: stopped after {read} of {self.messages_to_read} messages; the counts are up to there"
            )
        if self.damage:
            out.append(f"stopped early: the recording cannot be read past message {read} of {self.messages_to_read}")
        return out


def tf_lines(tf: TfReading) -> list[str]:
    """What the summary says of the recording's tf: its topics and frames, and what was wrong with them."""
    if not tf.topics:
        return ["tf: none in the recording"]
    topics = ", ".join(f"{t.name} ({t.count} msgs)" for t in tf.topics)
    out = [f"tf: {topics}: {tf.transforms} transforms, frames {', '.join(tf.tree.frames) or 'none'}"]
    if tf.missing:
        out.append(f"  only {tf.messages} of the {tf.messages + tf.missing} tf messages listed could be reached "
                   "(damaged storage): the tree lacks the transforms of the others")
    if tf.unreadable:
        out.append(f"  {tf.unreadable} tf messages unreadable (skipped), first {tf.first_unreadable}")
    if tf.refused:
        out.append(f"  {tf.refused} transforms refused (skipped), first {tf.first_refusal}")
    out.extend(f"  {line}" for line in tf.jumps())
    return out


def detect_recording(
    bag: Path,
    topics: Sequence[str] = (),
    *,
    configs: Mapping[str, BankConfig] | None = None,
    projection: Mapping[str, object] | None = None,
    mounts: Mapping[str, Pose2D] | None = None,
    out: TextIO | None = None,
    frames_dir: Path | None = None,
    video: Path | None = None,
    video_fps: float = DEFAULT_VIDEO_FPS,
    progress: bool = False,
    pose_options: PoseOptions = PoseOptions(),
) -> DetectSummary:
    """Run the detector over ``topics`` of ``bag`` (all sensor topics when empty).

    Writes a JSON line per reported array to ``out`` (each topic's, and with
    several topics the enhancer's, fused over them), a PNG per reported array
    to ``frames_dir`` and the frames as a GIF to ``video``. Sensor poses
    come from the recording's tf, ``mounts`` and scan matching as ``mof
    detect`` takes them (see :class:`SensorPoses`).
    """
    from detector.bag import BagReader

    started = time.perf_counter()
    configs = configs or load_configs("default")
    projection = dict(DEFAULT_CLOUD_PROJECTION if projection is None else projection)
    mounts = dict(mounts or {})
    with BagReader(bag) as reader:
        chosen = _choose(reader, topics, mounts)
        with _Sink.open(out, frames_dir, video, video_fps) as sink:
            return _detect(
                reader, chosen, configs, projection, mounts, pose_options, sink, progress, lambda: False, started
            )


def _detect(
    reader: BagReader,
    chosen: Sequence[BagTopic],
    configs: Mapping[str, BankConfig],
    projection: Mapping[str, object],
    mounts: Mapping[str, Pose2D],
    pose_options: PoseOptions,
    sink: _Sink,
    progress: bool,
    stopped: Callable[[], bool],
    started: float,
) -> DetectSummary:
    """Read the recording's tf, then feed the chosen topics' messages to their banks until the end, damage or a stop.

    ``started``: when the run began (``time.perf_counter()``), for its wall time.
    """
    from detector import ConfidenceEnhancer
    from detector.bag import BagError
    from detector.bag_tf import read_tf

    try:
        tf = read_tf(reader, max_gap=pose_options.tf_max_gap)
    except BagError as err:  # the storage broke while reading tf: go on as if the recording had none
        tf = None
        tf_damage = f"reading tf (the run went on without it): {err}"
    else:
        tf_damage = ""
    tree = tf.tree if tf is not None and tf.transforms else None
    runs = {
        t.name: _TopicRun(
            t, configs[t.msgtype], projection,
            SensorPoses(
                tree, mounts.get(t.name), pose_options.scan_matching, _optical_setting(projection),
                pose_options.tf_frames,
            ),
        )
        for t in chosen
    }
    enhancer = ConfidenceEnhancer(list(runs)) if len(runs) > 1 else None
    total = sum(t.count for t in chosen)
    damage, interrupted = "", False
    with _progress_bar(total, progress) as advance:

        def skip(bad: BadMessage) -> None:
            sink.saw(bad.record_time)
            runs[bad.topic].unreadable(bad)
            advance()

        try:
            for msg in reader.messages(list(runs), on_bad=skip):
                sink.saw(msg.stamp)
                topic_run = runs[msg.topic]
                array = topic_run.add(msg)
                if array is not None:
                    fused = _fuse(enhancer, topic_run, array)
                    if len(array):
                        sink.report(topic_run, array, fused)
                advance()
                if stopped():
                    interrupted = True
                    break
        except BagError as err:
            damage = str(err)
    read = sum(r.tally.messages + r.tally.unreadable for r in runs.values())
    if not (damage or interrupted) and read < total:
        # rosbags may end a damaged MCAP chunk without an error: the index's counts tell
        damage = (f"cannot read {str(reader.path)!r} (corrupt, truncated or unsupported): only {read} of the "
                  f"{total} messages its index lists could be reached")
    damage = damage or tf_damage
    return DetectSummary(
        bag=reader.path,
        topics={name: r.tally for name, r in runs.items()},
        arrays_written=sink.arrays,
        objects_written=sink.objects,
        fused_arrays=sink.fused,
        raised_confidences=sink.raised,
        frames_drawn=sink.frames,
        recording_span=max(0.0, sink.last - sink.first),
        wall_time=time.perf_counter() - started,
        messages_to_read=total,
        recovery=reader.recovery,
        interrupted=interrupted,
        damage=damage,
        tf=tf,
    )


def _fuse(
    enhancer: ConfidenceEnhancer | None, topic_run: _TopicRun, array: MovingObjectArray
) -> MovingObjectArray | None:
    """The enhancer's version of ``array``; None with one topic, or when the array has objects but no map pose."""
    if enhancer is None:
        return None
    if len(array) and enhancer.frame not in array.frames:
        topic_run.tally.unfused += 1
        return None
    return enhancer.add(topic_run.topic.name, array)


@dataclass
class _Sink:
    """Where reported arrays go (JSON lines, PNG frames, a GIF), with their counts and the stamps seen."""

    out: TextIO | None
    frames_dir: Path | None
    drawer: FrameDrawer | None
    video: GifWriter | None
    arrays: int = 0
    objects: int = 0
    fused: int = 0
    raised: int = 0
    frames: int = 0
    first: float = math.inf
    last: float = -math.inf

    @classmethod
    @contextmanager
    def open(
        cls, out: TextIO | None, frames_dir: Path | None, video: Path | None, video_fps: float
    ) -> Iterator[_Sink]:
        """A sink for a run; creates ``frames_dir`` and ``video``, and ends the GIF on leaving."""
        drawer = writer = None
        if frames_dir is not None or video is not None:
            from detector.visual import FrameDrawer, GifWriter

            drawer = FrameDrawer()
            if frames_dir is not None:
                frames_dir.mkdir(parents=True, exist_ok=True)
            writer = GifWriter(video, fps=video_fps) if video is not None else None
        try:
            yield cls(out, frames_dir, drawer, writer)
        finally:
            if writer is not None:
                writer.close()
            if out is not None:
                out.flush()

    def saw(self, stamp: float) -> None:
        self.first, self.last = min(self.first, stamp), max(self.last, stamp)

    def report(self, topic_run: _TopicRun, array: MovingObjectArray, fused: MovingObjectArray | None) -> None:
        """Write one topic's array (and the enhancer's version of it) and draw its frame."""
        self.arrays += 1
        self.objects += len(array)
        topic = topic_run.topic.name
        if fused is not None:
            self.fused += 1
            self.raised += int((fused.confidence > array.confidence).sum())
        if self.out is not None:
            self.out.write(_json_line(topic, array))
            if fused is not None:
                self.out.write(_json_line(FUSED, fused))
        if self.drawer is not None and topic_run.bank is not None:
            self._draw(topic_run, fused if fused is not None else array)

    def _draw(self, topic_run: _TopicRun, array: MovingObjectArray) -> None:
        from detector.visual import save_png

        assert self.drawer is not None and topic_run.bank is not None
        bank, count = topic_run.bank, len(array)
        title = frame_title(topic_run.topic.name, array.stamp - self.first, count)
        image = self.drawer.render(bank.angles, bank.newest_ranges, array, title=title)
        if self.frames_dir is not None:
            save_png(image, self.frames_dir / f"{_slug(topic_run.topic.name)}_{topic_run.tally.messages:06d}.png")
        if self.video is not None:
            self.video.append(image)
        self.frames += 1


def _json_line(topic: str, array: MovingObjectArray) -> str:
    return json.dumps({"topic": topic, **array.to_dict()}, separators=(",", ":")) + "\n"


@dataclass
class _TopicRun:
    """One topic's bank, sensor poses and tally; the bank is built from the first message.

    ``poses``: where each message's sensor poses come from, or one fixed set of poses for every message.
    """

    topic: BagTopic
    config: BankConfig
    projection: Mapping[str, object]
    poses: SensorPoses | Mapping[str, Pose2D]
    bank: Bank | None = None
    tally: TopicTally = field(init=False)

    def __post_init__(self) -> None:
        self.tally = TopicTally(msgtype=self.topic.msgtype)

    def add(self, msg: SensorMessage) -> MovingObjectArray | None:
        """Feed one message; None when the bank rejected it (counted, first reason kept)."""
        self.tally.messages += 1
        try:
            if self.bank is None:
                self.bank = _make_bank(self.config, self.projection, msg)
                self.tally.frame_id = msg.frame_id
            poses = self.poses.at(msg, self.tally) if isinstance(self.poses, SensorPoses) else self.poses
            array = _feed(self.bank, msg, poses)
        except ValueError as err:
            self.tally.rejected += 1
            if not self.tally.first_rejection:
                self.tally.first_rejection = f"message {self.tally.messages} (t = {msg.stamp:.3f} s): {err}"
            return None
        self.tally.bank_size = self.bank.size
        if len(array):
            self.tally.arrays += 1
            self.tally.objects += len(array)
        return array

    def unreadable(self, bad: BadMessage) -> None:
        """Count a message whose bytes could not be decoded (skipped; the first reason kept)."""
        self.tally.unreadable += 1
        if not self.tally.first_unreadable:
            number = self.tally.messages + self.tally.unreadable
            self.tally.first_unreadable = f"message {number} (recorded at {bad.record_time:.3f} s): {bad.reason}"


BASE, ODOM, MAP = WORLD_AND_BASE_FRAMES


class SensorPoses:
    """One topic's sensor pose in ``base_link``, ``odom`` and ``map`` at each message's stamp.

    - ``base_link``: from the tf tree where it links ``base_link`` and the
      message's frame; else the ``mount`` (``--mount``), else the origin.
    - ``odom`` and ``map``: from the tree where it links them to the sensor's
      frame, or to ``base_link`` (then composed with the mount).
    - ``odom`` where the tree has none: the sensor's motion from scan matching
      (:class:`detector.scan_matching.ScanOdometry`, LaserScan only, starting
      at the first scan's base_link pose; where a match fails, the pose
      predicted from the last matched velocity, counted in the source line);
      without it (``scan_matching`` False, or a point cloud) the robot is
      taken as standing still.
    - ``map`` where the tree has none: the ``odom`` pose.

    Poses are interpolated at each stamp, never extrapolated: a stamp outside
    a tf edge's transforms, or in a gap longer than the tree's ``max_gap``,
    gets no pose in the frames past that edge (counted in the tally).

    A point cloud in a camera optical frame (z forward, x right, y down, as
    REP 103 names ``*_optical_frame``; ``optical`` None decides by that name)
    is turned by the bank to x forward: its tf poses are turned alike.
    ``tf_frames`` names the tree's frames where they differ (``{"base_link": "base_footprint"}``).
    """

    def __init__(
        self, tree: TransformTree | None, mount: Pose2D | None, scan_matching: bool = True,
        optical: bool | None = None, tf_frames: Mapping[str, str] | None = None,
    ) -> None:
        self.tree = tree
        self.mount = mount
        self.scan_matching = scan_matching
        self.optical = optical
        self.tf_frames = dict(tf_frames or {})
        self._plans: dict[str, list[tuple[str, PoseOf]]] = {}
        self._odometry: ScanOdometry | None = None
        self._odometry_origin: Pose2D | None = None

    def at(self, msg: SensorMessage, tally: TopicTally) -> dict[str, Pose2D]:
        """The sensor's poses for ``msg``; frames without one are left out and counted in ``tally.frames``."""
        plan = self._plans.get(msg.frame_id)
        if plan is None:
            plan = self._plans[msg.frame_id] = self._plan(msg, tally)
        poses: dict[str, Pose2D] = {}
        for frame, pose_of in plan:
            pose = pose_of(msg, poses)
            frame_tally = tally.frames[frame]
            if isinstance(pose, str):
                frame_tally.missing += 1
                frame_tally.first_missing = frame_tally.first_missing or f"t = {msg.stamp:.3f} s: {pose}"
            else:
                frame_tally.posed += 1
                poses[frame] = pose
        return poses

    # ------------------------------------------------------------ planning
    def _plan(self, msg: SensorMessage, tally: TopicTally) -> list[tuple[str, PoseOf]]:
        """How each frame's pose is found for messages of ``msg``'s frame; sources and notes go to ``tally``."""
        from detector.bag import ScanMessage

        sensor = msg.frame_id.lstrip("/")
        mount = self.mount or (0.0, 0.0, 0.0)
        given = "--mount" if self.mount is not None else "0,0,0 (no --mount)"
        plan: list[tuple[str, PoseOf]] = []

        def source(frame: str, text: str) -> None:
            tally.frames.setdefault(frame, FrameTally()).source = text

        optical = not isinstance(msg, ScanMessage) and (
            sensor.endswith("optical_frame") if self.optical is None else self.optical
        )
        base = self.tf_frames.get(BASE, BASE)
        if optical and self._linked(base, sensor):
            tally.notes.append(f"{sensor!r} is an optical frame: its tf poses turned to x forward (its z axis)")
        if self._linked(base, sensor):
            plan.append((BASE, self._tf(base, sensor, optical)))
            source(BASE, f"tf ({base} -> {sensor})")
            if self.mount is not None:
                tally.notes.append(f"--mount ignored: the tf tree has {base} -> {sensor}")
            base_from_tf = True
        else:
            plan.append((BASE, lambda _m, _p: mount))
            source(BASE, given)
            if self.tree is not None:
                tally.notes.append(
                    f"the tf tree does not link {base} and the sensor's frame {sensor!r} "
                    f"(frames: {', '.join(self.tree.frames)}): the mount is {given}"
                )
            base_from_tf = False
        for frame in (ODOM, MAP):
            name = self.tf_frames.get(frame, frame)
            if self._linked(name, sensor):
                plan.append((frame, self._tf(name, sensor, optical)))
                source(frame, f"tf ({name} -> {sensor})")
            elif not base_from_tf and self._linked(name, base):
                plan.append((frame, self._tf_with_mount(name, base, mount)))
                source(frame, f"tf ({name} -> {base}) with the mount {given}")
            elif frame == ODOM and self.scan_matching and isinstance(msg, ScanMessage):
                source(frame, f"scan matching of this topic's scans (no {name} in the tf tree)")
                plan.append((frame, self._matched(tally.frames[frame])))
            elif frame == ODOM:
                plan.append((frame, _same_as(BASE)))
                why = "scan matching off" if not self.scan_matching else "no scan matching of point clouds"
                source(frame, f"standing still: as {BASE} (no {name} in the tf tree; {why})")
            else:
                plan.append((frame, _same_as(ODOM)))
                source(frame, f"as {ODOM} (no {name} in the tf tree)")
        return plan

    def _linked(self, target: str, source: str) -> bool:
        """Whether the tree names both frames and links them."""
        tree = self.tree
        if tree is None:
            return False
        frames = tree.frames
        return target in frames and source in frames and tree.can_transform(target, source)

    # ------------------------------------------------------------ sources
    def _tf(self, target: str, sensor: str, optical: bool = False) -> PoseOf:
        """``sensor``'s pose in ``target`` (tf names) at each message's stamp."""
        from detector.transforms import TransformError, compose

        tree = self.tree
        assert tree is not None
        # an optical frame's x axis points right of the camera's forward z: a quarter turn left brings x forward
        turn: Pose2D = (0.0, 0.0, math.pi / 2)

        def pose_of(msg: SensorMessage, _poses: dict[str, Pose2D]) -> Pose2D | str:
            try:
                pose = tree.lookup(target, sensor, msg.stamp)
            except TransformError as err:
                return str(err)
            return compose(pose, turn) if optical else pose

        return pose_of

    def _tf_with_mount(self, target: str, base: str, mount: Pose2D) -> PoseOf:
        """The sensor's pose in ``target``: ``base``'s pose there (tf names) and the mount on it."""
        from detector.transforms import compose

        base_pose = self._tf(target, base)

        def pose_of(msg: SensorMessage, poses: dict[str, Pose2D]) -> Pose2D | str:
            pose = base_pose(msg, poses)
            return pose if isinstance(pose, str) else compose(pose, mount)

        return pose_of

    def _matched(self, frame: FrameTally) -> PoseOf:
        """The sensor's pose in odom from scan matching, starting at its first scan's base_link pose; poses
        predicted where a match failed are counted in ``frame``'s source."""
        from detector.bag import ScanMessage
        from detector.scan_matching import ScanOdometry
        from detector.segmentation import ScanGeometry
        from detector.transforms import compose

        matched = frame.source

        def pose_of(msg: SensorMessage, poses: dict[str, Pose2D]) -> Pose2D | str:
            assert isinstance(msg, ScanMessage)
            geometry = ScanGeometry(msg.angle_min, msg.angle_increment, msg.ranges.shape[0])
            if self._odometry is None:
                if BASE not in poses:
                    return f"no {BASE} pose to start scan matching from"
                self._odometry, self._odometry_origin = ScanOdometry(geometry), poses[BASE]
            elif geometry != self._odometry.geometry:
                return "its beam geometry differs from the first scan's: not scan matched"
            odometry = self._odometry
            estimate = odometry.update(msg.ranges, msg.stamp)
            assert estimate is not None  # a failed match gives the predicted pose
            if odometry.predicted:
                reasons = ", ".join(f"{n} {why}" for why, n in sorted(odometry.failure_reasons.items()))
                frame.source = (
                    f"{matched}, of which {odometry.predictions} predicted where the match failed ({reasons}): "
                    f"the last matched velocity, fading to standing still over {odometry.coast_time:g} s"
                )
            assert self._odometry_origin is not None
            return compose(self._odometry_origin, estimate)

        return pose_of


def _optical_setting(projection: Mapping[str, object]) -> bool | None:
    """Whether clouds are in an optical frame by ``--cloud-projection``'s ``optical``; None: by the frame's name."""
    optical = projection.get("optical")
    return optical if isinstance(optical, bool) else None


def _same_as(frame: str) -> PoseOf:
    def pose_of(_msg: SensorMessage, poses: dict[str, Pose2D]) -> Pose2D | str:
        return poses[frame] if frame in poses else f"as {frame}, which has none"

    return pose_of


def _make_bank(config: BankConfig, projection: Mapping[str, object], msg: SensorMessage) -> Bank:
    """A bank for the topic of ``msg``, shaped by its first message."""
    from detector import Bank
    from detector.bag import ScanMessage

    # The bank's own frame must differ from the frames it reports in.
    if msg.frame_id and msg.frame_id not in WORLD_AND_BASE_FRAMES:
        frame = msg.frame_id
    else:
        frame = f"{_slug(msg.topic)}_sensor"
    if isinstance(msg, ScanMessage):
        return Bank(
            config, angle_min=msg.angle_min, angle_increment=msg.angle_increment,
            n_points=msg.ranges.shape[0], range_min=msg.range_min, range_max=msg.range_max,
            time_increment=msg.time_increment, sensor_frame=frame, name=msg.topic,
        )
    from detector.pointcloud import CloudProjection

    fields = {"optical": msg.frame_id.endswith("optical_frame")} | dict(projection)
    return Bank.for_cloud(config, CloudProjection.from_dict(fields), sensor_frame=frame, name=msg.topic)


def _feed(bank: Bank, msg: SensorMessage, poses: Mapping[str, Pose2D]) -> MovingObjectArray:
    from detector.bag import ScanMessage

    if isinstance(msg, ScanMessage):
        return bank.add_laserscan(msg, poses)  # refuses a scan whose beam geometry changed
    return bank.add_cloud(msg.stamp, msg.points, poses=poses)


def _poses(mount: Pose2D | None) -> dict[str, Pose2D]:
    """The sensor's pose in each frame: its mount on a robot standing still at the origin."""
    pose = mount or (0.0, 0.0, 0.0)
    return {"base_link": pose, "odom": pose, "map": pose}


@contextmanager
def _progress_bar(total: int, show: bool) -> Iterator[Callable[[], None]]:
    """A function counting one message on a progress bar on standard error (when ``show`` and tqdm is there)."""
    bar = None
    if show:
        try:
            from tqdm import tqdm
        except ImportError:
            pass
        else:
            bar = tqdm(total=total, unit="msg", file=sys.stderr, mininterval=0.25, leave=False)
    if bar is None:
        yield lambda: None
        return
    try:
        yield lambda: bar.update()
    finally:
        bar.close()


@contextmanager
def _open_output(target: str | None) -> Iterator[TextIO | None]:
    """``--out``: nothing (None), standard output (``-``) or a file opened for writing."""
    if target is None or target == "-":
        yield sys.stdout if target == "-" else None
        return
    with open(target, "w", encoding="utf-8") as stream:
        yield stream


def _rate(count: int, span: float) -> str:
    return f"{count / span:.2f} Hz" if span > 0 else "- Hz"


def frame_title(topic: str, seconds: float, count: int) -> str:
    """A frame's title: the topic, the time since the recording's first message and the objects."""
    return f"{topic}  t = {seconds:.2f} s  ({count} object{'' if count == 1 else 's'})"


def speed_text(speedup: float, span: float) -> str:
    """How the run's pace compares with the recording's, with two significant digits below 10x."""
    if span <= 0 or not math.isfinite(speedup):
        return "no speed (the recording spans no time)"
    figure = f"{speedup:.0f}" if speedup >= 9.95 else f"{speedup:.2g}"
    return f"{figure}x faster than real time" if speedup >= 1 else f"{figure}x real time (slower than the recording)"


def _slug(topic: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", topic.strip("/")) or "topic"
