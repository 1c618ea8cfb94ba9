"""Speed of projecting depth-camera point clouds to the 2D polar scan a bank reads.

Clouds of random points in a depth camera's frustum (87 x 58 degrees, depth
0.3-6 m, 5 % invalid NaN points, optical frame) with a fixed seed, projected
onto 360 bins over 180 degrees with and without a voxel leaf, each bin
reporting its closest range or (``surface_depth`` 0.3 m) the mean range of
its nearest surface. Each row gives the median and 90th percentile of
``CloudProjection.project`` and, measured in the same run, a baseline: the
straightforward vectorisation of the closest range (float64, one pass, every
voxel repeated over each of its bins, then ``np.minimum.at``). Closest ranges
must equal the baseline's. One process, one core.

    python benchmarks/bench_pointcloud.py [--runs 30]
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from typing import Callable

import numpy as np

from detector.pointcloud import CloudProjection, points_from_pointcloud2

TARGET_MS = 5.0
"""Projection of 300,000 points."""
SIZES = (100_000, 300_000)
LEAVES = (0.0, 0.05)
SURFACE_DEPTHS = (0.0, 0.3)
SEED = 20240611


def frustum_cloud(n: int, rng: np.random.Generator) -> np.ndarray:
    """(n, 3) points in a camera optical frame (z forward, x right, y down)."""
    half_w, half_h = math.radians(87) / 2, math.radians(58) / 2
    u = np.tan(rng.uniform(-half_w, half_w, n))
    v = np.tan(rng.uniform(-half_h, half_h, n))
    depth = rng.uniform(0.3, 6.0, n)
    points = np.column_stack([u * depth, v * depth, depth])
    points[rng.random(n) < 0.05] = np.nan
    return points


def baseline_projection(projection: CloudProjection, points: np.ndarray) -> np.ndarray:
    """The straightforward version: each voxel's corner angles, np.repeat over its bins, np.minimum.at."""
    x, y, z = points[:, 2], -points[:, 0], -points[:, 1]
    r = np.hypot(x, y)
    with np.errstate(invalid="ignore"):
        keep = (z >= projection.z_min) & (z <= projection.z_max) & (r > projection.range_min)
    x, y, r = x[keep], y[keep], r[keep]
    centre = np.arctan2(y, x)
    h = projection.leaf / 2
    if h > 0:
        corners = [np.arctan2(y + dy, x + dx) - centre for dx in (-h, h) for dy in (-h, h)]
        relative = np.angle(np.exp(1j * np.array(corners)))
        low, high = centre + relative.min(axis=0), centre + relative.max(axis=0)
    else:
        low = high = centre
    da = projection.angle_increment
    first = np.floor((low + projection.fov / 2) / da).astype(np.intp)
    last = np.floor((high + projection.fov / 2) / da).astype(np.intp)
    first, last = np.maximum(first, 0), np.minimum(last, projection.n_bins - 1)
    seen = first <= last
    first, count, r = first[seen], (last - first + 1)[seen], r[seen]
    starts = np.cumsum(count) - count
    bins = np.repeat(first - starts, count) + np.arange(count.sum())
    out = np.full(projection.n_bins, np.inf)
    np.minimum.at(out, bins, np.repeat(r, count))
    return out


def pointcloud2_record(points: np.ndarray) -> object:
    """A PointCloud2-like record of float32 x, y, z and rgb (point_step 16), one row."""
    from types import SimpleNamespace

    packed = np.zeros((points.shape[0], 4), dtype="<f4")
    packed[:, :3] = points
    fields = [SimpleNamespace(name=k, offset=4 * i, datatype=7, count=1) for i, k in enumerate("xyzr")]
    return SimpleNamespace(
        fields=fields, point_step=16, row_step=16 * points.shape[0], width=points.shape[0], height=1,
        is_bigendian=False, data=packed.view(np.uint8).reshape(-1),
    )


def timings(fn: Callable[[], object], runs: int) -> tuple[float, float]:
    """Median and 90th percentile (ms) of ``runs`` calls, after one warm-up call."""
    fn()
    seconds = []
    for _ in range(runs):
        started = time.perf_counter()
        fn()
        seconds.append(time.perf_counter() - started)
    ms = np.array(seconds) * 1e3
    return statistics.median(ms), float(np.percentile(ms, 90))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=30, help="timed calls per row (at least 20)")
    args = parser.parse_args()
    if args.runs < 20:
        raise SystemExit("--runs must be at least 20")
    rng = np.random.default_rng(SEED)
    clouds = {n: frustum_cloud(n, rng) for n in SIZES}

    print(f"CloudProjection.project: optical frame, 360 bins over 180 deg, height band [-0.3, 1.2] m; "
          f"{args.runs} runs per row, numpy {np.__version__}\n")
    header = ("points", "leaf (m)", "bin range", "median ms", "p90 ms", "Mpoints/s", "baseline ms", "speed-up", "target")
    print("| " + " | ".join(header) + " |")
    print("|" + "|".join("-" * (len(h) + 2) for h in header) + "|")
    for n, points in clouds.items():
        for leaf in LEAVES:
            for depth in SURFACE_DEPTHS:
                projection = CloudProjection(z_min=-0.3, z_max=1.2, leaf=leaf, optical=True, surface_depth=depth)
                fast = projection.project(points)
                if depth == 0 and not np.allclose(fast, baseline_projection(projection, points), rtol=1e-5):
                    raise SystemExit(f"projection and baseline disagree for {n} points, leaf {leaf}")
                med, p90 = timings(lambda: projection.project(points), args.runs)
                base, _ = timings(lambda: baseline_projection(projection, points), args.runs)
                target = f"<= {TARGET_MS:.0f} ms {'yes' if med <= TARGET_MS else 'NO'}" if n == 300_000 else ""
                kind = "closest" if depth == 0 else f"surface {depth:.1f} m"
                print(f"| {n:>6,} | {leaf:>8.2f} | {kind:>13} | {med:>9.2f} | {p90:>6.2f} | {n / med / 1e3:>9.0f} "
                      f"| {base:>11.2f} | {base / med:>7.1f}x | {target:>6} |")

    record = pointcloud2_record(clouds[300_000])
    med, p90 = timings(lambda: points_from_pointcloud2(record), args.runs)
    print(f"\npoints_from_pointcloud2, 300,000 points (float32 x y z rgb): "
          f"median {med:.2f} ms, p90 {p90:.2f} ms")


if __name__ == "__main__":
    main()
