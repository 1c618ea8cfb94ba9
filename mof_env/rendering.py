"""Drawing an episode with pygame: map, obstacles (truth), lidar returns, detections, goal and path.

Detected objects are filled orange dots with a velocity arrow one second
long and a line across them as wide as the detector saw them; true
obstacles are blue outlines, a person's torso an outline and its legs blue
dots. With a ``title``, a frame also carries a
header (the title and the frame's simulated time), a legend of the colours
and a scale bar in metres.
"""

from __future__ import annotations

import math
import os
from typing import Any, Callable

import numpy as np

from mof_env.geometry import compose

Bounds = tuple[float, float, float, float]
"""(xmin, ymin, xmax, ymax) in ``map`` (m)."""

_BACKGROUND = (250, 250, 248)
_WALL = (40, 40, 40)
_POLYGON = (150, 150, 150)
_TRUTH = (40, 90, 200)
_SCAN = (220, 30, 30)
_DETECTED = (245, 140, 20)
_ROBOT = (30, 150, 60)
_GOAL = (200, 30, 160)
_PATH = (120, 190, 130)
_TEXT = (30, 30, 30)

HEADER = 26
"""Height (px) of an annotated frame's header: title and time."""
FOOTER = 44
"""Height (px) of an annotated frame's legend: two rows."""
MAX_ASPECT = 1.25
"""An annotated frame's map area is at most this many times as tall as it is wide."""
LEGEND = {
    "true obstacles": _TRUTH, "lidar returns": _SCAN, "detected, 1 s velocity": _DETECTED,
    "robot": _ROBOT, "robot's path": _PATH, "goal": _GOAL,
}
"""The legend's entries, in order, and their colours (RGB)."""
SCALE_STEPS = (0.5, 1.0, 2.0, 5.0, 10.0, 20.0)
"""Lengths (m) a scale bar may take: the longest within a fifth of the view's width."""


class Renderer:
    """Turns frame dicts from the environment into images (``rgb_array``) or a window (``human``).

    ``size``: the image's width (px). ``view``: the part of the map shown,
    the same for every frame (default: each frame's whole map). Without a
    ``title`` the image is square; with one it has a header, a legend and a
    scale bar, and is as tall as the view needs (at most
    :data:`MAX_ASPECT` times ``size`` for the map, plus the bands).
    """

    def __init__(self, size: int, mode: str, fps: int, view: Bounds | None = None, title: str | None = None) -> None:
        os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
        import pygame

        if view is not None and not (view[2] > view[0] and view[3] > view[1]):
            raise ValueError(f"view must be (xmin, ymin, xmax, ymax) with max > min, got {view}")
        self.pygame = pygame
        self.size = size
        self.mode = mode
        self.fps = fps
        self.view = view
        self.title = title
        self.window: Any = None
        self.clock: Any = None
        self.font: Any = None
        if title is not None:
            pygame.font.init()
            self.font = pygame.font.Font(None, 18)
        self.surface: Any = None

    def _layout(self, bounds: Bounds) -> tuple[float, np.ndarray, tuple[int, int, int, int], tuple[int, int]]:
        """Pixels per metre, the view's centre, the map area (left, top, width, height) and the image size."""
        xmin, ymin, xmax, ymax = bounds
        centre = np.array([(xmin + xmax) / 2, (ymin + ymax) / 2])
        if self.title is None:
            scale = self.size / (max(xmax - xmin, ymax - ymin) * 1.04)
            return scale, centre, (0, 0, self.size, self.size), (self.size, self.size)
        span_x, span_y = (xmax - xmin) * 1.04, (ymax - ymin) * 1.04
        scale = min(self.size / span_x, MAX_ASPECT * self.size / span_y)
        height = math.ceil(span_y * scale)
        return scale, centre, (0, HEADER, self.size, height), (self.size, HEADER + height + FOOTER)

    def draw(self, frame: dict[str, Any]) -> np.ndarray | None:
        """Draw one frame; the image as an (H, W, 3) uint8 array in ``rgb_array`` mode."""
        pg = self.pygame
        static_map = frame["map"]
        scale, centre, area, image_size = self._layout(self.view or static_map.bounds)
        middle = np.array([area[0] + area[2] / 2, area[1] + area[3] / 2])

        def px(points: np.ndarray) -> np.ndarray:
            p = (np.atleast_2d(points) - centre) * scale
            return np.column_stack((middle[0] + p[:, 0], middle[1] - p[:, 1]))

        if self.surface is None or self.surface.get_size() != image_size:
            self.surface = pg.Surface(image_size)
        s = self.surface
        s.fill(_BACKGROUND)
        s.set_clip(pg.Rect(area))
        self._draw_scene(s, frame, px, scale)
        s.set_clip(None)
        if self.title is not None:
            self._draw_annotations(s, frame, area, scale)
        if self.mode == "human":
            return self._show()
        return np.transpose(np.array(pg.surfarray.pixels3d(s)), (1, 0, 2)).copy()

    def _draw_scene(self, s: Any, frame: dict[str, Any], px: Callable[[np.ndarray], np.ndarray], scale: float) -> None:
        pg = self.pygame
        static_map = frame["map"]
        for polygon in static_map.polygons:
            pg.draw.polygon(s, _POLYGON, px(polygon).tolist())
        for a, b in static_map.walls:
            pg.draw.line(s, _WALL, *px(np.array([a, b])).tolist(), 3)
        if len(frame["path"]) > 1:
            pg.draw.lines(s, _PATH, False, px(np.array(frame["path"])).tolist(), 2)
        shapes = frame["shapes"]
        for c, r in zip(px(shapes.circle_centres).tolist() if len(shapes.circle_ids) else [], shapes.circle_radii):
            pg.draw.circle(s, _TRUTH, c, max(2, int(r * scale)), 2)
        for corners in shapes.box_corners():
            pg.draw.polygon(s, _TRUTH, px(corners).tolist(), 2)
        if shapes.has_legs:
            for c, r in zip(px(shapes.leg_centres).tolist(), shapes.leg_radii.tolist()):
                pg.draw.circle(s, _TRUTH, c, max(2, int(r * scale)))
        scan = frame["scan"]
        if scan is not None:
            angles = scan.angle_min + scan.angle_increment * np.arange(len(scan.ranges)) + scan.pose[2]
            with np.errstate(invalid="ignore"):  # invalid beams (NaN, 0, past range_max) are no returns
                hit = (scan.ranges >= scan.range_min) & (scan.ranges <= scan.range_max)
            points = np.column_stack((np.cos(angles[hit]), np.sin(angles[hit]))) * scan.ranges[hit, None]
            for p in px(points + np.array(scan.pose[:2])).tolist():
                s.fill(_SCAN, (int(p[0]) - 1, int(p[1]) - 1, 3, 3))
        self._draw_detections(s, frame["detections"], px, scale)
        goal = px(np.array(frame["goal"]))[0].tolist()
        pg.draw.circle(s, _GOAL, goal, max(4, int(0.2 * scale)), 3)
        pose = frame["robot_pose"]
        robot = px(np.array(pose[:2]))[0].tolist()
        pg.draw.circle(s, _ROBOT, robot, max(3, int(frame["robot_radius"] * scale)))
        nose = compose(pose, (frame["robot_radius"] * 1.5, 0.0, 0.0))
        pg.draw.line(s, _WALL, robot, px(np.array(nose[:2]))[0].tolist(), 2)

    def _draw_detections(self, s: Any, detections: Any, px: Any, scale: float) -> None:
        pg = self.pygame
        for p, v, w in zip(detections.positions, detections.velocities, detections.seen_width):
            centre = px(p)[0].tolist()
            pg.draw.circle(s, _DETECTED, centre, max(3, int(0.12 * scale)))
            pg.draw.line(s, _DETECTED, centre, px(p + v)[0].tolist(), 3)
            speed = float(np.hypot(*v))
            across = np.array([-v[1], v[0]]) / speed if speed > 0 else np.array([0.0, 1.0])
            ends = px(np.array([p - across * w / 2, p + across * w / 2])).tolist()
            pg.draw.line(s, _DETECTED, ends[0], ends[1], 2)

    def _draw_annotations(self, s: Any, frame: dict[str, Any], area: tuple[int, int, int, int], scale: float) -> None:
        """Header (title, scale bar, time), a frame round the map and the legend below it."""
        pg = self.pygame
        left, top, width, height = area
        self._text(s, str(self.title), (8, 6))
        right = self.size - 8
        if "time" in frame:
            label = self.font.render(f"t = {frame['time']:5.1f} s", False, _TEXT)
            right -= label.get_width()
            s.blit(label, (right, 6))
            right -= 24
        metres = max([m for m in SCALE_STEPS if m * scale <= width / 5] or SCALE_STEPS[:1])
        bar, y = round(metres * scale), HEADER // 2 + 3
        pg.draw.lines(s, _TEXT, False, [(right - bar, y - 5), (right - bar, y), (right, y), (right, y - 5)], 2)
        label = self.font.render(f"{metres:g} m", False, _TEXT)
        s.blit(label, (right - bar - 6 - label.get_width(), 6))
        pg.draw.rect(s, _POLYGON, (left, top, width, height), 1)
        column = self.size // 3
        for k, name in enumerate(LEGEND):
            x, y = 8 + column * (k % 3), top + height + 8 + 18 * (k // 3)
            self._legend_mark(s, name, (x + 8, y + 6))
            self._text(s, name, (x + 20, y))

    def _legend_mark(self, s: Any, name: str, at: tuple[int, int]) -> None:
        pg = self.pygame
        x, y = at
        if name == "true obstacles":
            pg.draw.circle(s, _TRUTH, at, 6, 2)
        elif name == "lidar returns":
            for dx in (-5, 0, 5):
                s.fill(_SCAN, (x + dx - 1, y - 1, 3, 3))
        elif name == "detected, 1 s velocity":
            pg.draw.circle(s, _DETECTED, (x - 3, y), 4)
            pg.draw.line(s, _DETECTED, (x - 3, y), (x + 8, y - 4), 3)
        elif name == "robot":
            pg.draw.circle(s, _ROBOT, at, 6)
        elif name == "robot's path":
            pg.draw.line(s, _PATH, (x - 7, y + 2), (x + 7, y - 2), 2)
        else:
            pg.draw.circle(s, _GOAL, at, 6, 2)

    def _text(self, s: Any, text: str, at: tuple[int, int]) -> None:
        s.blit(self.font.render(text, False, _TEXT), at)

    def _show(self) -> None:
        pg = self.pygame
        if self.window is None:
            pg.display.init()  # video only: initialising audio is slow and noisy on headless machines
            self.window = pg.display.set_mode(self.surface.get_size())
            pg.display.set_caption(self.title or "mof_env")
            self.clock = pg.time.Clock()
        pg.event.pump()
        self.window.blit(self.surface, (0, 0))
        pg.display.flip()
        self.clock.tick(self.fps)

    def close(self) -> None:
        if self.window is not None:
            self.pygame.display.quit()
            self.window = None


__all__ = ["Bounds", "LEGEND", "Renderer"]
