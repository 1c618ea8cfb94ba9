"""``mof detect`` when things go wrong: pipes, Ctrl-C, bad paths and options, damaged recordings, bad messages."""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from rosbags.rosbag2 import StoragePlugin, Writer

from agents.cli import main
from agents.cli.detect import frame_title, speed_text
from tests.agents.test_detect_command import STILL, STORE, _scan, ranges_at, run_detect, summary_numbers, write_scene
from tests.conftest import real_scan

LEG_TRACKER = "leg_tracker_demo_stationary_simple_environment.bag"
TWO_SCANNERS = "obstacle_detector_scans_demo.bag"
MOF = [sys.executable, "-c", "import sys; from agents.cli import main; sys.exit(main())"]


@pytest.fixture(scope="module")
def scene(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("scene") / "crossing"
    write_scene(path, cloud=False)
    return path


# ------------------------------------------------------------ pipes and signals
def test_a_reader_that_goes_away_ends_the_run_quietly_as_cat_does(tmp_path: Path) -> None:
    proc = subprocess.Popen(
        [*MOF, "detect", str(real_scan(LEG_TRACKER)), "--out", "-"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=Path(__file__).parents[2],
    )
    assert proc.stdout is not None and proc.stderr is not None
    json.loads(proc.stdout.readline())  # the first line, as `head -1` takes it
    proc.stdout.close()
    stderr = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 128 + signal.SIGPIPE  # what a shell reports for `cat` in its place
    assert stderr == ""


def test_ctrl_c_stops_cleanly_with_the_summary_so_far(tmp_path: Path) -> None:
    frames = tmp_path / "frames"
    proc = subprocess.Popen(
        [*MOF, "detect", str(real_scan(LEG_TRACKER)), "--out", "-", "--frames-dir", str(frames)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=Path(__file__).parents[2],
    )
    assert proc.stdout is not None
    first = proc.stdout.readline()  # drawing frames makes the run last long enough to interrupt
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    # read on through the same buffered reader: communicate() would skip what readline() read ahead
    rest = proc.stdout.read()
    assert proc.stderr is not None
    stderr = proc.stderr.read()
    assert proc.wait(timeout=120) == 130
    assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr
    lines = [json.loads(line) for line in (first + rest).splitlines()]  # every line written whole
    summary = summary_numbers(stderr)
    assert summary["arrays"] == len(lines) > 0
    (read, _, _, _), = summary["topics"].values()
    assert re.search(rf"^interrupted: stopped after {read} of 1265 messages", stderr, re.MULTILINE)
    assert 0 < read < 1265
    assert f"frames drawn: {len(lines)}" in stderr and len(list(frames.glob("*.png"))) == len(lines)


# ------------------------------------------------------------ bad paths and options
def test_a_directory_that_is_no_recording_says_what_is_accepted(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "notabag").mkdir()
    status, stdout, stderr = run_detect([str(tmp_path / "notabag")], capsys)
    assert status == 2 and stdout == ""
    (line,) = stderr.splitlines()
    assert line.startswith("mof detect: error: ") and "not a recording" in line
    assert "ROS 1 .bag" in line and "ROS 2 bag directory" in line and ".db3 / .mcap" in line
    assert "metadata file" not in line


@pytest.mark.parametrize("option", ["--config", "--cloud-projection"])
def test_a_missing_file_of_an_option_names_the_option(
    option: str, scene: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    missing = tmp_path / "nothere.json"
    status, _, stderr = run_detect([str(scene), option, str(missing)], capsys)
    assert status == 2
    assert stderr == f"mof detect: error: {option} file {str(missing)!r} cannot be read: No such file or directory\n"


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--topic", "/nope"], "topic '/nope' is not in"),
        (["--config", "nothere.json"], "--config file"),
        (["--mount", "/elsewhere=0,0,0"], "--mount names topic(s) ['/elsewhere']"),
        (["--video", "run.mp4"], "--video: cannot write"),
        (["--video", "run.gif", "--video-fps", "0"], "--video-fps must lie in"),
    ],
)
def test_bad_input_is_one_error_line_and_creates_nothing(
    extra: list[str], message: str, scene: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.chdir(tmp_path)
    outputs = ["--out", "objects.jsonl", "--frames-dir", "frames"]
    status, stdout, stderr = run_detect([str(scene), *outputs, *extra], capsys)
    assert status == 2 and stdout == ""
    (line,) = stderr.splitlines()
    assert line.startswith("mof detect: error: ") and message in line
    assert sorted(p.name for p in tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("outputs", "message"),
    [
        (
            ["--out", "missing_dir/objects.jsonl"],
            "--out 'missing_dir/objects.jsonl': directory 'missing_dir' does not exist",
        ),
        (["--out", "."], "--out '.' is a directory; give a file name"),
        (["--frames-dir", "a_file"], "--frames-dir 'a_file' exists and is not a directory"),
        (["--out", "recording.bag"], "--out 'recording.bag' is the recording being read; give another file"),
    ],
)
def test_output_paths_that_cannot_be_written_are_refused_before_reading(
    outputs: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "a_file").write_text("")
    recording = tmp_path / "recording.bag"
    recording.write_bytes(real_scan(TWO_SCANNERS).read_bytes())
    status, _, stderr = run_detect([str(recording), "--out", "objects.jsonl", *outputs], capsys)
    assert status == 2 and stderr == f"mof detect: error: {message}\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file", "recording.bag"]
    assert recording.read_bytes() == real_scan(TWO_SCANNERS).read_bytes()


def test_every_option_has_a_help_text_with_its_default(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(["detect", "--help"])
    assert info.value.code == 0
    text = capsys.readouterr().out
    options = text.split("options:\n", 1)[1].split("\nexit status:", 1)[0]
    blocks = re.split(r"\n(?=  -)", options.strip("\n"))
    names = [re.match(r"\s*(-\S+)", b)[1] for b in blocks]
    expected = ["--topic", "--out", "--frames-dir", "--video", "--video-fps", "--config", "--mount",
                "--no-scan-matching", "--tf-frame", "--tf-max-gap", "--cloud-projection", "--quiet"]
    assert names == ["-h,", *expected]
    for block in blocks[1:]:
        assert "default" in block, block
    assert "exit status:" in text


# ------------------------------------------------------------ damaged recordings and bad messages
@pytest.mark.parametrize("share", [0.1, 0.5, 0.9])
def test_a_truncated_recording_is_read_up_to_the_cut_and_the_summary_says_so(
    share: float, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = real_scan(LEG_TRACKER).read_bytes()
    cut = tmp_path / "cut.bag"
    cut.write_bytes(data[: int(len(data) * share)])
    status, stdout, _ = run_detect([str(cut), "--out", str(tmp_path / "objects.jsonl")], capsys)
    assert status == 0
    read = summary_numbers(stdout)["topics"]["/scan"][0]
    assert read == pytest.approx(1265 * share, abs=0.02 * 1265)
    assert re.search(rf"^recording truncated or damaged at byte [\d,]+ of [\d,]+ \(the file ends inside a chunk\): "
                     rf"{read} messages recovered before it$", stdout, re.MULTILINE)


def test_a_bad_message_late_in_a_run_is_skipped_and_counted_per_topic(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "one_bad"
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        scans = writer.add_connection("/scan", "sensor_msgs/msg/LaserScan", typestore=STORE)
        others = writer.add_connection("/other_scan", "sensor_msgs/msg/LaserScan", typestore=STORE)
        for k in range(30):
            stamp = 100.0 + 0.1 * k
            raw = bytes(STORE.serialize_cdr(_scan(stamp, ranges_at(stamp)), "sensor_msgs/msg/LaserScan"))
            writer.write(others, round(stamp * 1e9) + 1, raw)
            writer.write(scans, round(stamp * 1e9), raw[:4] + b"\xff" * 12 if k == 27 else raw)
    status, stdout, stderr = run_detect([str(path), *STILL], capsys)
    assert status == 0 and stderr == ""
    topics = summary_numbers(stdout)["topics"]
    assert topics["/scan"][0] == 29 and topics["/other_scan"][0] == 30
    assert topics["/scan"][2] > 0  # arrays were still reported
    assert re.search(r"^/scan \[.*\]: 29 read \(.*\), 1 unreadable, 0 rejected", stdout, re.MULTILINE)
    assert re.search(r"^/other_scan \[.*\]: 30 read \(.*\), 0 rejected", stdout, re.MULTILINE)
    assert re.search(r"^  first unreadable \(skipped\): message 28 \(recorded at 102\.700 s\): ", stdout, re.MULTILINE)


# ------------------------------------------------------------ what the summary and frames say
@pytest.mark.parametrize(
    ("speedup", "text"),
    [
        (1.37, "1.4x faster than real time"),
        (9.96, "10x faster than real time"),
        (246.4, "246x faster than real time"),
        (0.0123, "0.012x real time (slower than the recording)"),
    ],
)
def test_the_speed_keeps_two_significant_digits(speedup: float, text: str) -> None:
    assert speed_text(speedup, 126.0) == text


def test_a_recording_spanning_no_time_has_no_speed() -> None:
    assert speed_text(0.0, 0.0) == "no speed (the recording spans no time)"


def test_frame_titles_count_objects_in_the_singular_and_the_plural() -> None:
    assert frame_title("/scan", 1.234, 1) == "/scan  t = 1.23 s  (1 object)"
    assert frame_title("/scan", 0.0, 2) == "/scan  t = 0.00 s  (2 objects)"


def test_the_frames_can_be_written_as_a_gif(scene: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from PIL import Image

    video = tmp_path / "run.gif"
    status, stdout, _ = run_detect([str(scene), "--video", str(video), "--video-fps", "5", *STILL], capsys)
    assert status == 0
    drawn = int(re.search(r"^frames drawn: (\d+)$", stdout, re.MULTILINE)[1])
    assert drawn == summary_numbers(stdout)["arrays"] > 0
    with Image.open(video) as gif:
        assert gif.n_frames == drawn and gif.size == (640, 640) and gif.info["duration"] == 200


def test_a_recording_damaged_past_repair_keeps_the_summary_and_exits_1(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = bytearray(real_scan(TWO_SCANNERS).read_bytes())
    # Spoil the record header of a message 70 % of the way in: the index still points there.
    at = [m.start() for m in re.finditer(b"front_scanner", data)]
    start = at[int(0.7 * len(at))] - 40
    data[start : start + 32] = b"\xff" * 32
    broken = tmp_path / "spoiled.bag"
    broken.write_bytes(bytes(data))
    status, stdout, stderr = run_detect([str(broken)], capsys)
    assert status == 1
    topics = summary_numbers(stdout)["topics"]
    read = sum(v[0] for v in topics.values())
    assert 0.6 * 661 < read < 0.8 * 661
    assert f"stopped early: the recording cannot be read past message {read} of 661" in stdout
    (line,) = stderr.splitlines()
    assert line.startswith("mof detect: error: cannot read") and "spoiled.bag" in line


def test_a_damaged_mcap_chunk_the_reader_ends_quietly_is_reported_from_the_index_counts(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """rosbags stops at a spoiled MCAP chunk without an error: the counts its index lists show what was lost."""
    from tests.detector.test_bag_tf import TfScene, write_tf_recording

    write_tf_recording(tmp_path / "ros2", TfScene(scans=60), ros1=False, storage="mcap")
    data = bytearray(next((tmp_path / "ros2").glob("*.mcap")).read_bytes())
    third = len(data) // 3
    data[third : third + 200] = bytes(b ^ 0x5A for b in data[third : third + 200])
    spoiled = tmp_path / "spoiled.mcap"
    spoiled.write_bytes(bytes(data))
    status, stdout, stderr = run_detect([str(spoiled)], capsys)
    assert status == 1
    read = sum(v[0] for v in summary_numbers(stdout)["topics"].values())
    assert 0 < read < 60
    assert re.search(r"^  only \d+ of the 310 tf messages listed could be reached \(damaged storage\)", stdout,
                     re.MULTILINE)
    assert "stopped early: the recording cannot be read past message" in stdout
    assert stderr.startswith("mof detect: error: cannot read") and "of the 60 messages its index lists" in stderr
