"""Casting a fan of rays against the static map and the moving shapes, all beams x shapes at once.

Two paths compute the same ranges bit for bit: with numba installed, one
compiled loop over beams and shapes (:func:`cast_loop`); without it,
whole-array numpy operations (:func:`cast_arrays`). Both evaluate the same
expressions in the same order (products and sums, no fused operations), so an
episode does not depend on whether numba is there.

:func:`cast_batch` casts the fans of many casters (one per world of a vector
environment) in one compiled call; each caster's next :meth:`RayCaster.cast`
from the same pose among the same shapes (the same objects, or equal
geometry) then returns its share, bit for bit what it would have computed
itself.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from detector.compile import COMPILED, njit
from mof_env.geometry import Pose, box_faces_toward, ray_circle_ranges, ray_segment_ranges
from mof_env.maps import StaticMap
from mof_env.obstacles import DynamicShapes


class RayCaster:
    """Ranges along fixed beam angles (rad, in the sensor frame) from a sensor pose in the map.

    Walls, map polygons and the visible faces of moving boxes are segments,
    moving circles are circles; every beam meets every shape at once. In
    large maps, segments farther than ``reach`` are skipped first.
    """

    CULL_ABOVE = 64
    """Below this many map segments, culling by distance costs more than it saves."""

    def __init__(self, static_map: StaticMap, angles: np.ndarray, reach: float) -> None:
        self.segments = static_map.segments
        self.unit = np.ascontiguousarray(np.vstack((np.cos(angles), np.sin(angles))))
        self.reach = reach
        self.n = len(angles)
        self._precast: _Precast | None = None
        """A result of :func:`cast_batch` for the next :meth:`cast` (if from the same pose among the same shapes)."""

    def directions(self, yaw: float) -> np.ndarray:
        """Beam unit vectors (2, n) in the map frame for a sensor at ``yaw``."""
        return _rotated(self.unit, math.cos(yaw), math.sin(yaw))

    def cast(
        self, pose: Pose, shapes: DynamicShapes, *, with_ids: bool = False
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """Per beam: distance to the static map, distance to the moving shapes, and (``with_ids``) the obstacle hit.

        Distances are +inf where a beam hits nothing; the obstacle index is -1 then.
        """
        precast, self._precast = self._precast, None
        if precast is not None and precast.matches(pose, shapes):
            return precast.static, precast.dynamic, precast.ids(shapes) if with_ids else None
        args = self.arguments(pose, shapes)
        if COMPILED:
            static, dynamic, ids = cast_loop(*args)  # the loop finds the ids at no extra cost
            return static, dynamic, ids if with_ids else None
        return cast_arrays(*args, with_ids=with_ids)

    def arguments(self, pose: Pose, shapes: DynamicShapes) -> tuple:
        """The arguments of :func:`cast_loop` / :func:`cast_arrays` for a sensor at ``pose`` among ``shapes``."""
        seg = self.segments
        walls = (seg.ax, seg.ay, seg.dx, seg.dy)
        if len(seg) > self.CULL_ABOVE:
            near = seg.near(np.array(pose[:2]), self.reach)
            walls = tuple(column[near] for column in walls)
        headings = shapes.box_headings
        box_cos, box_sin = (np.cos(headings), np.sin(headings)) if headings.shape[0] else (headings, headings)
        return (
            float(pose[0]), float(pose[1]), math.cos(pose[2]), math.sin(pose[2]), self.unit, *walls,
            shapes.box_centres, box_cos, box_sin, shapes.box_half_sizes,
            np.asarray(shapes.box_ids, dtype=np.intp), shapes.circle_centres, shapes.circle_radii,
            np.asarray(shapes.circle_ids, dtype=np.intp),
        )


@dataclass(frozen=True, eq=False)
class _Precast:
    """A fan cast by :func:`cast_batch`: ranges and, per beam, the index of the shape hit (boxes, then circles)."""

    pose: Pose
    shapes: DynamicShapes
    static: np.ndarray
    dynamic: np.ndarray
    hit: np.ndarray

    def matches(self, pose: Pose, shapes: DynamicShapes) -> bool:
        """Whether a cast from ``pose`` among ``shapes`` is this one (same objects, or equal values)."""
        if tuple(pose) != tuple(self.pose):
            return False
        if shapes is self.shapes:
            return True
        mine = self.shapes
        for name in _GEOMETRY:
            a, b = getattr(mine, name), getattr(shapes, name)
            if a is not b and not np.array_equal(a, b):
                return False
        return True

    def ids(self, shapes: DynamicShapes) -> np.ndarray:
        """The obstacle ids of ``shapes`` hit per beam (-1: none)."""
        ids = np.concatenate((np.asarray(shapes.box_ids, dtype=np.intp), np.asarray(shapes.circle_ids, dtype=np.intp)))
        return np.where(self.hit >= 0, ids[np.maximum(self.hit, 0)] if ids.shape[0] else -1, -1)


_GEOMETRY = ("circle_centres", "circle_radii", "box_centres", "box_headings", "box_half_sizes")
"""The fields of :class:`DynamicShapes` a cast's ranges depend on."""


def cast_batch(requests: list[tuple[RayCaster, Pose, DynamicShapes]]) -> None:
    """Cast the fans of all ``requests`` (caster, sensor pose, shapes) at once; each caster keeps its result.

    The caster's next ``cast`` from an equal pose among the same (or equal)
    shapes returns it; any other call casts afresh, so a request that is not
    the caster's next cast costs time, never a wrong range. One compiled call
    when numba is there and the casters share their beams, else a cast each.
    """
    if not requests:
        return
    unit = requests[0][0].unit
    columns = []
    for caster, pose, shapes in requests:
        args = list(caster.arguments(pose, shapes))
        n_boxes = args[10].shape[0]
        args[13] = np.arange(n_boxes, dtype=np.intp)  # ids: shape indices, read back through the caller's shapes
        args[16] = np.arange(n_boxes, n_boxes + args[15].shape[0], dtype=np.intp)
        columns.append(args)
    shared = COMPILED and all(caster.unit.shape == unit.shape and np.array_equal(caster.unit, unit)
                              for caster, _, _ in requests)
    if shared:
        sensors = np.array([args[:4] for args in columns])
        walls, boxes, circles = (np.concatenate(([0], np.cumsum([len(args[k]) for args in columns]))).astype(np.intp)
                                 for k in (5, 10, 15))
        stacked = [np.concatenate([args[k] for args in columns]) for k in range(5, 17)]
        static, dynamic, hit = cast_batch_loop(sensors, unit, walls, *stacked[:4], boxes, *stacked[4:9], circles,
                                               *stacked[9:])
        results = [(static[r], dynamic[r], hit[r]) for r in range(len(requests))]
    else:
        results = [cast_loop(*args) if COMPILED else cast_arrays(*args, with_ids=True) for args in columns]
    for (caster, pose, shapes), (static_r, dynamic_r, hit_r) in zip(requests, results):
        caster._precast = _Precast(pose, shapes, static_r, dynamic_r, hit_r)  # type: ignore[arg-type]


def _rotated(unit: np.ndarray, c: float, s: float) -> np.ndarray:
    """``unit`` (2, n) rotated by the angle of cosine ``c`` and sine ``s``."""
    cu, su = c * unit, s * unit
    out = np.empty_like(unit)
    np.subtract(cu[0], su[1], out=out[0])
    np.add(su[0], cu[1], out=out[1])  # = s * unit[0] + c * unit[1], the loop's order
    return out


def cast_arrays(
    ox: float, oy: float, c: float, s: float, unit: np.ndarray,
    ax: np.ndarray, ay: np.ndarray, dx: np.ndarray, dy: np.ndarray,
    box_centres: np.ndarray, box_cos: np.ndarray, box_sin: np.ndarray, box_half_sizes: np.ndarray,
    box_ids: np.ndarray, circle_centres: np.ndarray, circle_radii: np.ndarray, circle_ids: np.ndarray,
    *, with_ids: bool = True,
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Static ranges, moving ranges and (``with_ids``, else None) obstacle ids per beam, with whole-array operations.

    The sensor sits at (``ox``, ``oy``) with heading cosine ``c`` and sine
    ``s``; ``unit`` holds the beams in the sensor frame; walls are segments
    (ax, ay) + [0, 1] (dx, dy); boxes and circles as in :class:`DynamicShapes`,
    box headings given by their cosines and sines.
    """
    n = unit.shape[1]
    origin = np.array((ox, oy))
    directions = _rotated(unit, c, s)
    n_walls = len(ax)
    faces = box_faces_toward(origin, box_centres, box_cos, box_sin, box_half_sizes)
    # Walls and box faces in one computation: at a few shapes, the number of array operations is the cost.
    segments = (np.concatenate((wall, face)) for wall, face in zip((ax, ay, dx, dy), faces))
    with np.errstate(divide="ignore", invalid="ignore"):
        hits = ray_segment_ranges(origin, directions, *segments)
        moving = np.concatenate((hits[n_walls:], ray_circle_ranges(origin, directions, circle_centres, circle_radii)))
    static = hits[:n_walls].min(axis=0, initial=np.inf)
    if moving.shape[0] == 0:
        return static, np.full(n, np.inf), np.full(n, -1, dtype=np.intp) if with_ids else None
    if not with_ids:
        return static, moving.min(axis=0), None
    row = moving.argmin(axis=0)
    dynamic = moving[row, np.arange(n)]
    ids = np.concatenate((box_ids, box_ids, circle_ids))[row]
    return static, dynamic, np.where(np.isfinite(dynamic), ids, -1)


@njit
def _cast_into(
    ox: float, oy: float, c: float, s: float, unit: np.ndarray,
    ax: np.ndarray, ay: np.ndarray, dx: np.ndarray, dy: np.ndarray,
    box_centres: np.ndarray, box_cos: np.ndarray, box_sin: np.ndarray, box_half_sizes: np.ndarray,
    box_ids: np.ndarray, circle_centres: np.ndarray, circle_radii: np.ndarray, circle_ids: np.ndarray,
    static: np.ndarray, dynamic: np.ndarray, ids: np.ndarray,
) -> None:
    """:func:`cast_arrays` as one loop over beams and shapes, into ``static``, ``dynamic`` and ``ids`` (n,)."""
    n, n_walls, n_boxes, n_circles = unit.shape[1], ax.shape[0], box_cos.shape[0], circle_radii.shape[0]
    # Per-shape terms that do not depend on the beam, as in the array version.
    n_faces = 2 * n_boxes
    fx, fy, fdx, fdy = np.empty(n_faces), np.empty(n_faces), np.empty(n_faces), np.empty(n_faces)
    for k in range(n_boxes):
        cx, cy, bc, bs = box_centres[k, 0], box_centres[k, 1], box_cos[k], box_sin[k]
        hl, hw = box_half_sizes[k, 0], box_half_sizes[k, 1]
        sx = 1.0 if (ox - cx) * bc + (oy - cy) * bs >= 0 else -1.0
        sy = 1.0 if (oy - cy) * bc - (ox - cx) * bs >= 0 else -1.0
        fx[k], fy[k] = cx + sx * hl * bc + hw * bs, cy + sx * hl * bs - hw * bc
        fdx[k], fdy[k] = -2.0 * hw * bs, 2.0 * hw * bc
        j = n_boxes + k
        fx[j], fy[j] = cx - hl * bc - sy * hw * bs, cy - hl * bs + sy * hw * bc
        fdx[j], fdy[j] = 2.0 * hl * bc, 2.0 * hl * bs
    wall_wx, wall_wy = ax - ox, ay - oy
    wall_cross = wall_wx * dy - wall_wy * dx
    face_wx, face_wy = fx - ox, fy - oy
    face_cross = face_wx * fdy - face_wy * fdx
    circle_wx, circle_wy = circle_centres[:, 0] - ox, circle_centres[:, 1] - oy
    circle_c = circle_radii * circle_radii - (circle_wx * circle_wx + circle_wy * circle_wy)
    for i in range(n):
        ids[i] = -1
        ex = c * unit[0, i] - s * unit[1, i]
        ey = s * unit[0, i] + c * unit[1, i]
        best = np.inf
        for k in range(n_walls):
            t = _segment_range(ex, ey, wall_wx[k], wall_wy[k], dx[k], dy[k], wall_cross[k])
            if t < best:
                best = t
        static[i] = best
        best = np.inf
        for k in range(n_faces):
            t = _segment_range(ex, ey, face_wx[k], face_wy[k], fdx[k], fdy[k], face_cross[k])
            if t < best:
                best, ids[i] = t, box_ids[k % n_boxes]
        for k in range(n_circles):
            proj = circle_wx[k] * ex + circle_wy[k] * ey
            discriminant = circle_c[k] + proj * proj
            if proj > 0.0 and discriminant >= 0.0:  # t = proj - sqrt(...) > 0 needs proj > 0
                t = proj - math.sqrt(discriminant)
                if 0.0 < t < best:
                    best, ids[i] = t, circle_ids[k]
        dynamic[i] = best


@njit
def cast_loop(
    ox: float, oy: float, c: float, s: float, unit: np.ndarray,
    ax: np.ndarray, ay: np.ndarray, dx: np.ndarray, dy: np.ndarray,
    box_centres: np.ndarray, box_cos: np.ndarray, box_sin: np.ndarray, box_half_sizes: np.ndarray,
    box_ids: np.ndarray, circle_centres: np.ndarray, circle_radii: np.ndarray, circle_ids: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`cast_arrays` as one loop over beams and shapes (what numba compiles)."""
    n = unit.shape[1]
    static, dynamic, ids = np.empty(n), np.empty(n), np.empty(n, dtype=np.intp)
    _cast_into(ox, oy, c, s, unit, ax, ay, dx, dy, box_centres, box_cos, box_sin, box_half_sizes, box_ids,
               circle_centres, circle_radii, circle_ids, static, dynamic, ids)
    return static, dynamic, ids


@njit
def cast_batch_loop(
    sensors: np.ndarray, unit: np.ndarray, walls: np.ndarray, ax: np.ndarray, ay: np.ndarray, dx: np.ndarray,
    dy: np.ndarray, boxes: np.ndarray, box_centres: np.ndarray, box_cos: np.ndarray, box_sin: np.ndarray,
    box_half_sizes: np.ndarray, box_ids: np.ndarray, circles: np.ndarray, circle_centres: np.ndarray,
    circle_radii: np.ndarray, circle_ids: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`cast_loop` for R sensors at once: static, moving ranges and ids (R, n).

    ``sensors`` (R, 4) holds each sensor's x, y, heading cosine and sine;
    sensor ``r`` meets the walls ``walls[r]:walls[r + 1]`` of the concatenated
    wall columns, and likewise the boxes and circles (offsets of length R + 1).
    """
    r_count, n = sensors.shape[0], unit.shape[1]
    static, dynamic = np.empty((r_count, n)), np.empty((r_count, n))
    ids = np.empty((r_count, n), dtype=np.intp)
    for r in range(r_count):
        w0, w1, b0, b1, c0, c1 = walls[r], walls[r + 1], boxes[r], boxes[r + 1], circles[r], circles[r + 1]
        _cast_into(
            sensors[r, 0], sensors[r, 1], sensors[r, 2], sensors[r, 3], unit,
            ax[w0:w1], ay[w0:w1], dx[w0:w1], dy[w0:w1], box_centres[b0:b1], box_cos[b0:b1], box_sin[b0:b1],
            box_half_sizes[b0:b1], box_ids[b0:b1], circle_centres[c0:c1], circle_radii[c0:c1], circle_ids[c0:c1],
            static[r], dynamic[r], ids[r],
        )
    return static, dynamic, ids


@njit
def _segment_range(ex: float, ey: float, wx: float, wy: float, dx: float, dy: float, cross: float) -> float:
    """Distance along the unit ray (ex, ey) to the segment w + [0, 1] d (relative to the ray's origin), or +inf."""
    denom = dy * ex - dx * ey
    s_num = wx * ey - wy * ex
    # Divide only when needed: these tests reject just the pairs the divisions would reject (t <= 0,
    # s > 2 or s < -1), so the result stays that of the array version. Parallel rays (denom 0) miss there too.
    if denom > 0.0:
        if cross <= 0.0 or s_num > 2.0 * denom or s_num < -denom:
            return np.inf
    elif denom < 0.0:
        if cross >= 0.0 or s_num < 2.0 * denom or s_num > -denom:
            return np.inf
    else:
        return np.inf
    t = cross / denom
    s = s_num / denom
    return t if t > 0.0 and 0.0 <= s <= 1.0 else np.inf


__all__ = ["RayCaster", "cast_arrays", "cast_batch", "cast_batch_loop", "cast_loop"]
