"""Resident memory and speed of ``mof detect`` on the 126 s real recording, without and with tf.

Each run is a fresh process of the ``mof`` command (peak resident set from the
kernel's accounting of that child, via ``os.wait4``). Printed against real time
(the recording's length) and against two baselines measured in the same run:
the interpreter importing numpy and rosbags (the floor of any Python reader),
and reading and decoding every scan without detecting anything.

The recording has no tf, so ``mof detect`` estimates the robot's motion by
scan matching there; the rows "--no-scan-matching" take the robot as
standing still instead, as the command did before it read tf. The rows "with tf" run on a copy of its scans written to
a temporary ROS 1 bag with a tf tree as a robot's (a static laser mount,
``odom -> base_link`` at 50 Hz with the robot standing still as the scans
show it, ``map -> odom`` at 5 Hz), as the tests write it; with the default
presets and with the paper's (Algorithm 1 alone), to tell tf's cost from the
detector's.

    python benchmarks/bench_detect_bag.py [--runs 5] [--bag PATH]
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from tests.detector.test_bag_tf import TfScene, write_tf_recording  # noqa: E402

RECORDING = (
    Path(__file__).resolve().parents[1].parent
    / "shared" / "data" / "real_scans" / "leg_tracker_demo_stationary_simple_environment.bag"
)
TARGET_RSS_MB = 80.0
TARGET_SPEEDUP = 200.0
TARGET_SPEEDUP_TF = 100.0
IMPORT_FLOOR = "import numpy, rosbags.highlevel"
READ_ONLY = (
    "import sys\n"
    "from detector.bag import read_messages\n"
    "count = sum(1 for _ in read_messages(sys.argv[1]))\n"
    "print(f'{count} messages')\n"
)


@dataclass(frozen=True)
class Run:
    """One child process: wall time (s), peak resident set (MB) and what it printed."""

    wall: float
    rss_mb: float
    output: str


def run_child(command: list[str]) -> Run:
    """Run ``command`` to completion; its peak RSS comes from the kernel's rusage of that child."""
    with tempfile.TemporaryFile(mode="w+") as out:
        started = time.perf_counter()
        proc = subprocess.Popen(command, stdout=out, stderr=subprocess.DEVNULL)
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - started
        proc.returncode = os.waitstatus_to_exitcode(status)  # already reaped: keep Popen from waiting
        out.seek(0)
        text = out.read()
    if proc.returncode != 0:
        raise SystemExit(f"{command[:3]} ... failed with status {proc.returncode}:\n{text}")
    return Run(wall=wall, rss_mb=usage.ru_maxrss / 1024.0, output=text)


def mof_command() -> list[str]:
    """The installed ``mof`` console command, or the same entry through the interpreter."""
    beside = Path(sys.executable).with_name("mof")
    if beside.exists():
        return [str(beside)]
    found = shutil.which("mof")
    return [found] if found else [sys.executable, "-m", "agents.cli"]


def summary_value(pattern: str, text: str) -> float:
    match = re.search(pattern, text, re.MULTILINE)
    if match is None:
        raise SystemExit(f"no {pattern!r} in the summary:\n{text}")
    return float(match[1])


def median(values: list[float]) -> float:
    return statistics.median(values)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5, help="runs per measurement (median reported)")
    parser.add_argument("--bag", type=Path, default=RECORDING, help="recording to run on")
    args = parser.parse_args()
    if not args.bag.exists():
        raise SystemExit(f"recording {args.bag} not found")

    detect = [*mof_command(), "detect", str(args.bag), "--out", os.devnull]
    runs = [run_child(detect) for _ in range(args.runs)]
    still_runs = [run_child([*detect, "--no-scan-matching"]) for _ in range(args.runs)]
    with tempfile.TemporaryDirectory() as folder:
        with_tf = Path(folder) / "with_tf.bag"
        standing = TfScene(scans=None, velocity=(0.0, 0.0, 0.0), origin=(2.0, -1.0, 0.7))
        tf_scans = len(write_tf_recording(with_tf, standing, source=args.bag))
        tf_detect = [*mof_command(), "detect", str(with_tf), "--out", os.devnull]
        tf_runs = [run_child(tf_detect) for _ in range(args.runs)]
        paper_runs = [run_child([*tf_detect, "--config", "paper"]) for _ in range(args.runs)]
    if "  odom: tf (odom -> " not in tf_runs[0].output:
        raise SystemExit(f"the run with tf did not take odom from it:\n{tf_runs[0].output}")
    floor = [run_child([sys.executable, "-c", IMPORT_FLOOR]) for _ in range(args.runs)]
    reading = [run_child([sys.executable, "-c", READ_ONLY, str(args.bag)]) for _ in range(args.runs)]

    span = summary_value(r"^recording: .* \(([\d.]+) s\)$", runs[0].output)
    inside = [summary_value(r"^wall time: ([\d.]+) s", r.output) for r in runs]
    scans = summary_value(r"^\S+ \[.*\]: (\d+) read", runs[0].output)
    wall = median([r.wall for r in runs])
    rss = median([r.rss_mb for r in runs])
    floor_wall, floor_rss = median([r.wall for r in floor]), median([r.rss_mb for r in floor])
    read_wall, read_rss = median([r.wall for r in reading]), median([r.rss_mb for r in reading])
    still_wall = median([r.wall for r in still_runs])
    still_inside = median([summary_value(r"^wall time: ([\d.]+) s", r.output) for r in still_runs])
    still_rss = median([r.rss_mb for r in still_runs])
    tf_span = summary_value(r"^recording: .* \(([\d.]+) s\)$", tf_runs[0].output)
    tf_wall = median([r.wall for r in tf_runs])
    tf_inside = median([summary_value(r"^wall time: ([\d.]+) s", r.output) for r in tf_runs])
    tf_rss = median([r.rss_mb for r in tf_runs])
    paper_wall = median([r.wall for r in paper_runs])
    paper_inside = median([summary_value(r"^wall time: ([\d.]+) s", r.output) for r in paper_runs])

    print(f"mof detect on {args.bag.name}: {scans:.0f} scans, {span:.1f} s of recording; "
          f"median of {args.runs} runs, one process each\n")
    rows = [
        ("no tf (scan matching): peak resident set", f"{rss:.1f} MB", f"<= {TARGET_RSS_MB:.0f} MB",
         rss <= TARGET_RSS_MB),
        ("  baseline: import numpy + rosbags", f"{floor_rss:.1f} MB", "", None),
        ("  baseline: read + decode all scans", f"{read_rss:.1f} MB", "", None),
        ("no tf (scan matching): wall time, whole process", f"{wall:.3f} s", "", None),
        ("  of which inside the command", f"{median(inside):.3f} s", "", None),
        ("  baseline: import numpy + rosbags", f"{floor_wall:.3f} s", "", None),
        ("  baseline: read + decode all scans", f"{read_wall:.3f} s", "", None),
        ("no tf (scan matching): speed vs real time, whole process", f"{span / wall:.0f}x", "", None),
        ("  inside the command", f"{span / median(inside):.0f}x", "", None),
        ("  time per scan (process - read baseline)", f"{(wall - read_wall) / scans * 1e6:.0f} us", "", None),
        ("--no-scan-matching: peak resident set", f"{still_rss:.1f} MB", f"<= {TARGET_RSS_MB:.0f} MB",
         still_rss <= TARGET_RSS_MB),
        ("--no-scan-matching: speed vs real time, whole process", f"{span / still_wall:.0f}x",
         f">= {TARGET_SPEEDUP:.0f}x", span / still_wall >= TARGET_SPEEDUP),
        ("  inside the command", f"{span / still_inside:.0f}x", "", None),
        ("  time per scan (process - read baseline)", f"{(still_wall - read_wall) / scans * 1e6:.0f} us", "", None),
        (f"with tf ({tf_scans} scans): peak resident set", f"{tf_rss:.1f} MB", f"<= {TARGET_RSS_MB:.0f} MB",
         tf_rss <= TARGET_RSS_MB),
        ("with tf: wall time, whole process", f"{tf_wall:.3f} s", "", None),
        ("with tf: speed vs real time, whole process", f"{tf_span / tf_wall:.0f}x", f">= {TARGET_SPEEDUP_TF:.0f}x",
         tf_span / tf_wall >= TARGET_SPEEDUP_TF),
        ("  inside the command", f"{tf_span / tf_inside:.0f}x", "", None),
        ("  time per scan (process - read baseline)", f"{(tf_wall - read_wall) / tf_scans * 1e6:.0f} us", "", None),
        ("with tf, --config paper: speed vs real time, whole process", f"{tf_span / paper_wall:.0f}x", "", None),
        ("  inside the command", f"{tf_span / paper_inside:.0f}x", "", None),
    ]
    width = max(len(r[0]) for r in rows)
    print(f"| {'measure':<{width}} | {'median':>9} | {'target':>9} | ok  |")
    print(f"|{'-' * (width + 2)}|{'-' * 11}|{'-' * 11}|-----|")
    for name, value, target, ok in rows:
        mark = "" if ok is None else ("yes" if ok else "NO")
        print(f"| {name:<{width}} | {value:>9} | {target:>9} | {mark:<3} |")


if __name__ == "__main__":
    main()
