"""Summaries of the navigation benchmark: per-cell rates and means with 95 % CIs, CSV/JSON/Markdown, plots."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any, Iterable, Sequence

from agents.bench.statistics import Estimate, mean, rate
from agents.catalogue import NAVIGATION_SCENES
from agents.episodes import FAILURE_CLASSES

OUTCOMES = ("success", "collision", "timeout")
FAILURES = tuple(f"failure_{name}" for name in FAILURE_CLASSES if name != "success")
"""Share of a cell's episodes in each failure class (:data:`agents.episodes.FAILURE_CLASSES`)."""
MEASURES = {
    "time_to_goal": "time to goal (s)",
    "path_length": "path length (m)",
    "min_clearance": "min clearance (m)",
    "discomfort": "discomfort",
    "personal_space_share": "personal space share",
    "personal_space_entries": "personal space entries",
    "path_irregularity_rad_per_m": "path irregularity (rad/m)",
    "jerk_m_per_s3": "jerk (m/s^3)",
}
"""Mean measures of a cell and their column titles: time and path over successful episodes, the rest over all."""
SHARES = ("hit_still_of_failures",)
"""Rates over a cell's failed episodes: the share in which the robot was still when an obstacle hit it."""
RATES = (*OUTCOMES, *FAILURES, *SHARES)

EPISODE_FIELDS = ("scenario", "scene", "policy", "perception", "seed", "outcome", "steps", "time", "path_length",
                  "min_clearance", "discomfort_steps", "discomfort_frequency", "reward", "collided_with",
                  "failure_class", "contact_speed_m_per_s", "obstacle_reacts", "personal_space_steps",
                  "personal_space_share", "personal_space_entries", "path_irregularity_rad_per_m", "jerk_m_per_s3")
_EPISODE_MEANS = {"discomfort": "discomfort_frequency", "personal_space_share": "personal_space_share",
                  "personal_space_entries": "personal_space_entries",
                  "path_irregularity_rad_per_m": "path_irregularity_rad_per_m", "jerk_m_per_s3": "jerk_m_per_s3"}
"""Summary measures averaged over all episodes, and the episode field each averages."""


def summarise(records: Sequence[dict[str, Any]]) -> dict[str, Estimate]:
    """Rates of each outcome and failure class, and mean measures, of one cell's episode records.

    Records without a measure or a failure class (written before they were
    recorded) count only toward what they hold.
    """
    n = len(records)
    out = {name: rate(sum(r["outcome"] == name for r in records), n) for name in OUTCOMES}
    classified = [r["failure_class"] for r in records if "failure_class" in r]
    for name in FAILURES:
        out[name] = rate(classified.count(name.removeprefix("failure_")), len(classified))
    failed = [c for c in classified if c != "success"]
    out["hit_still_of_failures"] = rate(failed.count("hit_still"), len(failed))
    successes = [r for r in records if r["outcome"] == "success"]
    out["time_to_goal"] = mean([r["time"] for r in successes])
    out["path_length"] = mean([r["path_length"] for r in successes])
    out["min_clearance"] = mean([r["min_clearance"] for r in records])
    for name, key in _EPISODE_MEANS.items():
        out[name] = mean([float(r[key]) for r in records if key in r])
    return {name: out[name] for name in (*RATES, *MEASURES)}


def cell_rows(records: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    """One summary row per (scenario, scene, policy, perception), in first-seen order (records without a
    scene are of the scenario's default one)."""
    cells: dict[tuple[str, str, str, str], list[dict[str, Any]]] = {}
    for r in records:
        cells.setdefault((r["scenario"], r.get("scene", "default"), r["policy"], r["perception"]), []).append(r)
    rows = []
    for (scenario, scene, policy, perception), group in cells.items():
        stats = summarise(sorted(group, key=lambda r: r["seed"]))
        rows.append({"scenario": scenario, "scene": scene, "policy": policy, "perception": perception,
                     "episodes": len(group), **{name: est.to_dict() for name, est in stats.items()}})
    return rows


def _flat(row: dict[str, Any]) -> dict[str, Any]:
    out = {k: row[k] for k in ("scenario", "scene", "policy", "perception", "episodes")}
    for name in (*RATES, *MEASURES):
        for part in ("value", "low", "high"):
            out[f"{name}_{part}"] = row[name][part]
    return out


def write_csv(path: Path, rows: Sequence[dict[str, Any]], fields: Sequence[str]) -> None:
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(fields))
        writer.writeheader()
        writer.writerows({k: row[k] for k in fields} for row in rows)


def _format(estimate: dict[str, Any], digits: int) -> str:
    value, low, high = estimate["value"], estimate["low"], estimate["high"]
    if math.isnan(value):
        return "-"
    if math.isinf(value):
        return "inf"
    if math.isnan(low):
        return f"{value:.{digits}f}"
    return f"{value:.{digits}f} [{low:.{digits}f}, {high:.{digits}f}]"


def _failures(row: dict[str, Any]) -> str:
    """The failure classes' shares, compactly: ``moving/still/wall/stuck/timeout``."""
    values = [row[name]["value"] for name in FAILURES]
    return "-" if any(math.isnan(v) for v in values) else "/".join(f"{v:.2f}" for v in values)


def markdown_table(rows: Sequence[dict[str, Any]]) -> str:
    """The summary as a Markdown table; every cell ``value [95 % CI]``, but the failure shares (values only);
    a scene column when any row is not of its scenario's default scene."""
    scenes = any(row.get("scene", "default") != "default" for row in rows)
    head = ["scenario", *(["scene"] if scenes else []), "policy", "perception", "n", *OUTCOMES, *MEASURES.values(),
            "failures: hit moving/hit still/wall/stuck/timeout"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for row in rows:
        cells = [row["scenario"], *([row["scene"]] if scenes else []), row["policy"], row["perception"],
                 str(row["episodes"])]
        cells += [_format(row[name], 2) for name in OUTCOMES]
        cells += [_format(row[name], 3 if name in ("discomfort", "personal_space_share") else 2) for name in MEASURES]
        cells.append(_failures(row))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def plot_success(path: Path, rows: Sequence[dict[str, Any]]) -> None:
    """Success rate with its 95 % CI per policy and perception, one panel per scenario and scene."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = list(dict.fromkeys((r["scenario"], r["scene"]) for r in rows))
    perceptions = list(dict.fromkeys(r["perception"] for r in rows))
    fig, axes = plt.subplots(1, len(panels), figsize=(4.5 * len(panels), 3.8), squeeze=False)
    width = 0.8 / len(perceptions)
    for ax, (scenario, scene) in zip(axes[0], panels):
        here = [r for r in rows if (r["scenario"], r["scene"]) == (scenario, scene)]
        policies = list(dict.fromkeys(r["policy"] for r in here))
        for j, perception in enumerate(perceptions):
            xs, values, errors = [], [], [[], []]
            for i, policy in enumerate(policies):
                match = [r for r in here if r["policy"] == policy and r["perception"] == perception]
                if match:
                    s = match[0]["success"]
                    xs.append(i + (j - (len(perceptions) - 1) / 2) * width)
                    values.append(s["value"])
                    errors[0].append(max(0.0, s["value"] - s["low"]))
                    errors[1].append(max(0.0, s["high"] - s["value"]))
            ax.bar(xs, values, width, yerr=errors, capsize=3, label=perception)
        ax.set_xticks(range(len(policies)), policies, rotation=30, ha="right")
        ax.set_ylim(0, 1.05)
        ax.set_title(scenario if scene == "default" else f"{scenario} ({scene})")
        ax.set_ylabel("success rate")
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", ncol=len(perceptions), frameon=False)
    fig.tight_layout(rect=(0, 0, 1, 0.9))
    fig.savefig(path, dpi=120)
    plt.close(fig)


def json_safe(value: Any) -> Any:
    """``value`` with every non-finite float as None (strict JSON has no NaN or Infinity)."""
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _scenes_order(scene: str) -> int:
    return NAVIGATION_SCENES.index(scene) if scene in NAVIGATION_SCENES else len(NAVIGATION_SCENES)


def write_outputs(out_dir: Path, records: Sequence[dict[str, Any]], meta: dict[str, Any],
                  plots: bool = True) -> list[dict[str, Any]]:
    """Write ``episodes.csv``, ``summary.csv``, ``summary.json``, ``table.md`` (and ``success.png``); return the rows."""
    out_dir.mkdir(parents=True, exist_ok=True)
    records = sorted(({"scene": "default"} | r for r in records),
                     key=lambda r: (r["scenario"], _scenes_order(r["scene"]), r["policy"], r["perception"], r["seed"]))
    rows = cell_rows(records)
    write_csv(out_dir / "episodes.csv", records, EPISODE_FIELDS)
    flat = [_flat(r) for r in rows]
    write_csv(out_dir / "summary.csv", flat, list(flat[0]) if flat else ["scenario"])
    summary = json_safe({"meta": meta, "cells": rows})
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2, default=str, allow_nan=False) + "\n")
    (out_dir / "table.md").write_text(markdown_table(rows))
    if plots and rows:
        plot_success(out_dir / "success.png", rows)
    return rows


__all__ = ["EPISODE_FIELDS", "FAILURES", "MEASURES", "OUTCOMES", "RATES", "SHARES", "cell_rows", "json_safe",
           "markdown_table", "plot_success", "summarise", "write_outputs"]
