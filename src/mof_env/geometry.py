"""Planar geometry: poses, oriented boxes, and ray casting vectorised over beams x shapes.

Ray casting solves every (beam, shape) pair as one numpy array operation, so
a 360-beam scan against a room and ten moving obstacles costs a few tens of
microseconds instead of one physics-engine query per beam.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

Pose = tuple[float, float, float]
"""(x, y, yaw) of a frame in its parent frame (m, m, rad)."""


def compose(parent: Pose, child: Pose) -> Pose:
    """The pose ``child`` (given in ``parent``'s frame) expressed in ``parent``'s parent frame."""
    x, y, yaw = parent
    c, s = np.cos(yaw), np.sin(yaw)
    return (
        float(x + c * child[0] - s * child[1]),
        float(y + s * child[0] + c * child[1]),
        float(wrap_angle(yaw + child[2])),
    )


def relative(parent: Pose, pose: Pose) -> Pose:
    """``pose`` (in the world) expressed in the frame ``parent`` (also in the world)."""
    dx, dy = pose[0] - parent[0], pose[1] - parent[1]
    c, s = np.cos(parent[2]), np.sin(parent[2])
    return (float(c * dx + s * dy), float(-s * dx + c * dy), float(wrap_angle(pose[2] - parent[2])))


def wrap_angle(angle: float | np.ndarray) -> float | np.ndarray:
    """Angle(s) wrapped to [-pi, pi)."""
    return (angle + np.pi) % (2.0 * np.pi) - np.pi


def to_frame(points: np.ndarray, pose: Pose) -> np.ndarray:
    """World points (K, 2) expressed in the frame at ``pose``."""
    c, s = np.cos(pose[2]), np.sin(pose[2])
    d = points - np.array(pose[:2])
    return np.column_stack((c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]))


def box_corners(centres: np.ndarray, headings: np.ndarray, half_sizes: np.ndarray) -> np.ndarray:
    """Corners (B, 4, 2), counter-clockwise, of boxes with centres (B, 2), yaw (B,), half length/width (B, 2)."""
    signs = np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])
    local = signs[None, :, :] * half_sizes[:, None, :]
    c, s = np.cos(headings)[:, None], np.sin(headings)[:, None]
    x = c * local[:, :, 0] - s * local[:, :, 1] + centres[:, 0:1]
    y = s * local[:, :, 0] + c * local[:, :, 1] + centres[:, 1:2]
    return np.stack((x, y), axis=-1)


@dataclass(frozen=True)
class Segments:
    """Line segments as starts ``a`` (M, 2) and deltas ``d`` (M, 2) (end = a + d)."""

    a: np.ndarray
    d: np.ndarray
    ax: np.ndarray = field(init=False, repr=False)
    ay: np.ndarray = field(init=False, repr=False)
    dx: np.ndarray = field(init=False, repr=False)
    dy: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        # Contiguous coordinate columns: ray casting reads them once per scan.
        for name, values in (("ax", self.a[:, 0]), ("ay", self.a[:, 1]), ("dx", self.d[:, 0]), ("dy", self.d[:, 1])):
            object.__setattr__(self, name, np.ascontiguousarray(values))

    @classmethod
    def from_endpoints(cls, endpoints: np.ndarray) -> Segments:
        """From an (M, 2, 2) array of (start, end) points."""
        endpoints = np.asarray(endpoints, dtype=float).reshape(-1, 2, 2)
        return cls(endpoints[:, 0].copy(), endpoints[:, 1] - endpoints[:, 0])

    def __len__(self) -> int:
        return int(self.a.shape[0])

    def near(self, origin: np.ndarray, reach: float) -> np.ndarray:
        """Indices of segments with some point within ``reach`` of ``origin``."""
        return np.flatnonzero(point_segment_distances(origin[None, :], self)[0] <= reach)


def point_segment_distances(points: np.ndarray, segments: Segments) -> np.ndarray:
    """Distances (P, M) from points (P, 2) to segments."""
    ax, ay = segments.a[:, 0], segments.a[:, 1]
    dx, dy = segments.d[:, 0], segments.d[:, 1]
    wx = points[:, 0:1] - ax
    wy = points[:, 1:2] - ay
    dd = dx * dx + dy * dy
    t = np.clip((wx * dx + wy * dy) / np.where(dd > 0, dd, 1.0), 0.0, 1.0)
    return np.hypot(wx - t * dx, wy - t * dy)


def box_visible_edges(
    origin: np.ndarray, centres: np.ndarray, headings: np.ndarray, half_sizes: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Starts (ax, ay) and deltas (dx, dy), each (2B,), of the two faces of each box turned toward ``origin``.

    A ray's first hit on a box lies on a face whose outside faces the origin,
    and of each pair of opposite faces only the one on the origin's side can.
    Faces come as all x-faces (across the heading), then all y-faces.
    """
    axis = np.exp(1j * headings)
    centre = centres[:, 0] + 1j * centres[:, 1]
    local = (origin[0] + 1j * origin[1] - centre) * axis.conjugate()
    sx = np.where(local.real >= 0, 1.0, -1.0)
    sy = np.where(local.imag >= 0, 1.0, -1.0)
    hl, hw = half_sizes[:, 0], half_sizes[:, 1]
    axes = np.concatenate((axis, axis))
    start = np.concatenate((centre, centre)) + axes * np.concatenate((sx * hl - 1j * hw, -hl + 1j * sy * hw))
    delta = axes * np.concatenate((2j * hw, 2.0 * hl + 0j))
    return start.real, start.imag, delta.real, delta.imag


def ray_segment_ranges(
    origin: np.ndarray, directions: np.ndarray, ax: np.ndarray, ay: np.ndarray, dx: np.ndarray, dy: np.ndarray
) -> np.ndarray:
    """Distances (M, n) along unit rays ``directions`` (2, n) from ``origin`` to segments a + s d, s in [0, 1].

    +inf where a ray misses. Shapes come first so that reducing over them
    (axis 0) runs as whole-row operations. Call under
    ``np.errstate(divide="ignore", invalid="ignore")``: parallel rays divide by zero.
    """
    wx = ax - origin[0]
    wy = ay - origin[1]
    m = len(ax)
    # Both per-pair denominators and s-numerators as one (2M, 2) @ (2, n) product.
    coefficients = np.empty((2 * m, 2))
    coefficients[:m, 0], coefficients[:m, 1] = dy, -dx
    coefficients[m:, 0], coefficients[m:, 1] = -wy, wx
    products = coefficients @ directions
    denom, s_num = products[:m], products[m:]
    t = (wx * dy - wy * dx)[:, None] / denom
    s = s_num / denom
    return np.where((t > 0.0) & (s >= 0.0) & (s <= 1.0), t, np.inf)


def ray_circle_ranges(origin: np.ndarray, directions: np.ndarray, centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Distances (C, n) along unit rays ``directions`` (2, n) from ``origin`` to the first crossing of circles.

    +inf where a ray misses. Call under ``np.errstate(invalid="ignore")``:
    rays missing a circle take a root of a negative number.
    """
    w = centres - origin
    proj = w @ directions
    t = proj - np.sqrt((radii * radii - np.einsum("ij,ij->i", w, w))[:, None] + proj * proj)
    return np.where(t > 0.0, t, np.inf)


__all__ = [
    "Pose",
    "Segments",
    "box_corners",
    "box_visible_edges",
    "compose",
    "point_segment_distances",
    "ray_circle_ranges",
    "ray_segment_ranges",
    "relative",
    "to_frame",
    "wrap_angle",
]
