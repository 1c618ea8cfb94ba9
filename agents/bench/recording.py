"""``mof bench recording``: score the detector on a recording against annotated people positions.

Rules (also written into ``summary.json``):

- Alignment: scans and annotations are put in order by their record times; every
  truth message labels the last scan recorded before it (the annotations of
  ``angusleigh/leg_tracker_benchmarks`` are published ~0.05 s after the scan they
  label, one per annotated person). Truth recorded before the first scan is
  dropped; an id given twice for one scan keeps its latest position.
- Scored scans: those with at least one truth position. Scans nobody annotated are
  not scored (their detections are counted apart), since nothing says who was there.
- Frame: everything in the scan's (laser) frame. Truth messages without a header
  (``leg_tracker/Person``) are taken to be in it; truth whose header names another
  frame is refused, as the recording is not read for tf.
- Detections: the bank's reported arrays, the sensor posed as ``mof detect``
  poses it (the recording's tf; where it has no odom, scan matching, or the robot
  standing still with ``--no-scan-matching``), positions and velocities in the
  sensor frame. Hypothesis ids are the detector's track ids where it reports
  them, else a fresh id per detection per scan, so that identity switches count
  every frame-to-frame change.
- CLEAR MOT by ``motmetrics``: Euclidean distances, pairs farther than the gate
  never match. False reports per scan are unmatched detections per scored scan: an
  upper bound, since not everyone in view may be annotated.
- Velocity error: a detection's velocity is an average over its bank's span
  [t - dt, t] (~0.5 s), so the truth's is taken at the span's middle: the slope of
  a linear fit of the matched id's positions over the span widened by 0.25 s on
  each side, which smooths the jitter of hand-placed annotations (each position
  at the record time of the scan it labels; at least 3 positions covering at
  least half the window, else none). Both are relative to the sensor, in its
  frame (the recording has no odometry).
"""

from __future__ import annotations

import argparse
import importlib
import os
import shlex
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Iterable

import numpy as np

from detector.validation import check_number

if TYPE_CHECKING:
    from detector import BankConfig, MovingObjectArray
    from detector.bag import BagTopic

DEFAULT_TRUTH_TOPIC = "/ground_truth_people_tracks"
DEFAULT_GATE = 0.5
DEFAULT_OUT = Path("mof_bench_out") / "recording"
VELOCITY_SMOOTHING = 0.25
"""How far the truth's fit reaches beyond each end of a detection's span (s)."""
VELOCITY_MIN_SAMPLES = 3
"""Fewest truth positions a velocity is fitted to."""
VELOCITY_MIN_COVER = 0.5
"""Least share of the fit's window its truth positions must cover."""
TARGETS: dict[str, tuple[str, float]] = {
    "recall": (">=", 0.90),
    "false_reports_per_scan": ("<=", 0.20),
    "velocity_error_median": ("<=", 0.20),
    "mota": (">=", 0.70),
}
"""The detector's targets on annotated recordings (recall and false reports at a 0.5 m gate)."""
RULES: dict[str, str] = {
    "alignment": "each truth message labels the last scan recorded before it (record times)",
    "scored_scans": "scans with at least one truth position; unannotated scans are not scored",
    "frame": "scan (laser) frame; truth without a header is taken to be in it",
    "detections": "bank's reported arrays, the sensor posed as mof detect poses it, sensor frame",
    "matching": "motmetrics MOTAccumulator, Euclidean distance, no match beyond the gate",
    "false_reports": "unmatched detections per scored scan: an upper bound where not everyone is annotated",
    "truth_velocity": (
        "slope of a linear fit of the matched truth id's positions over the detection's span [t - dt, t] "
        f"widened by {VELOCITY_SMOOTHING} s each side, centred on the span's middle (positions at their "
        f"scans' record times; >= {VELOCITY_MIN_SAMPLES} positions covering >= {VELOCITY_MIN_COVER:.0%} "
        "of the window)"
    ),
}


# ------------------------------------------------------------------ command line
def register(bench_subparsers: argparse._SubParsersAction) -> None:
    """Add ``recording`` to the ``mof bench`` sub-commands."""
    parser = bench_subparsers.add_parser(
        "recording",
        help="score the detector on an annotated recording: CLEAR MOT, recall, false reports, velocity error",
        description=(
            "Run the detector on the LaserScan topic of RECORDING and score it against the annotated "
            "people positions of the truth topic (leg_tracker/Person messages, laser frame): CLEAR MOT "
            "(MOTA, MOTP, identity switches) by motmetrics, recall and precision at --gate, false reports "
            "per scan and velocity error against a smoothed truth. Writes summary.json, summary.md, "
            "matches.csv and tracks.png into --out."
        ),
    )
    parser.add_argument("recording", type=Path, metavar="RECORDING", help="a ROS 1 .bag, ROS 2 bag directory or .mcap")
    parser.add_argument("--scan-topic", metavar="T", help="the LaserScan topic (default: the recording's only one)")
    parser.add_argument(
        "--truth-topic", default=DEFAULT_TRUTH_TOPIC, metavar="T",
        help=f"annotated people positions (default {DEFAULT_TRUTH_TOPIC})",
    )
    parser.add_argument(
        "--config", default="default", metavar="default|paper|FILE.json",
        help="bank settings: the project's lidar preset, the paper's Table 1, or a JSON object of BankConfig fields",
    )
    parser.add_argument(
        "--gate", type=float, default=DEFAULT_GATE, metavar="M",
        help=f"largest distance between a detection and the truth it matches (m, default {DEFAULT_GATE})",
    )
    parser.add_argument(
        "--no-scan-matching", dest="scan_matching", action="store_false",
        help="where the recording's tf has no odom, take the robot as standing still instead of matching "
             "its scans (as mof detect --no-scan-matching)",
    )
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, metavar="DIR", help=f"output directory (default {DEFAULT_OUT})")
    parser.add_argument("--no-plot", dest="plot", action="store_false", help="skip tracks.png")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Handle ``mof bench recording``: score, write the outputs, print the table."""
    from agents.bench.recording_report import summary_markdown, write_outputs
    from agents.cli import fail

    # On a recording, numba's start-up costs more than its kernels save (as in ``mof detect``).
    os.environ.setdefault("MOF_NO_NUMBA", "1")
    try:
        _require("motmetrics", "scoring CLEAR MOT needs motmetrics: pip install moving-objects-flow[bench]")
        if args.plot:
            _require("matplotlib", "tracks.png needs matplotlib: pip install matplotlib, or pass --no-plot")
        result = bench_recording(
            args.recording, scan_topic=args.scan_topic, truth_topic=args.truth_topic,
            config=args.config, gate=args.gate, scan_matching=args.scan_matching,
        )
    except (ValueError, TypeError, OSError, ImportError) as err:
        return fail("bench recording", err)
    result.command = command_line(args)
    try:
        written = write_outputs(args.out, result, plot=args.plot)
    except OSError as err:
        return fail("bench recording", f"cannot write the results to {str(args.out)!r}: {err}")
    print(summary_markdown(result), end="")
    print("written: " + ", ".join(str(p) for p in written))
    return 0


def _require(module: str, hint: str) -> None:
    try:
        importlib.import_module(module)
    except ImportError:
        raise ImportError(hint) from None


def command_line(args: argparse.Namespace) -> str:
    """The command behind these results, the recording named by its file name."""
    parts = ["mof", "bench", "recording", args.recording.name]
    parts += ["--scan-topic", args.scan_topic] if args.scan_topic else []
    parts += ["--truth-topic", args.truth_topic, "--config", args.config, "--gate", f"{args.gate:g}"]
    parts += ["--out", str(args.out)] + ([] if args.plot else ["--no-plot"])
    return " ".join(shlex.quote(p) for p in parts)


# ------------------------------------------------------------------ data
@dataclass(frozen=True)
class Truth:
    """Annotated positions of a recording, one row per (scan, person), laser frame.

    ``scan_times`` are the record times of every scan (s, from the first scan);
    rows give the scan each position labels, the person's id and its position (m).
    """

    scan_times: np.ndarray
    scan_index: np.ndarray
    ids: np.ndarray
    positions: np.ndarray
    frame: str
    """The scans' frame, which the truth is in."""
    frame_from_header: bool
    """Whether the truth's messages name that frame (else it is assumed)."""
    messages: int
    dropped_before_first_scan: int
    duplicates_replaced: int

    @property
    def times(self) -> np.ndarray:
        """Time of each row: the record time of the scan it labels (s)."""
        return self.scan_times[self.scan_index]

    @property
    def duration(self) -> float:
        """Time from the first to the last scan (s)."""
        return float(self.scan_times[-1] - self.scan_times[0]) if len(self.scan_times) else 0.0


@dataclass(frozen=True)
class Detections:
    """Reported objects of every scan, sensor frame: one row per object."""

    scan_index: np.ndarray
    ids: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    spans: np.ndarray
    """Time the velocity of each was measured over (s): its array's ``dt``."""
    track_ids: bool
    """Whether ``ids`` are the detector's own track ids (else fresh per scan)."""
    pose_lines: list[str]
    """Per frame, where the sensor's poses came from and how many scans had one (as ``mof detect`` says)."""
    rejected_scans: int
    first_rejection: str
    bank_size: int | None
    seconds: float


@dataclass(frozen=True)
class Metrics:
    """Scores over the scored scans (distances in m, velocities in m/s)."""

    scored_scans: int
    truth_objects: int
    detections: int
    matches: int
    misses: int
    false_reports: int
    switches: int
    mota: float
    moda: float
    """MOTA without identity switches (CLEAR MOD)."""
    motp: float
    recall: float
    precision: float
    false_reports_per_scan: float
    velocity_pairs: int
    velocity_error_median: float | None
    velocity_error_p90: float | None


@dataclass(frozen=True)
class PerScan:
    """Counts per scored scan, the rows of ``matches.csv``."""

    scan: np.ndarray
    time: np.ndarray
    truth: np.ndarray
    detections: np.ndarray
    matches: np.ndarray
    misses: np.ndarray
    false_reports: np.ndarray
    switches: np.ndarray
    mean_distance: np.ndarray


@dataclass
class RecordingResult:
    """Everything a run produced: inputs described, metrics, per-scan counts, matched pairs."""

    recording: str
    scan_topic: str
    truth_topic: str
    config: str
    gate: float
    truth: Truth
    detections: Detections
    metrics: Metrics
    per_scan: PerScan
    matched_truth: np.ndarray
    """Truth row of every matched pair."""
    matched_detection: np.ndarray
    """Detection row of every matched pair."""
    wall_time: float
    command: str = ""
    notes: list[str] = field(default_factory=list)


# ------------------------------------------------------------------ the run
def bench_recording(
    recording: Path, *, scan_topic: str | None = None, truth_topic: str = DEFAULT_TRUTH_TOPIC,
    config: str = "default", gate: float = DEFAULT_GATE, scan_matching: bool = True,
) -> RecordingResult:
    """Read the truth, run the detector and score it; raises ValueError on bad input (nothing written).

    The sensor's poses come as in ``mof detect``: from the recording's tf, and where it has no odom from
    matching the scans (``scan_matching``; else the robot is taken as standing still).
    """
    from agents.cli.detect import load_configs
    from detector.bag import LASERSCAN, BagReader

    started = time.perf_counter()
    check_number("--gate", gate, 0.0, 100.0, low_open=True)
    bank_config = load_configs(config)[LASERSCAN]
    with BagReader(recording) as reader:
        scans = scan_topic_of(reader.topics, scan_topic, recording)
        truth = read_truth(reader.path, scans.name, truth_topic)
        detections = run_detector(reader, scans, bank_config, scan_matching)
    if len(detections.scan_index) and detections.scan_index.max() >= len(truth.scan_times):
        raise ValueError(f"{scans.name}: the detector saw more scans than the recording lists")
    metrics, per_scan, pairs = score(truth, detections, gate)
    result = RecordingResult(
        recording=Path(recording).name, scan_topic=scans.name, truth_topic=truth_topic, config=config,
        gate=gate, truth=truth, detections=detections, metrics=metrics, per_scan=per_scan,
        matched_truth=pairs[0], matched_detection=pairs[1], wall_time=time.perf_counter() - started,
    )
    result.notes = notes(result)
    return result


def scan_topic_of(topics: list[BagTopic], name: str | None, recording: Path) -> BagTopic:
    """The LaserScan topic to score: ``name``, or the recording's only one."""
    from detector.bag import LASERSCAN

    scans = [t for t in topics if t.msgtype == LASERSCAN]
    if not scans:
        there = ", ".join(f"{t.name} ({t.msgtype})" for t in topics) or "none"
        raise ValueError(f"{Path(recording).name} has no LaserScan topic to score; its topics: {there}")
    listed = ", ".join(f"{t.name} ({t.count} msgs)" for t in scans)
    if name is None:
        if len(scans) != 1:
            raise ValueError(
                f"{Path(recording).name} has {len(scans)} LaserScan topics ({listed}); choose one with --scan-topic"
            )
        return scans[0]
    for topic in scans:
        if topic.name == name:
            return topic
    raise ValueError(f"--scan-topic {name!r} is not a LaserScan topic of {Path(recording).name}; LaserScan topics there: {listed}")


def read_truth(path: Path, scan_topic: str, truth_topic: str) -> Truth:
    """The annotated positions of ``truth_topic``, each labelling the last scan recorded before it."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    from detector.bag import _read_errors, _translated_errors

    store = None if path.suffix == ".bag" else get_typestore(Stores.LATEST)
    with _translated_errors(path, _read_errors()), AnyReader([path], default_typestore=store) as reader:
        truth_connections = [c for c in reader.connections if c.topic == truth_topic]
        if not truth_connections:
            there = ", ".join(sorted(f"{n} ({t.msgtype})" for n, t in reader.topics.items())) or "none"
            raise ValueError(
                f"{path.name} has no truth topic {truth_topic!r}, so there is nothing to score against and "
                f"nothing was written; its topics: {there}. Name the annotations with --truth-topic, or run "
                f"`mof detect` to see the detections alone"
            )
        scan_connections = [c for c in reader.connections if c.topic == scan_topic]
        if truth_topic == scan_topic:
            raise ValueError(
                f"--truth-topic {truth_topic!r} is the scan topic ({scan_connections[0].msgtype}); the truth is "
                f"a topic of leg_tracker/msg/Person messages"
            )
        scan_ns: list[int] = []
        rows: list[tuple[int, int, float, float]] = []
        scan_frame = ""
        truth_frames: set[str] = set()
        messages = 0
        for connection, record_ns, raw in reader.messages(connections=scan_connections + truth_connections):
            if connection.topic == scan_topic:
                if not scan_ns:
                    scan_frame = reader.deserialize(raw, connection.msgtype).header.frame_id
                scan_ns.append(record_ns)
                continue
            msg = reader.deserialize(raw, connection.msgtype)
            messages += 1
            frame, people = _people(msg, truth_topic, connection.msgtype)
            if frame:
                truth_frames.add(frame)
            rows += [(len(scan_ns) - 1, pid, x, y) for pid, x, y in people]
    _check_frames(truth_topic, truth_frames, scan_topic, scan_frame)
    truth = _truth_table(np.array(scan_ns, dtype=np.int64), rows, scan_frame, bool(truth_frames), messages)
    if not len(truth.ids):
        raise ValueError(
            f"truth topic {truth_topic!r} has {messages} messages but no position labels a scan of {scan_topic} "
            f"(none recorded after its first scan), so nothing was scored or written"
        )
    return truth


def _people(msg: Any, topic: str, msgtype: str) -> tuple[str, list[tuple[int, float, float]]]:
    """(frame or '', [(id, x, y)]) of a ``leg_tracker/Person`` or a message with a header and ``people``."""
    items = getattr(msg, "people", None)
    if items is None:
        items = [msg]
    try:
        people = [(int(p.id), float(p.pose.position.x), float(p.pose.position.y)) for p in items]
    except AttributeError:
        raise ValueError(
            f"truth topic {topic!r} has type {msgtype}; expected leg_tracker/msg/Person (pose.position, id) "
            f"or a message with a list 'people' of them"
        ) from None
    header = getattr(msg, "header", None)
    return (header.frame_id if header is not None else ""), people


def _check_frames(truth_topic: str, truth_frames: set[str], scan_topic: str, scan_frame: str) -> None:
    other = sorted(truth_frames - {scan_frame})
    if other:
        raise ValueError(
            f"truth topic {truth_topic!r} is in frame(s) {other}, the scans of {scan_topic} in {scan_frame!r}; "
            f"scoring needs the truth in the scan frame (tf is not read), so nothing was scored or written"
        )


def _truth_table(
    scan_ns: np.ndarray, rows: list[tuple[int, int, float, float]], frame: str, from_header: bool, messages: int,
) -> Truth:
    """The rows as columns, times from the first scan; rows before the first scan and repeated ids dropped."""
    scan = np.array([r[0] for r in rows], dtype=np.int64)
    ids = np.array([r[1] for r in rows], dtype=np.int64)
    positions = np.array([r[2:4] for r in rows], dtype=np.float64).reshape(-1, 2)
    keep = _latest_per_scan_and_id(scan, ids) & (scan >= 0)
    origin = int(scan_ns[0]) if len(scan_ns) else 0
    return Truth(
        scan_times=(scan_ns - origin) * 1e-9,
        scan_index=scan[keep],
        ids=ids[keep],
        positions=positions[keep],
        frame=frame,
        frame_from_header=from_header,
        messages=messages,
        dropped_before_first_scan=int(np.count_nonzero(scan < 0)),
        duplicates_replaced=int(np.count_nonzero(scan >= 0) - np.count_nonzero(keep)),
    )


def _latest_per_scan_and_id(scan: np.ndarray, ids: np.ndarray) -> np.ndarray:
    """Mask of the last row of each (scan, id) pair."""
    keep = np.zeros(len(scan), dtype=bool)
    if len(scan):
        pairs = np.stack((scan, ids), axis=1)[::-1]
        _, first_reversed = np.unique(pairs, axis=0, return_index=True)
        keep[len(scan) - 1 - first_reversed] = True
    return keep


def run_detector(reader: Any, scans: BagTopic, config: BankConfig, scan_matching: bool = True) -> Detections:
    """The detector's objects on every scan of ``scans``, sensor frame, with hypothesis ids, the sensor
    posed as ``mof detect`` poses it."""
    from agents.cli.detect import DEFAULT_CLOUD_PROJECTION, SensorPoses, _TopicRun
    from detector.bag_tf import read_tf

    started = time.perf_counter()
    tf = read_tf(reader)
    poses = SensorPoses(tf.tree if tf.transforms else None, None, scan_matching)
    topic_run = _TopicRun(scans, config, DEFAULT_CLOUD_PROJECTION, poses)
    scan_rows: list[np.ndarray] = []
    ids: list[np.ndarray] = []
    positions: list[np.ndarray] = []
    velocities: list[np.ndarray] = []
    spans: list[np.ndarray] = []
    fresh = 0
    track_ids = False
    for k, msg in enumerate(reader.messages([scans.name])):
        array = topic_run.add(msg)
        if array is None or not len(array):
            continue
        own = _track_ids(array)
        if own is None:
            own, fresh = np.arange(fresh, fresh + len(array)), fresh + len(array)
        else:
            track_ids = True
        scan_rows.append(np.full(len(array), k, dtype=np.int64))
        ids.append(np.asarray(own, dtype=np.int64))
        positions.append(np.asarray(array.positions, dtype=np.float64))
        velocities.append(np.asarray(array.velocities, dtype=np.float64))
        spans.append(np.full(len(array), array.dt))
    tally = topic_run.tally
    return Detections(
        scan_index=_stacked(scan_rows, (0,), np.int64),
        ids=_stacked(ids, (0,), np.int64),
        positions=_stacked(positions, (0, 2), np.float64),
        velocities=_stacked(velocities, (0, 2), np.float64),
        spans=_stacked(spans, (0,), np.float64),
        track_ids=track_ids,
        pose_lines=[tally.frames[frame].line(frame).strip() for frame in tally.frames],
        rejected_scans=tally.rejected,
        first_rejection=tally.first_rejection,
        bank_size=tally.bank_size,
        seconds=time.perf_counter() - started,
    )


def _track_ids(array: MovingObjectArray) -> np.ndarray | None:
    """The detector's track ids of an array's objects, when it reports them."""
    ids = array.track_ids
    return None if ids is None else np.asarray(ids, dtype=np.int64)


def _stacked(parts: list[np.ndarray], empty: tuple[int, ...], dtype: type) -> np.ndarray:
    return np.concatenate(parts).astype(dtype, copy=False) if parts else np.zeros(empty, dtype=dtype)


# ------------------------------------------------------------------ scoring
def score(truth: Truth, detections: Detections, gate: float) -> tuple[Metrics, PerScan, tuple[np.ndarray, np.ndarray]]:
    """CLEAR MOT and the other metrics over the annotated scans; also the (truth row, detection row) of each match."""
    import motmetrics as mm

    scored = np.unique(truth.scan_index)
    t_lo, t_hi = _bounds(truth.scan_index, scored)
    d_lo, d_hi = _bounds(detections.scan_index, scored)
    accumulator = mm.MOTAccumulator(auto_id=False)
    for k, a, b, c, d in zip(scored.tolist(), t_lo, t_hi, d_lo, d_hi):
        accumulator.update(
            truth.ids[a:b], detections.ids[c:d],
            gated_distances(truth.positions[a:b], detections.positions[c:d], gate), frameid=k,
        )
    names = ["num_objects", "num_predictions", "num_matches", "num_switches", "num_misses",
             "num_false_positives", "mota", "motp", "recall", "precision"]
    summary = mm.metrics.create().compute(accumulator, metrics=names, name="recording").iloc[0]
    events = accumulator.mot_events.reset_index()
    matched = events[events["Type"].isin(["MATCH", "SWITCH"])]
    truth_rows = _rows_of(truth.scan_index, truth.ids, matched["FrameId"], matched["OId"])
    detection_rows = _rows_of(detections.scan_index, detections.ids, matched["FrameId"], matched["HId"])
    errors = velocity_errors(truth, detections, truth_rows, detection_rows)
    objects, matches = int(summary["num_objects"]), int(summary["num_matches"] + summary["num_switches"])
    misses, false_reports = int(summary["num_misses"]), int(summary["num_false_positives"])
    metrics = Metrics(
        scored_scans=len(scored),
        truth_objects=objects,
        detections=int(summary["num_predictions"]),
        matches=matches,
        misses=misses,
        false_reports=false_reports,
        switches=int(summary["num_switches"]),
        mota=float(summary["mota"]),
        moda=1.0 - (misses + false_reports) / objects,
        motp=float(summary["motp"]),
        recall=float(summary["recall"]),
        precision=float(summary["precision"]),
        false_reports_per_scan=false_reports / len(scored),
        velocity_pairs=len(errors),
        velocity_error_median=float(np.median(errors)) if len(errors) else None,
        velocity_error_p90=float(np.percentile(errors, 90)) if len(errors) else None,
    )
    return metrics, _per_scan(truth, scored, events), (truth_rows, detection_rows)


def gated_distances(truth: np.ndarray, detected: np.ndarray, gate: float) -> np.ndarray:
    """Euclidean distances (truth x detections, m); NaN, never matched, beyond ``gate``."""
    distances = np.linalg.norm(truth[:, None, :] - detected[None, :, :], axis=2)
    distances[distances > gate] = np.nan
    return distances


def _bounds(sorted_scans: np.ndarray, scans: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return np.searchsorted(sorted_scans, scans, "left"), np.searchsorted(sorted_scans, scans, "right")


def _rows_of(scan_index: np.ndarray, ids: np.ndarray, scans: Iterable[Any], wanted: Iterable[Any]) -> np.ndarray:
    """Row of each (scan, id) pair of ``scans`` and ``wanted`` among the table's (scan_index, ids)."""
    row = {(int(k), int(i)): n for n, (k, i) in enumerate(zip(scan_index.tolist(), ids.tolist()))}
    return np.array([row[int(k), int(i)] for k, i in zip(scans, wanted)], dtype=np.int64)


def _per_scan(truth: Truth, scored: np.ndarray, events: Any) -> PerScan:
    counts = events.groupby(["FrameId", "Type"], observed=False).size().unstack(fill_value=0).reindex(scored, fill_value=0)

    def count(kind: str) -> np.ndarray:
        return counts[kind].to_numpy(dtype=np.int64) if kind in counts else np.zeros(len(scored), dtype=np.int64)

    matched = events[events["Type"].isin(["MATCH", "SWITCH"])]
    distance = matched.groupby("FrameId")["D"].mean().reindex(scored).to_numpy(dtype=np.float64)
    matches = count("MATCH") + count("SWITCH")
    misses, false_reports = count("MISS"), count("FP")
    return PerScan(
        scan=scored, time=truth.scan_times[scored], truth=matches + misses, detections=matches + false_reports,
        matches=matches, misses=misses, false_reports=false_reports, switches=count("SWITCH"),
        mean_distance=distance,
    )


def velocity_errors(truth: Truth, detections: Detections, truth_rows: np.ndarray, detection_rows: np.ndarray) -> np.ndarray:
    """|detected - truth velocity| (m/s) of the matched pairs whose truth velocity is known."""
    truth_velocity = np.full((len(truth_rows), 2), np.nan)
    ends = truth.times[truth_rows] + VELOCITY_SMOOTHING
    begins = truth.times[truth_rows] - detections.spans[detection_rows] - VELOCITY_SMOOTHING
    for person in np.unique(truth.ids[truth_rows]):
        pairs = np.flatnonzero(truth.ids[truth_rows] == person)
        rows = np.flatnonzero(truth.ids == person)
        truth_velocity[pairs] = fitted_slopes(truth.times[rows], truth.positions[rows], begins[pairs], ends[pairs])
    errors = np.linalg.norm(detections.velocities[detection_rows] - truth_velocity, axis=1)
    return errors[np.isfinite(errors)]


def fitted_slopes(times: np.ndarray, values: np.ndarray, begins: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """Least-squares slope of ``values`` (N, 2) over ``times`` (sorted, s) in each window [begin, end].

    NaN where a window holds fewer than :data:`VELOCITY_MIN_SAMPLES` values or they
    cover less than :data:`VELOCITY_MIN_COVER` of it.
    """
    lo = np.searchsorted(times, begins, "left")
    hi = np.searchsorted(times, ends, "right")
    slopes = np.full((len(begins), 2), np.nan)
    if not len(begins) or not len(times):
        return slopes
    width = max(int((hi - lo).max()), 1)
    index = lo[:, None] + np.arange(width)[None, :]
    weight = (index < hi[:, None]).astype(np.float64)
    index = np.minimum(index, len(times) - 1)
    count = np.maximum(weight.sum(axis=1), 1.0)
    t = times[index]
    dt = t - (weight * t).sum(axis=1, keepdims=True) / count[:, None]
    v = values[index]
    dv = v - (weight[..., None] * v).sum(axis=1, keepdims=True) / count[:, None, None]
    spread = (weight * dt * dt).sum(axis=1)
    last = len(times) - 1
    cover = times[np.clip(hi - 1, 0, last)] - times[np.clip(lo, 0, last)]
    good = ((hi - lo) >= VELOCITY_MIN_SAMPLES) & (cover >= VELOCITY_MIN_COVER * (ends - begins)) & (spread > 0)
    slopes[good] = (weight[good, :, None] * dt[good, :, None] * dv[good]).sum(axis=1) / spread[good, None]
    return slopes


def notes(result: RecordingResult) -> list[str]:
    """What a reader of the table must know about how these numbers were made."""
    truth, detections = result.truth, result.detections
    out = []
    if detections.track_ids:
        out.append("hypothesis ids: the detector's track ids")
    else:
        out.append(
            "hypothesis ids: the detector reports no track ids, so each detection gets a fresh id per scan "
            "and every matched scan after a person's first counts an identity switch (MOTA with them; "
            "MODA without)"
        )
    out += [f"sensor pose in {line}" for line in detections.pose_lines]
    unscored = len(truth.scan_times) - result.metrics.scored_scans
    if unscored:
        scored = np.isin(detections.scan_index, result.per_scan.scan)
        out.append(
            f"{unscored} of {len(truth.scan_times)} scans have no truth and are not scored "
            f"({int(np.count_nonzero(~scored))} detections on them)"
        )
    if not truth.frame_from_header:
        out.append(f"truth messages carry no header: taken to be in the scan frame {truth.frame!r}")
    if truth.dropped_before_first_scan:
        out.append(f"{truth.dropped_before_first_scan} truth positions recorded before the first scan were dropped")
    if truth.duplicates_replaced:
        out.append(f"{truth.duplicates_replaced} truth positions repeated an id for one scan; the latest was kept")
    if detections.rejected_scans:
        out.append(f"{detections.rejected_scans} scans rejected by the bank; first: {detections.first_rejection}")
    return out


def meets(metrics: Metrics, name: str) -> bool | None:
    """Whether ``metrics`` meets the target of ``name`` (None when the metric is unknown)."""
    value = getattr(metrics, name)
    if value is None or not np.isfinite(value):
        return None
    op, bound = TARGETS[name]
    return bool(value >= bound if op == ">=" else value <= bound)


__all__ = [
    "DEFAULT_GATE", "DEFAULT_OUT", "DEFAULT_TRUTH_TOPIC", "Detections", "Metrics", "PerScan", "RULES",
    "RecordingResult", "TARGETS", "Truth", "bench_recording", "command_line", "gated_distances", "meets",
    "read_truth", "register", "run", "run_detector", "scan_topic_of", "score", "fitted_slopes",
    "velocity_errors",
]
