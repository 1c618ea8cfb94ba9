"""The navigation benchmark on 2 episodes per cell: fixed seeds, consistent metrics and failure classes, outputs,
backends."""

from __future__ import annotations

import argparse
import csv
import json
import math
import tempfile
from pathlib import Path

import pytest

from agents.bench.navigation import register_navigation
from agents.bench.navigation_runner import NavigationBenchConfig, run_benchmark
from agents.bench.navigation_report import cell_rows, markdown_table, summarise, write_outputs
from agents import seeds
from agents.seeds import TEST_START

SMALL = NavigationBenchConfig(scenarios=("crossing",), policies=("straight", "orca"), episodes=2, workers=1, chunk=1)


@pytest.fixture(scope="module")
def small_run():
    return run_benchmark(SMALL, progress=False)


def test_seed_ranges_are_disjoint():
    train, validation, test = (set(f(1000)) for f in (seeds.train_seeds, seeds.validation_seeds, seeds.test_seeds))
    assert not (train & validation or train & test or validation & test)
    with pytest.raises(ValueError, match="seed offset"):
        seeds.test_seeds(10, offset=99_995)


def test_tasks_cut_every_cell_into_chunks_of_the_same_seeds():
    config = NavigationBenchConfig(scenarios=("crossing",), policies=("straight",), episodes=5, chunk=2)
    tasks = config.tasks()
    assert len(tasks) == 2 * 3  # two perceptions, three chunks each
    assert [t.seeds for t in tasks[:3]] == [(TEST_START, TEST_START + 1), (TEST_START + 2, TEST_START + 3),
                                            (TEST_START + 4,)]
    assert [t.seeds for t in tasks[3:]] == [t.seeds for t in tasks[:3]]


def test_ppo_cells_without_a_model_are_skipped_with_a_note():
    config = NavigationBenchConfig(scenarios=("navigation",), policies=("ppo", "straight"), episodes=2)
    cells, skipped = config.cells()
    assert [c.policy for c in cells] == ["straight", "straight"]
    assert skipped == ["navigation/ppo: no model (pass --model navigation=PATH)"]


def test_bad_config_names_the_field():
    with pytest.raises(ValueError, match="policies must be one of"):
        NavigationBenchConfig(policies=("sarl",))
    with pytest.raises(ValueError, match="episodes must lie in"):
        NavigationBenchConfig(episodes=0)


def test_every_cell_runs_the_same_test_episodes(small_run):
    records, seconds = small_run
    assert seconds > 0 and len(records) == 2 * 2 * 2
    for policy in ("straight", "orca"):
        for perception in ("detector", "oracle"):
            seeds = sorted(r["seed"] for r in records if r["policy"] == policy and r["perception"] == perception)
            assert seeds == [TEST_START, TEST_START + 1]
    # straight-to-goal ignores what it perceives: both perceptions see the very same episodes
    straight = {(r["perception"], r["seed"]): r for r in records if r["policy"] == "straight"}
    for seed in (TEST_START, TEST_START + 1):
        a, b = straight[("detector", seed)], straight[("oracle", seed)]
        assert (a["outcome"], a["steps"], a["path_length"]) == (b["outcome"], b["steps"], b["path_length"])


def test_outputs_agree_with_the_episodes(small_run, tmp_path):
    records, _ = small_run
    rows = write_outputs(tmp_path, records, {"note": "test"}, plots=True)
    assert {p.name for p in tmp_path.iterdir()} == {"episodes.csv", "summary.csv", "summary.json", "table.md",
                                                      "success.png"}
    with open(tmp_path / "episodes.csv") as handle:
        episodes = list(csv.DictReader(handle))
    assert len(episodes) == len(records)
    classes = {"success": ("success",), "collision": ("hit_moving", "hit_still", "wall"),
               "timeout": ("stuck", "timeout")}
    for e in episodes:
        assert (e["collided_with"] in ("wall", "obstacle")) == (e["outcome"] == "collision")
        assert e["failure_class"] in classes[e["outcome"]]
        assert (e["failure_class"] == "wall") == (e["collided_with"] == "wall")
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert len(summary["cells"]) == len(rows) == 4
    for cell in summary["cells"]:
        mine = [e for e in episodes if (e["policy"], e["perception"]) == (cell["policy"], cell["perception"])]
        successes = [float(e["time"]) for e in mine if e["outcome"] == "success"]
        assert cell["success"]["value"] == len(successes) / 2
        assert cell["success"]["value"] + cell["collision"]["value"] + cell["timeout"]["value"] == pytest.approx(1.0)
        if successes:
            assert cell["time_to_goal"]["value"] == pytest.approx(sum(successes) / len(successes))
        steps = [int(e["steps"]) for e in mine]
        discomfort = [int(e["discomfort_steps"]) / s for e, s in zip(mine, steps)]
        assert cell["discomfort"]["value"] == pytest.approx(sum(discomfort) / 2)
        failures = [e["failure_class"] for e in mine]
        shares = [cell[f"failure_{name}"]["value"] for name in ("hit_moving", "hit_still", "wall", "stuck", "timeout")]
        assert cell["success"]["value"] + sum(shares) == pytest.approx(1.0)
        assert cell["failure_hit_moving"]["value"] == failures.count("hit_moving") / 2
        personal = [int(e["personal_space_steps"]) / s for e, s in zip(mine, steps)]
        assert cell["personal_space_share"]["value"] == pytest.approx(sum(personal) / 2)
        jerks = [float(e["jerk_m_per_s3"]) for e in mine]
        assert cell["jerk_m_per_s3"]["value"] == pytest.approx(sum(jerks) / 2)
    with open(tmp_path / "summary.csv") as handle:
        header = next(csv.reader(handle))
    for name in ("failure_hit_still_value", "hit_still_of_failures_low", "path_irregularity_rad_per_m_high"):
        assert name in header
    table = (tmp_path / "table.md").read_text()
    assert "| failures: hit moving/hit still/wall/stuck/timeout |" in table.splitlines()[0]


def _record(seed, failure, **measures):
    outcome = {"hit_moving": "collision", "hit_still": "collision", "wall": "collision", "stuck": "timeout"}
    return {"scenario": "office", "policy": "p", "perception": "oracle", "seed": seed, "time": 10.0,
            "path_length": 5.0, "min_clearance": 0.3, "discomfort_frequency": 0.0,
            "outcome": outcome.get(failure, failure), "failure_class": failure, **measures}


def test_summary_counts_failure_classes_and_the_share_of_failures_hit_while_still():
    records = [_record(0, "success"), _record(1, "hit_still"), _record(2, "hit_still"), _record(3, "hit_moving"),
               _record(4, "stuck"), _record(5, "wall"), _record(6, "timeout"), _record(7, "success")]
    stats = summarise(records)
    assert stats["failure_hit_still"].value == 2 / 8 and stats["failure_hit_still"].n == 8
    assert [stats[f"failure_{c}"].value for c in ("hit_moving", "wall", "stuck", "timeout")] == [1 / 8] * 4
    assert stats["hit_still_of_failures"].value == 2 / 6 and stats["hit_still_of_failures"].n == 6
    assert stats["hit_still_of_failures"].low < 2 / 6 < stats["hit_still_of_failures"].high  # Wilson
    row = cell_rows(records)[0]
    assert markdown_table([row]).splitlines()[2].endswith("| 0.12/0.25/0.12/0.12/0.12 |")


def test_summary_averages_the_social_measures_over_every_episode():
    records = [_record(0, "success", personal_space_share=0.1, personal_space_entries=1, jerk_m_per_s3=2.0,
                       path_irregularity_rad_per_m=0.2),
               _record(1, "wall", personal_space_share=0.3, personal_space_entries=3, jerk_m_per_s3=4.0,
                       path_irregularity_rad_per_m=math.nan)]
    stats = summarise(records)
    assert stats["personal_space_share"].value == pytest.approx(0.2)
    assert stats["personal_space_entries"].value == 2.0 and stats["jerk_m_per_s3"].value == 3.0
    # an undefined irregularity (no path to turn along) leaves the mean to the others
    assert stats["path_irregularity_rad_per_m"].value == 0.2 and stats["path_irregularity_rad_per_m"].n == 1


def test_records_without_failure_classes_summarise_to_undefined_shares():
    stats = summarise([{k: v for k, v in _record(0, "success").items() if k != "failure_class"}])
    assert stats["success"].value == 1.0
    assert math.isnan(stats["failure_wall"].value) and stats["failure_wall"].n == 0
    assert math.isnan(stats["jerk_m_per_s3"].value)


def _same(records: list[dict], others: list[dict]) -> bool:
    """Whether two lists of episode records are equal, nan (an undefined measure) equal to nan."""
    def key(record: dict) -> list:
        return [(k, "nan" if isinstance(v, float) and math.isnan(v) else v) for k, v in record.items()]

    return [key(r) for r in records] == [key(r) for r in others]


def test_worker_processes_give_the_same_records(small_run):
    records, _ = small_run
    config = NavigationBenchConfig(scenarios=("crossing",), policies=("straight",), perceptions=("oracle",),
                                   episodes=2, workers=2, chunk=1)
    parallel, _ = run_benchmark(config, progress=False)
    mine = sorted((r for r in records if r["policy"] == "straight" and r["perception"] == "oracle"),
                  key=lambda r: r["seed"])
    assert _same(sorted(parallel, key=lambda r: r["seed"]), mine)


@pytest.fixture
def ray_temp_dir(monkeypatch):
    """A temporary folder for the local Ray cluster's session files, removed afterwards (Ray keeps them in
    /tmp/ray otherwise). Short, because Ray's socket paths inside it must stay under 108 characters."""
    with tempfile.TemporaryDirectory(prefix="ray", ignore_cleanup_errors=True) as folder:
        monkeypatch.setenv("RAY_TMPDIR", folder)
        yield Path(folder)


def test_ray_backend_on_a_local_cluster_gives_the_same_records(small_run, ray_temp_dir):
    pytest.importorskip("ray", reason="the ray backend needs Ray installed (pip install ray)")
    records, _ = small_run
    config = NavigationBenchConfig(scenarios=("crossing",), policies=("straight",), perceptions=("oracle",),
                                   episodes=2, workers=1, chunk=1, backend="ray")
    out, _ = run_benchmark(config, progress=False)
    assert (ray_temp_dir / "ray").is_dir()  # the session went where it was told
    mine = [r for r in records if r["policy"] == "straight" and r["perception"] == "oracle"]
    assert _same(sorted(out, key=lambda r: r["seed"]), sorted(mine, key=lambda r: r["seed"]))


def test_bench_navigation_command_writes_its_table(tmp_path, capsys):
    parser = argparse.ArgumentParser()
    register_navigation(parser.add_subparsers())
    args = parser.parse_args(["navigation", "--out", str(tmp_path), "--scenarios", "crossing", "--policies", "straight",
                              "--perceptions", "oracle", "--episodes", "2", "--workers", "1", "--no-plots",
                              "--no-progress"])
    assert args.handler(args) == 0
    printed = capsys.readouterr().out
    assert "| crossing | straight | oracle | 2 |" in printed
    assert (tmp_path / "table.md").read_text() in printed


def test_scenes_put_each_scenario_in_discs_or_persons_and_the_clean_or_the_realistic_lidar(tmp_path):
    import gymnasium as gym

    from agents.bench.navigation_cells import scene_config
    from agents.catalogue import SCENARIO_IDS

    assert scene_config("crossing", "default") == {}
    for scenario, scene, walkers, param in (("crossing", "disc-clean", "discs", "walkers"),
                                            ("crowdnav_circle", "person-realistic", "persons", "humans")):
        env = gym.make(SCENARIO_IDS[scenario], **scene_config(scenario, scene))
        assert env.unwrapped.config.lidar.model == scene.split("-")[1]
        assert getattr(env.unwrapped.params, param) == walkers
    assert scene_config("office_people", "disc-clean") is None
    assert scene_config("office_people", "person-clean") == {"lidar": {"model": "clean"}}
    cells, skipped = NavigationBenchConfig(scenarios=("office_people",), policies=("straight",),
                                           scenes=("disc-clean", "person-clean"), episodes=1).cells()
    assert {c.scene for c in cells} == {"person-clean"}
    assert skipped == ["office_people/disc-clean: its walkers are persons only"]
    with pytest.raises(ValueError, match="scenes must be one of"):
        NavigationBenchConfig(scenes=("fog",))

    config = NavigationBenchConfig(scenarios=("crossing",), policies=("straight",), perceptions=("oracle",),
                                   scenes=("disc-clean", "person-realistic"), episodes=1, workers=1)
    records, _ = run_benchmark(config, progress=False)
    assert sorted(r["scene"] for r in records) == ["disc-clean", "person-realistic"]
    rows = write_outputs(tmp_path, records, {}, plots=True)
    assert [r["scene"] for r in rows] == ["disc-clean", "person-realistic"]
    table = (tmp_path / "table.md").read_text()
    assert "| crossing | disc-clean | straight | oracle | 1 |" in table
    assert "| crossing | person-realistic | straight | oracle | 1 |" in table
    with open(tmp_path / "episodes.csv") as handle:
        assert sorted(row["scene"] for row in csv.DictReader(handle)) == ["disc-clean", "person-realistic"]


def test_scenario_params_reach_the_cells_and_bad_ones_are_named(tmp_path, capsys):
    def clearances(params):
        config = NavigationBenchConfig(scenarios=("crowdnav_circle",), policies=("straight",), perceptions=("oracle",),
                                       episodes=2, workers=1, scenario_params=params)
        return [r["min_clearance"] for r in run_benchmark(config, progress=False)[0]]

    alone, crowded = clearances({"crowdnav_circle": {"n_humans": 1}}), clearances({})
    assert alone != crowded and min(alone) >= min(crowded)  # one human leaves more room than five
    with pytest.raises(ValueError, match="scenario_params scenario must be one of"):
        NavigationBenchConfig(scenarios=("crossing",), scenario_params={"office": {}})
    parser = argparse.ArgumentParser()
    register_navigation(parser.add_subparsers())
    args = parser.parse_args(["navigation", "--out", str(tmp_path), "--scenarios", "crowd", "--policies", "straight",
                              "--scenario-params", 'crowd={"n_humanz": 3}', "--episodes", "1", "--no-progress"])
    assert args.handler(args) == 2
    assert "n_humanz" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        parser.parse_args(["navigation", "--scenario-params", "crowd=[3]"])
