"""A tf tree in the plane: the transforms of a recording's ``/tf`` and ``/tf_static``, looked up at any stamp.

Each frame has one parent. A dynamic edge (odometry, localisation) keeps
every transform it was given and is interpolated between them (linearly in
x and y, along the shorter way in yaw); a static edge (a sensor's mount)
holds one. Poses are ``(x, y, yaw)`` (m, m, rad): a transform is projected
to the plane by keeping its translation's x and y and its rotation's yaw.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field
from typing import Any

from detector.frames import Pose2D
from detector.validation import check_number


class TransformError(ValueError):
    """A pose the tree cannot give: an unknown frame, frames not connected, or a stamp it has no transform for.

    ``kind`` says which: ``"frame"``, ``"connection"``, ``"range"`` (the stamp
    lies outside an edge's transforms) or ``"gap"`` (between two transforms
    farther apart than ``max_gap``); ``edge`` is the (parent, child) refused
    and ``interval`` the transforms' stamps (s) around the stamp, for the last two.
    """

    def __init__(
        self, message: str, kind: str = "", edge: tuple[str, str] | None = None,
        interval: tuple[float, float] | None = None,
    ) -> None:
        super().__init__(message)
        self.kind, self.edge, self.interval = kind, edge, interval


@dataclass
class _Edge:
    """The transforms from ``parent`` to one child frame, sorted by stamp."""

    parent: str
    static: bool
    stamps: list[float] = field(default_factory=list)
    poses: list[Pose2D] = field(default_factory=list)
    out_of_order: int = 0
    """Transforms that arrived older than the newest one before them (stored in order all the same)."""
    first_jump: tuple[float, float] | None = None
    """The first such jump back in time: the newest stamp before it and the older one that came (s)."""


class TransformTree:
    """Frames linked child to parent, with their transforms over time; see the module's docstring.

    ``max_gap``: the longest time (s) between two transforms of an edge that
    is interpolated across; ``tolerance``: how far (s) before the first or
    after the last transform of an edge a lookup still takes the nearest one.
    """

    def __init__(self, max_gap: float = 0.5, tolerance: float = 0.1) -> None:
        check_number("TransformTree.max_gap", max_gap, 0.0, math.inf)
        check_number("TransformTree.tolerance", tolerance, 0.0, math.inf)
        self.max_gap = float(max_gap)
        self.tolerance = float(tolerance)
        self._edges: dict[str, _Edge] = {}

    # ------------------------------------------------------------- filling
    def add(self, parent: str, child: str, stamp: float, pose: Pose2D, *, static: bool = False) -> None:
        """Record ``child``'s pose ``(x, y, yaw)`` in ``parent`` at ``stamp`` (s)."""
        if not (isinstance(parent, str) and isinstance(child, str) and parent and child):
            raise TypeError(f"frame names must be non-empty strings, got parent {parent!r} and child {child!r}")
        if parent == child:
            raise ValueError(f"a transform from frame {parent!r} to itself")
        x, y, yaw = (float(v) for v in pose)
        stamp = float(stamp)
        if not all(math.isfinite(v) for v in (x, y, yaw, stamp)):
            raise ValueError(f"transform {parent!r} -> {child!r} must be finite, got pose {pose!r} at {stamp!r}")
        edge = self._edges.get(child)
        if edge is None:
            self._check_no_cycle(parent, child)
            edge = self._edges[child] = _Edge(parent, static)
        elif edge.parent != parent:
            raise TransformError(
                f"frame {child!r} already has parent {edge.parent!r}; a transform gives it {parent!r} as well"
            )
        if edge.static or static:
            edge.static = True
            edge.stamps, edge.poses = [stamp], [(x, y, yaw)]
            return
        if edge.stamps and stamp < edge.stamps[-1]:
            edge.out_of_order += 1
            if edge.first_jump is None:
                edge.first_jump = (edge.stamps[-1], stamp)
        i = bisect.bisect_left(edge.stamps, stamp)
        if i < len(edge.stamps) and edge.stamps[i] == stamp:
            edge.poses[i] = (x, y, yaw)
        else:
            edge.stamps.insert(i, stamp)
            edge.poses.insert(i, (x, y, yaw))

    def add_message(self, record: Any, *, static: bool = False) -> int:
        """Add every transform of a ``tf2_msgs/TFMessage``-like record (as rosbags decodes it); returns how many."""
        transforms = getattr(record, "transforms", None)
        if transforms is None:
            raise TypeError(f"expected a TFMessage-like record with .transforms, got {type(record).__name__}")
        for t in transforms:
            self.add_transform(t, static=static)
        return len(transforms)

    def add_transform(self, transform: Any, *, static: bool = False) -> None:
        """Add one ``geometry_msgs/TransformStamped``-like record (as rosbags decodes it)."""
        stamp = transform.header.stamp
        seconds = float(getattr(stamp, "sec", 0)) + 1e-9 * float(getattr(stamp, "nanosec", 0))
        q, p = transform.transform.rotation, transform.transform.translation
        pose = (float(p.x), float(p.y), yaw_of_quaternion(q.x, q.y, q.z, q.w))
        parent, child = transform.header.frame_id.lstrip("/"), transform.child_frame_id.lstrip("/")
        self.add(parent, child, seconds, pose, static=static)

    # ------------------------------------------------------------- reading
    @property
    def frames(self) -> list[str]:
        """Every frame the tree names, sorted."""
        return sorted(set(self._edges) | {e.parent for e in self._edges.values()})

    def parent(self, frame: str) -> str | None:
        """``frame``'s parent, or None for a root (or a frame the tree does not know)."""
        edge = self._edges.get(frame)
        return None if edge is None else edge.parent

    def is_static(self, child: str) -> bool:
        """Whether the transform from ``child``'s parent to ``child`` is static."""
        return self._edges[child].static

    def out_of_order(self) -> dict[str, int]:
        """Per child frame, how many transforms arrived older than one before them (only edges with any)."""
        return {child: e.out_of_order for child, e in sorted(self._edges.items()) if e.out_of_order}

    def first_jump(self, child: str) -> tuple[float, float] | None:
        """The first jump back in time of ``child``'s transforms: (newest stamp before it, the older stamp)."""
        return self._edges[child].first_jump

    def span(self, child: str) -> tuple[float, float]:
        """First and last stamp of the transforms from ``child``'s parent to ``child``."""
        edge = self._edges[child]
        return edge.stamps[0], edge.stamps[-1]

    def can_transform(self, target: str, source: str) -> bool:
        """Whether ``target`` and ``source`` lie in one tree (whatever the stamps)."""
        known = set(self.frames)
        if target not in known or source not in known:
            return target == source
        return self._root(target) == self._root(source)

    def lookup(self, target: str, source: str, stamp: float) -> Pose2D:
        """The pose of frame ``source`` in frame ``target`` at ``stamp``: ``(x, y, yaw)``."""
        if target == source:
            return (0.0, 0.0, 0.0)
        for frame in (target, source):
            if frame not in self._edges and frame not in {e.parent for e in self._edges.values()}:
                raise TransformError(f"frame {frame!r} is not in the tf tree; frames: {self.frames}", "frame")
        source_chain, target_chain = self._chain(source), self._chain(target)
        if source_chain[-1] != target_chain[-1]:
            raise TransformError(
                f"frames {target!r} and {source!r} are not connected: their roots are "
                f"{target_chain[-1]!r} and {source_chain[-1]!r}", "connection",
            )
        common = next(f for f in source_chain if f in set(target_chain))
        source_in_common = self._pose_in_ancestor(source_chain, common, stamp)
        target_in_common = self._pose_in_ancestor(target_chain, common, stamp)
        return compose(invert(target_in_common), source_in_common)

    # ------------------------------------------------------------ internals
    def _chain(self, frame: str) -> list[str]:
        chain = [frame]
        while chain[-1] in self._edges:
            chain.append(self._edges[chain[-1]].parent)
        return chain

    def _root(self, frame: str) -> str:
        return self._chain(frame)[-1]

    def _check_no_cycle(self, parent: str, child: str) -> None:
        if child in self._chain(parent):
            raise TransformError(f"a transform {parent!r} -> {child!r} would close a loop in the tf tree")

    def _pose_in_ancestor(self, chain: list[str], ancestor: str, stamp: float) -> Pose2D:
        pose: Pose2D = (0.0, 0.0, 0.0)
        for child in chain[: chain.index(ancestor)]:
            pose = compose(self._edge_pose(child, stamp), pose)
        return pose

    def _edge_pose(self, child: str, stamp: float) -> Pose2D:
        edge = self._edges[child]
        if edge.static:
            return edge.poses[0]
        stamps = edge.stamps
        first, last = stamps[0], stamps[-1]
        if stamp < first - self.tolerance or stamp > last + self.tolerance:
            raise TransformError(
                f"no transform {edge.parent!r} -> {child!r} at {stamp:.3f} s: it has transforms from "
                f"{first:.3f} to {last:.3f} s", "range", (edge.parent, child), (first, last),
            )
        if stamp <= first:
            return edge.poses[0]
        if stamp >= last:
            return edge.poses[-1]
        i = bisect.bisect_right(stamps, stamp)
        t0, t1 = stamps[i - 1], stamps[i]
        if t1 - t0 > self.max_gap:
            raise TransformError(
                f"no transform {edge.parent!r} -> {child!r} at {stamp:.3f} s: a gap of {t1 - t0:.3f} s "
                f"({t0:.3f} to {t1:.3f} s) is longer than max_gap {self.max_gap:g} s", "gap",
                (edge.parent, child), (t0, t1),
            )
        return interpolate(edge.poses[i - 1], edge.poses[i], (stamp - t0) / (t1 - t0))


def yaw_of_quaternion(x: float, y: float, z: float, w: float) -> float:
    """The rotation's yaw about z (rad); a zero quaternion is taken as no rotation."""
    if x == y == z == w == 0:
        return 0.0
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def compose(a: Pose2D, b: Pose2D) -> Pose2D:
    """Pose ``b`` (given in frame A, whose pose in W is ``a``) in frame W."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return (a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], _wrap(a[2] + b[2]))


def invert(a: Pose2D) -> Pose2D:
    """The pose of W in frame A, for ``a`` the pose of A in W."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return (-c * a[0] - s * a[1], s * a[0] - c * a[1], _wrap(-a[2]))


def interpolate(a: Pose2D, b: Pose2D, fraction: float) -> Pose2D:
    """The pose ``fraction`` (0..1) of the way from ``a`` to ``b``; yaw the shorter way round."""
    turn = _wrap(b[2] - a[2])
    return (a[0] + fraction * (b[0] - a[0]), a[1] + fraction * (b[1] - a[1]), _wrap(a[2] + fraction * turn))


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


__all__ = ["TransformError", "TransformTree", "compose", "interpolate", "invert", "yaw_of_quaternion"]
