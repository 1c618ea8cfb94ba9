"""Resident memory and speed of ``mof detect`` on the 126 s real recording.

Each run is a fresh process of the ``mof`` command (peak resident set from the
kernel's accounting of that child, via ``os.wait4``). Printed against real time
(the recording's length) and against two baselines measured in the same run:
the interpreter importing numpy and rosbags (the floor of any Python reader),
and reading and decoding every scan without detecting anything.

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

RECORDING = (
    Path(__file__).resolve().parents[1].parent
    / "shared" / "data" / "real_scans" / "leg_tracker_demo_stationary_simple_environment.bag"
)
TARGET_RSS_MB = 80.0
TARGET_SPEEDUP = 200.0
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
    floor = [run_child([sys.executable, "-c", IMPORT_FLOOR]) for _ in range(args.runs)]
    reading = [run_child([sys.executable, "-c", READ_ONLY, str(args.bag)]) for _ in range(args.runs)]

    span = summary_value(r"^recording: .* \(([\d.]+) s\)$", runs[0].output)
    inside = [summary_value(r"^wall time: ([\d.]+) s", r.output) for r in runs]
    scans = summary_value(r"^\S+ \[.*\]: (\d+) read", runs[0].output)
    wall = median([r.wall for r in runs])
    rss = median([r.rss_mb for r in runs])
    floor_wall, floor_rss = median([r.wall for r in floor]), median([r.rss_mb for r in floor])
    read_wall, read_rss = median([r.wall for r in reading]), median([r.rss_mb for r in reading])

    print(f"mof detect on {args.bag.name}: {scans:.0f} scans, {span:.1f} s of recording; "
          f"median of {args.runs} runs, one process each\n")
    rows = [
        ("peak resident set, mof detect", f"{rss:.1f} MB", f"<= {TARGET_RSS_MB:.0f} MB", rss <= TARGET_RSS_MB),
        ("  baseline: import numpy + rosbags", f"{floor_rss:.1f} MB", "", None),
        ("  baseline: read + decode all scans", f"{read_rss:.1f} MB", "", None),
        ("wall time, whole process", f"{wall:.3f} s", "", None),
        ("  of which inside the command", f"{median(inside):.3f} s", "", None),
        ("  baseline: import numpy + rosbags", f"{floor_wall:.3f} s", "", None),
        ("  baseline: read + decode all scans", f"{read_wall:.3f} s", "", None),
        ("speed vs real time, whole process", f"{span / wall:.0f}x", f">= {TARGET_SPEEDUP:.0f}x", span / wall >= TARGET_SPEEDUP),
        ("speed vs real time, inside the command", f"{span / median(inside):.0f}x", "", None),
        ("detection time per scan (process - read baseline)", f"{(wall - read_wall) / scans * 1e6:.0f} us", "", None),
    ]
    width = max(len(r[0]) for r in rows)
    print(f"| {'measure':<{width}} | {'median':>9} | {'target':>9} | ok  |")
    print(f"|{'-' * (width + 2)}|{'-' * 11}|{'-' * 11}|-----|")
    for name, value, target, ok in rows:
        mark = "" if ok is None else ("yes" if ok else "NO")
        print(f"| {name:<{width}} | {value:>9} | {target:>9} | {mark:<3} |")


if __name__ == "__main__":
    main()
