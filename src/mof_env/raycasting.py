"""Casting a fan of rays against the static map and the moving shapes, all beams x shapes at once."""

from __future__ import annotations

import numpy as np

from mof_env.geometry import Pose, box_visible_edges, ray_circle_ranges, ray_segment_ranges
from mof_env.maps import StaticMap
from mof_env.obstacles import DynamicShapes


class RayCaster:
    """Ranges along fixed beam angles (rad, in the sensor frame) from a sensor pose in the map.

    Walls, map polygons and the visible faces of moving boxes go through one
    beams x segments computation, moving circles through one beams x circles
    computation. In large maps, segments farther than ``reach`` are skipped first.
    """

    CULL_ABOVE = 64
    """Below this many map segments, culling by distance costs more than it saves."""

    def __init__(self, static_map: StaticMap, angles: np.ndarray, reach: float) -> None:
        self.segments = static_map.segments
        self.unit = np.vstack((np.cos(angles), np.sin(angles)))
        self.reach = reach
        self.n = len(angles)

    def directions(self, yaw: float) -> np.ndarray:
        """Beam unit vectors (2, n) in the map frame for a sensor at ``yaw``."""
        c, s = np.cos(yaw), np.sin(yaw)
        return np.array(((c, -s), (s, c))) @ self.unit

    def cast(
        self, pose: Pose, shapes: DynamicShapes, *, with_ids: bool = False
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """Per beam: distance to the static map, distance to the moving shapes, and (``with_ids``) the obstacle hit.

        Distances are +inf where a beam hits nothing; the obstacle index is -1 then.
        """
        origin = np.array(pose[:2])
        directions = self.directions(pose[2])
        seg = self.segments
        ax, ay, dx, dy = seg.ax, seg.ay, seg.dx, seg.dy
        if len(seg) > self.CULL_ABOVE:
            near = seg.near(origin, self.reach)
            ax, ay, dx, dy = ax[near], ay[near], dx[near], dy[near]
        n_static = len(ax)
        n_boxes = len(shapes.box_ids)
        if n_boxes:
            faces = box_visible_edges(origin, shapes.box_centres, shapes.box_headings, shapes.box_half_sizes)
            ax, ay, dx, dy = (np.concatenate((mine, box)) for mine, box in zip((ax, ay, dx, dy), faces))
        with np.errstate(divide="ignore", invalid="ignore"):
            hits = ray_segment_ranges(origin, directions, ax, ay, dx, dy)
            circles = (
                ray_circle_ranges(origin, directions, shapes.circle_centres, shapes.circle_radii)
                if len(shapes.circle_ids) else None
            )
        static = hits[:n_static].min(axis=0) if n_static else np.full(self.n, np.inf)
        parts = ([hits[n_static:]] if n_boxes else []) + ([circles] if circles is not None else [])
        if not parts:
            return static, np.full(self.n, np.inf), (np.full(self.n, -1) if with_ids else None)
        if not with_ids:
            nearest = [part.min(axis=0) for part in parts]
            return static, nearest[0] if len(nearest) == 1 else np.minimum(nearest[0], nearest[1]), None
        moving = parts[0] if len(parts) == 1 else np.concatenate(parts)
        row = moving.argmin(axis=0)
        dynamic = moving[row, np.arange(self.n)]
        ids = np.concatenate((np.tile(shapes.box_ids, 2), shapes.circle_ids))[row]
        return static, dynamic, np.where(np.isfinite(dynamic), ids, -1)


__all__ = ["RayCaster"]
