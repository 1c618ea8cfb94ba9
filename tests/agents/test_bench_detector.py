"""``mof bench detector``: the quick path end to end, the scoring rules on hand-made records, and bad input."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from agents.bench.detector import (config_from_mapping, load_configs, output_dir, preset_configs, run_benchmark,
                                    score_case)
from agents.cli import build_parser, main
from agents.bench.detector_scoring import RECORD, heading_error, onset_latencies, summarize
from agents.bench.detector_cases import QUICK_CASES, SCENE_NAMES, Scene, in_view, select_cases
from agents.bench.detector_report import summary_lines
from agents.bench.detector_resources import measure_nodes

OBJECT_RADIUS = 0.35
CAMERA_FOV = math.radians(87.0)


@pytest.fixture(scope="module")
def quick_report():
    """The quick subset (four cases, one seed, the disc and the clean lidar), paper presets and project defaults."""
    return run_benchmark(select_cases(None, quick=True, scenes=["disc-clean"]), load_configs(["paper", "default"]), seeds=1)


def row(report, case: str, stream: str, config: str) -> dict:
    return next(r for r in report.rows if (r["case"], r["stream"], r["config"]) == (case, stream, config))


def test_quick_subset_is_the_documented_one(quick_report) -> None:
    assert {c.name for c in quick_report.cases} == set(QUICK_CASES)
    assert len(quick_report.rows) == len(QUICK_CASES) * 3 * 2


def test_default_centre_beats_the_paper_surface_point_when_crossing(quick_report) -> None:
    for case in ("crossing_1m_2.0", "crossing_2m_1.0"):
        paper = row(quick_report, case, "lidar", "paper")["position_error_median"]
        default = row(quick_report, case, "lidar", "default")["position_error_median"]
        assert default < paper
    # The paper's position is a point on the visible surface: about one radius short of the centre.
    surface = row(quick_report, "crossing_2m_1.0", "lidar", "paper")["position_error_median"]
    assert 0.6 * OBJECT_RADIUS < surface < 1.1 * OBJECT_RADIUS


def test_with_a_spinning_lidar_sweep_compensation_keeps_the_centre_at_the_stamp() -> None:
    configs = load_configs(["default"])
    configs["naive"] = {s: c.replace(sweep_compensation=False) for s, c in configs["default"].items()}
    cases = select_cases(["crossing_1m_2.0", "crossing_2m_1.0"], quick=False, scenes=["disc-clean"])
    report = run_benchmark(cases, configs, seeds=1, spinning=True)
    compensated = row(report, "crossing_1m_2.0", "lidar", "default")["position_error_median"]
    naive = row(report, "crossing_1m_2.0", "lidar", "naive")["position_error_median"]
    assert compensated < 0.03
    # The object straight ahead is measured 180 beams x 0.25 ms after the stamp: 9 cm further on at 2 m/s.
    assert naive == pytest.approx(2.0 * 180 / (360 * 11.0), abs=0.02)
    # The lidar's arrays come a sweep late; the fusion window allows for it, so the camera's are confirmed.
    assert row(report, "crossing_2m_1.0", "camera", "default")["confirmed_share"] > 0.8


def test_default_detects_an_easy_crossing(quick_report) -> None:
    lidar = row(quick_report, "crossing_2m_1.0", "lidar", "default")
    assert lidar["eligible"] > 40  # ~7 s in view at 11 Hz
    assert lidar["detection_rate"] >= 0.95
    assert lidar["velocity_error_median"] < 0.2


def test_fused_detects_at_least_what_each_sensor_detects(quick_report) -> None:
    for case in QUICK_CASES:
        for config in ("paper", "default"):
            fused = row(quick_report, case, "fused", config)["detection_rate"]
            for source in ("lidar", "camera"):
                single = row(quick_report, case, source, config)["detection_rate"]
                if math.isfinite(single):
                    assert fused >= single - 1e-9


def test_camera_never_holds_a_close_fast_crossing_in_view_for_a_whole_bank(quick_report) -> None:
    # At 1 m the 0.7 m object is wholly inside the 87 degree view only while |y| < ~0.42 m,
    # 0.42 s at 2 m/s: shorter than the 0.5 s bank, so no camera scan may count as eligible.
    assert row(quick_report, "crossing_1m_2.0", "camera", "default")["eligible"] == 0
    assert row(quick_report, "crossing_1m_2.0", "lidar", "default")["eligible"] > 20


def test_truth_is_the_mean_velocity_over_the_bank_span(quick_report) -> None:
    records = quick_report.records["toward_1.0"]["default"]["lidar"][0]
    eligible = records[records["eligible"]]
    # Straight at the sensors at 1 m/s: the span mean is (-1, 0) whenever the object moved throughout.
    np.testing.assert_allclose(eligible["true_vx"], -1.0, atol=1e-9)
    np.testing.assert_allclose(eligible["true_vy"], 0.0, atol=1e-9)
    stopping = records[(records["stamp"] > 4.0) & (records["stamp"] < 4.4)]
    assert ((stopping["true_vx"] > -1.0) & (stopping["true_vx"] < 0.0)).any()  # stopped at 4 s, within the span


def test_in_view_follows_the_field_of_view_and_range() -> None:
    ahead, left = np.array([3.0, 0.0]), np.array([0.0, 3.0])
    assert in_view(ahead, OBJECT_RADIUS, (0.0, 0.0, 0.0), CAMERA_FOV, 6.0)
    assert not in_view(left, OBJECT_RADIUS, (0.0, 0.0, 0.0), CAMERA_FOV, 6.0)
    assert in_view(left, OBJECT_RADIUS, (0.0, 0.0, math.pi / 2), CAMERA_FOV, 6.0)
    assert in_view(left, OBJECT_RADIUS, (0.0, 0.0, 0.0), 2 * math.pi, 6.0)
    assert not in_view(np.array([6.5, 0.0]), OBJECT_RADIUS, (0.0, 0.0, 0.0), 2 * math.pi, 6.0)
    # Half inside the view is not in view: the centre 0.1 m inside the edge of a 90 degree view.
    edge = np.array([2.0, 2.0 - 0.1])
    assert not in_view(edge, OBJECT_RADIUS, (0.0, 0.0, 0.0), math.pi / 2, 6.0)


def records(eligible: list[bool], matched: list[bool], since: list[float], estimate_vx: list[float]) -> np.ndarray:
    """Hand-made arrays 0.1 s apart of an object moving at (1, 0) m/s."""
    out = np.zeros(len(eligible), dtype=RECORD)
    out["stamp"] = 0.1 * np.arange(len(eligible))
    out["eligible"], out["matched"], out["since"] = eligible, matched, since
    out["now_vx"], out["true_vx"] = 1.0, 1.0
    out["estimate_vx"] = np.where(out["matched"], estimate_vx, np.nan)
    out["estimate_vy"] = np.where(out["matched"], 0.0, np.nan)
    for name in ("position_error", "velocity_error", "heading_error", "confirmed"):
        out[name] = np.where(out["matched"], 0.1, np.nan)
    return out


def test_latency_runs_from_onset_to_the_first_report_of_the_new_velocity() -> None:
    r = records(
        eligible=[False, False, True, True, True, False, True, True],
        matched=[True, True, True, True, True, False, False, False],
        since=[0.0, 0.0, 0.0, 0.0, 0.0, math.nan, 0.5, 0.5],
        estimate_vx=[0.2, 0.6, 0.9, 1.0, 1.0, 0.0, 0.0, 0.0],
    )
    latencies = onset_latencies(r)
    assert latencies[0] == pytest.approx(0.1)  # 0.6 m/s is the first estimate within half the true speed
    assert math.isnan(latencies[1])  # the second motion never got a report
    metrics = summarize([r])
    assert metrics["detection_rate"] == pytest.approx(3 / 5)
    assert metrics["missed_onsets"] == 1
    assert metrics["latency_median"] == pytest.approx(0.1)


def test_heading_error_in_degrees() -> None:
    assert heading_error(np.array([1.0, 0.0]), np.array([0.0, 2.0])) == pytest.approx(90.0)
    assert heading_error(np.array([-1.0, -0.01]), np.array([1.0, 0.0])) == pytest.approx(180.0 - 0.573, abs=0.01)
    assert math.isnan(heading_error(np.zeros(2), np.array([1.0, 0.0])))


def test_cli_scores_a_user_configuration_side_by_side(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    tuned = tmp_path / "tuned.json"
    tuned.write_text(json.dumps({"base": "default", "camera": {"th_speed_min": 0.3}}))
    out = tmp_path / "results"
    status = main(["bench", "detector", "--quick", "--case", "crossing_2m_1.0", "--config", "default",
                   "--config", str(tuned), "--scene", "disc-clean", "--scene", "person-realistic", "--out", str(out),
                   "--workers", "1"])
    assert status == 0
    with open(out / "detector_benchmark.csv", newline="") as stream:
        rows = list(csv.DictReader(stream))
    assert {(r["stream"], r["config"]) for r in rows} == {(s, c) for s in ("lidar", "camera", "fused") for c in ("default", "tuned")}
    assert {(r["case"], r["scene"]) for r in rows} == {
        ("crossing_2m_1.0", "disc-clean"), ("crossing_2m_1.0+person+realistic", "person-realistic")
    }
    saved = json.loads((out / "detector_benchmark.json").read_text())
    assert saved["configs"]["tuned"]["camera"]["th_speed_min"] == 0.3
    assert saved["configs"]["tuned"]["lidar"] == saved["configs"]["default"]["lidar"]
    assert (out / "detector_velocity_crossing.png").stat().st_size > 10_000
    assert (out / "detector_summary.png").exists()
    assert "default / tuned" in (out / "detector_benchmark.md").read_text()
    printed = capsys.readouterr().out
    assert "| disc-clean | fused | tuned |" in printed and "| person-realistic | lidar | default |" in printed


def test_config_file_rules() -> None:
    paper_based = config_from_mapping({"base": "paper", "lidar": {"th_speed_min": 0.3}})
    assert paper_based["lidar"].th_speed_min == 0.3
    assert paper_based["lidar"].position_estimate == "surface"
    assert paper_based["camera"] == preset_configs("paper")["camera"]
    flat = config_from_mapping({"alpha": 0.5})
    assert flat["lidar"].alpha == flat["camera"].alpha == 0.5
    assert flat["lidar"].width_slack == preset_configs("default")["lidar"].width_slack
    with pytest.raises(ValueError, match="valid fields"):
        config_from_mapping({"lidar": {"th_speeed_min": 0.3}})
    with pytest.raises(ValueError, match="not both"):
        config_from_mapping({"lidar": {}, "alpha": 0.5})
    with pytest.raises(ValueError, match="'base' must be one of"):
        config_from_mapping({"base": "fast"})


def test_cli_rejects_bad_input(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    broken = tmp_path / "broken.json"
    broken.write_text("{not json")
    assert main(["bench", "detector", "--config", str(broken), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("mof bench detector: error: ") and "not valid JSON" in err and err.count("\n") == 1
    assert main(["bench", "detector", "--case", "sideways", "--out", str(tmp_path)]) == 2
    assert "unknown case(s) ['sideways']" in capsys.readouterr().err
    assert main(["bench", "detector", "--config", "fastest", "--out", str(tmp_path)]) == 2
    assert not list(tmp_path.glob("*.csv"))
    with pytest.raises(SystemExit):
        main(["bench", "detector", "--scene", "robot-clean", "--out", str(tmp_path)])
    assert "invalid choice: 'robot-clean'" in capsys.readouterr().err
    with pytest.raises(ValueError, match=r"unknown scene\(s\) \['robot-clean'\]; valid scenes: \['disc-clean'"):
        select_cases(None, quick=True, scenes=["robot-clean"])


def test_every_case_runs_with_the_disc_and_a_person_with_the_clean_and_the_realistic_lidar() -> None:
    cases = select_cases(["crossing_2m_1.0"], quick=False)
    assert [c.name for c in cases] == [
        "crossing_2m_1.0", "crossing_2m_1.0+person", "crossing_2m_1.0+realistic", "crossing_2m_1.0+person+realistic"
    ]
    assert [c.scene for c in cases] == list(SCENE_NAMES)
    report = run_benchmark(cases, load_configs(["default"]), seeds=1)
    assert {(r["case"], r["scene"]) for r in report.rows} == {(c.name, c.scene) for c in cases}
    summary = summary_lines(report)
    assert sum(line.startswith(f"| {scene} |") for scene in SCENE_NAMES for line in summary) == 4 * 3


def test_a_person_scene_shows_the_lidar_two_legs_and_the_realistic_lidar_drops_beams() -> None:
    disc, person, _, realistic = select_cases(["crossing_2m_1.0"], quick=False)
    scenes = {case.scene: Scene(case, seed=0) for case in (disc, person, realistic)}
    assert scenes["disc-clean"].radius == OBJECT_RADIUS and scenes["person-clean"].radius == 0.25
    first = {name: _lidar_frame_at(scene, 4.0) for name, scene in scenes.items()}
    # 2 m ahead, crossing the view: a 0.7 m disc covers ~20 one-degree beams, two 0.12 m legs at most ~7.
    on_object = {name: int((np.abs(f.data - 1.8) < 0.3).sum()) for name, f in first.items()}
    assert on_object["disc-clean"] >= 15 and 1 <= on_object["person-clean"] <= 8
    assert np.isfinite(first["disc-clean"].data).all()
    assert not np.isfinite(first["person-realistic"].data).all()


def _lidar_frame_at(scene: Scene, t: float):
    """The first lidar frame at or after ``t`` (s)."""
    return next(f for f in scene.frames() if f.source == "lidar" and f.stamp >= t)


def test_default_output_is_a_folder_of_its_own_never_the_committed_results() -> None:
    parser = build_parser()

    def out(*words: str) -> Path:
        return output_dir(parser.parse_args(["bench", "detector", *words]))

    assert out() == Path("mof_bench_out", "detector")
    assert out("--quick") == Path("mof_bench_out", "detector", "partial")
    assert out("--spinning-lidar") == Path("mof_bench_out", "detector_spinning")
    assert out("--out", "benchmarks/results") == Path("benchmarks/results")
    assert all(Path("benchmarks") not in p.parents for p in (out(), out("--case", "arc"), out("--spinning-lidar")))


def test_resource_figures_are_consistent() -> None:
    nodes = {r["node"]: r for r in measure_nodes(preset_configs("default"), passes=1)}
    assert set(nodes) == {"lidar", "camera", "enhancer"}
    for r in nodes.values():
        assert r["cpu_share_percent"] == pytest.approx(r["cpu_ms_per_message"] * r["input_rate"] / 10.0)
        # The object is in both views for most of the stream: output close to, never above, the input rate.
        assert 0.5 * r["input_rate"] < r["output_rate"] <= r["input_rate"] + 1e-9
        assert r["rss_kb"] > r["own_kb"] >= 0
    assert nodes["enhancer"]["input_rate"] == pytest.approx(nodes["lidar"]["input_rate"] + nodes["camera"]["input_rate"])


def test_same_seed_same_scores() -> None:
    case = select_cases(["crossing_2m_1.0"], quick=False)[0]
    configs = load_configs(["default"])
    for spinning in (False, True):
        _, _, first = score_case((case, 0, configs, spinning))
        _, _, again = score_case((case, 0, configs, spinning))
        _, _, other = score_case((case, 1, configs, spinning))
        for stream in ("lidar", "camera", "fused"):
            for name in RECORD.names:  # field by field: NaN fields never compare equal inside a record
                np.testing.assert_array_equal(first["default"][stream][name], again["default"][stream][name])
        assert not np.array_equal(first["default"]["lidar"]["estimate_vx"], other["default"]["lidar"]["estimate_vx"])
