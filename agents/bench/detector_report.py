"""Tables and figures of a detector benchmark: CSV, JSON, Markdown, the targets check, and matplotlib plots."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any, Sequence

import numpy as np

from agents.bench.detector_scoring import ELIGIBLE_SPEED, MATCH_MARGIN, METRICS, STREAMS

if TYPE_CHECKING:
    from agents.bench.detector import BenchReport

TARGETS = {
    "detection_rate": (">=", 0.95, "detection"),
    "false_per_scan": ("<=", 0.05, "false/scan"),
    "position_error_median": ("<=", 0.05, "centre error median (m)"),
    "velocity_error_median": ("<=", 0.10, "velocity error median (m/s)"),
}
"""The project defaults' targets: metric -> (comparison, bound, title)."""
TARGET_CONFIG = "default"
COLUMNS = ("case", "family", "speed", "scene", "stream", "config", *METRICS)


def write_csv(report: BenchReport, path: Path) -> Path:
    """One line per case, stream and configuration with every metric."""
    with open(path, "w", newline="", encoding="utf-8") as stream:
        writer = csv.DictWriter(stream, fieldnames=COLUMNS)
        writer.writeheader()
        for row in report.rows:
            writer.writerow({k: _csv_value(row[k]) for k in COLUMNS})
    return path


def write_json(report: BenchReport, path: Path, command: str | None) -> Path:
    """Metadata (command, seeds, configurations), every row, the targets check and the resource figures."""
    data = {
        "command": command,
        "seeds": report.seeds,
        "cases": [c.name for c in report.cases],
        "configs": {
            label: {source: dataclasses.asdict(c) for source, c in configs.items()}
            for label, configs in report.configs.items()
        },
        "rules": {"eligible_speed": ELIGIBLE_SPEED, "match_margin": MATCH_MARGIN},
        "rows": [{k: _json_value(v) for k, v in row.items()} for row in report.rows],
        "targets": {
            stream: {metric: failures for metric, failures in target_failures(report, stream).items()}
            for stream in STREAMS
        },
        "resources": report.resources,
        "wall_time": report.wall_time,
    }
    path.write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
    return path


def _csv_value(value: Any) -> Any:
    return f"{value:.4g}" if isinstance(value, float) and math.isfinite(value) else ("" if isinstance(value, float) else value)


def _json_value(value: Any) -> Any:
    return None if isinstance(value, float) and not math.isfinite(value) else value


# ------------------------------------------------------------------- targets
def target_failures(report: BenchReport, stream: str, config: str = TARGET_CONFIG) -> dict[str, list[str]]:
    """Per target metric, the cases (with their value) where ``config`` misses it on ``stream``."""
    out: dict[str, list[str]] = {metric: [] for metric in TARGETS}
    for row in report.rows:
        if row["stream"] != stream or row["config"] != config:
            continue
        for metric, (op, bound, _) in TARGETS.items():
            value = row[metric]
            if not math.isfinite(value):
                continue
            if (op == ">=" and value < bound) or (op == "<=" and value > bound):
                out[metric].append(f"{row['case']} ({value:.3g})")
    return out


def summary_rows(report: BenchReport) -> list[dict[str, Any]]:
    """Per scene, stream and configuration: the cases meeting each target, and the worst case of each metric."""
    out = []
    scenes = list(dict.fromkeys(case.scene for case in report.cases))
    for scene, stream, label in ((sc, st, la) for sc in scenes for st in STREAMS for la in report.configs):
        rows = [r for r in report.rows if r["scene"] == scene and r["stream"] == stream and r["config"] == label]
        entry: dict[str, Any] = {"scene": scene, "stream": stream, "config": label}
        for metric, (op, bound, _) in TARGETS.items():
            scored = [(r[metric], r["case"]) for r in rows if math.isfinite(r[metric])]
            if not scored:
                entry[metric] = None
                continue
            met = sum(v >= bound if op == ">=" else v <= bound for v, _ in scored)
            worst = min(scored) if op == ">=" else max(scored)
            entry[metric] = {
                "median": float(np.median([v for v, _ in scored])), "met": met, "scored": len(scored),
                "worst": worst[0], "worst_case": worst[1],
            }
        out.append(entry)
    return out


def summary_lines(report: BenchReport) -> list[str]:
    """The summary table as Markdown lines."""
    titles = [f"{title}: median; cases {op} {bound:g}; worst" for op, bound, title in TARGETS.values()]
    lines = ["| scene | stream | config | " + " | ".join(titles) + " |", "|" + "---|" * (3 + len(titles))]
    for entry in summary_rows(report):
        cells = []
        for metric in TARGETS:
            m = entry[metric]
            cells.append("-" if m is None else f"{m['median']:.3g}; {m['met']}/{m['scored']}; {m['worst']:.3g} {m['worst_case']}")
        lines.append(f"| {entry['scene']} | {entry['stream']} | {entry['config']} | " + " | ".join(cells) + " |")
    lines.append(f"({len(report.cases)} cases x {report.seeds} seeds, {report.wall_time:.0f} s)")
    return lines


# ------------------------------------------------------------------ markdown
_TABLE_METRICS = (
    ("eligible", "n", "{:.0f}"),
    ("detection_rate", "detection", "{:.2f}"),
    ("false_per_scan", "false/scan", "{:.2f}"),
    ("position_error_median", "centre err med (m)", "{:.3f}"),
    ("position_error_p95", "p95", "{:.3f}"),
    ("velocity_error_median", "vel err med (m/s)", "{:.3f}"),
    ("velocity_error_p95", "p95", "{:.3f}"),
    ("heading_error_median", "heading med (deg)", "{:.1f}"),
    ("heading_error_p95", "p95", "{:.1f}"),
    ("latency_median", "latency (s)", "{:.2f}"),
    ("missed_onsets", "missed", "{:.0f}"),
)


def table_lines(report: BenchReport) -> list[str]:
    """The full table: one line per case and stream, each cell the configurations' values separated by ' / '."""
    labels = list(report.configs)
    head = "| case | stream | " + " | ".join(title for _, title, _ in _TABLE_METRICS) + " |"
    lines = [f"Cells: {' / '.join(labels)}.", "", head, "|" + "---|" * (2 + len(_TABLE_METRICS))]
    index = {(r["case"], r["stream"], r["config"]): r for r in report.rows}
    for case in report.cases:
        for stream in STREAMS:
            cells = []
            for metric, _, fmt in _TABLE_METRICS:
                values = [index[(case.name, stream, label)][metric] for label in labels]
                cells.append(" / ".join(fmt.format(v) if math.isfinite(v) else "-" for v in values))
            lines.append(f"| {case.name} | {stream} | " + " | ".join(cells) + " |")
    return lines


def write_markdown(report: BenchReport, path: Path, command: str | None) -> Path:
    """The summary, the targets check, the resource figures and the full table, in Markdown."""
    lines = [f"Made by: `{command}`" if command else "Made by a call of `agents.bench.detector.run_benchmark`.", ""]
    lines += ["## Summary", "", *summary_lines(report), "", "## Targets missed by the project defaults", ""]
    missed = [
        f"- {stream}, {metric}: " + ", ".join(failures)
        for stream in STREAMS for metric, failures in target_failures(report, stream).items() if failures
    ]
    lines += missed or ["None: every stream meets every target in every case."]
    if report.resources:
        lines += ["", "## Resources", "", *resource_lines(report.resources)]
    lines += ["", "## Every case", "", *table_lines(report), ""]
    path.write_text("\n".join(lines), encoding="utf-8")
    return path


def resource_lines(resources: Sequence[dict[str, Any]]) -> list[str]:
    """The resource figures as a Markdown table."""
    lines = [
        "| node | input rate (Hz) | CPU per message (ms) | CPU share (%) | output rate (Hz) | resident memory (kB) | of which the node's own (kB) |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in resources:
        lines.append(
            f"| {r['node']} | {r['input_rate']:.1f} | {r['cpu_ms_per_message']:.3f} | {r['cpu_share_percent']:.2f} | "
            f"{r['output_rate']:.1f} | {r['rss_kb']:,} | {r['own_kb']:,} |"
        )
    return lines


# --------------------------------------------------------------------- plots
def plot_velocities(report: BenchReport, out: Path) -> list[Path]:
    """Per case family: estimated vs true (span-mean) velocity over time, seed 0, per variant and sensor."""
    plt = _pyplot()
    written = []
    families = dict.fromkeys(c.family for c in report.cases)
    labels = list(report.configs)
    for family in families:
        cases = [c for c in report.cases if c.family == family]
        fig, axes = plt.subplots(len(cases), 2, figsize=(11, 2.1 * len(cases) + 0.6), squeeze=False, sharex="row")
        for row, case in enumerate(cases):
            for col, stream in enumerate(("lidar", "camera")):
                ax = axes[row, col]
                for k, label in enumerate(labels):
                    records = report.records[case.name][label][stream][0]
                    if k == 0:
                        ax.plot(records["stamp"], records["true_vx"], "k-", lw=1, label="true vx (span mean)")
                        ax.plot(records["stamp"], records["true_vy"], "k--", lw=1, label="true vy")
                    hit = records["matched"]
                    marker = "o" if label == TARGET_CONFIG else "x"
                    ax.plot(records["stamp"][hit], records["estimate_vx"][hit], marker, ms=2.5, color=f"C{2 * k}", label=f"{label} vx")
                    ax.plot(records["stamp"][hit], records["estimate_vy"][hit], marker, ms=2.5, color=f"C{2 * k + 1}", label=f"{label} vy")
                ax.set_title(f"{case.name}, {stream}", fontsize=9)
                ax.set_ylabel("m/s", fontsize=8)
                ax.tick_params(labelsize=7)
        axes[-1, 0].set_xlabel("time (s)")
        axes[-1, 1].set_xlabel("time (s)")
        axes[0, 1].legend(fontsize=6, ncol=3, loc="best")
        fig.tight_layout()
        path = out / f"detector_velocity_{family}.png"
        fig.savefig(path, dpi=80)
        plt.close(fig)
        written.append(path)
    return written


def plot_summary(report: BenchReport, path: Path) -> Path:
    """Detection rate, false reports, centre and velocity errors per case, per stream and configuration."""
    plt = _pyplot()
    panels = (
        ("detection_rate", "detection rate", 0.95),
        ("false_per_scan", "false reports per scan", 0.05),
        ("position_error_median", "centre error, median (m)", 0.05),
        ("velocity_error_median", "velocity error, median (m/s)", 0.10),
    )
    names = [c.name for c in report.cases]
    index = {(r["case"], r["stream"], r["config"]): r for r in report.rows}
    fig, axes = plt.subplots(1, len(panels), figsize=(15, 0.22 * len(names) + 1.8), sharey=True)
    y = np.arange(len(names))
    markers = {"lidar": "o", "camera": "s", "fused": "^"}
    for ax, (metric, title, target) in zip(axes, panels):
        for k, label in enumerate(report.configs):
            for stream in STREAMS:
                values = np.array([index[(n, stream, label)][metric] for n in names], dtype=float)
                ax.plot(values, y, markers[stream], color=f"C{k}", ms=4, alpha=0.8, mfc="none" if k else None,
                        label=f"{stream}, {label}")
        ax.axvline(target, color="grey", lw=0.8, ls=":")
        ax.set_title(title, fontsize=9)
        ax.tick_params(labelsize=7)
        ax.grid(axis="y", lw=0.3)
        if metric != "detection_rate":
            ax.set_xscale("symlog", linthresh=0.01)
            ax.set_xlim(left=0.0)
    axes[0].set_yticks(y, names)
    axes[0].invert_yaxis()
    axes[-1].legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


def _pyplot():
    """matplotlib's pyplot on the Agg backend (files only, no screen)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


__all__ = [
    "TARGETS", "plot_summary", "plot_velocities", "resource_lines", "summary_lines", "summary_rows",
    "table_lines", "target_failures", "write_csv", "write_json", "write_markdown",
]
