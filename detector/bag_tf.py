"""A recording's tf tree: every ``/tf`` and ``/tf_static`` message of a bag in one :class:`TransformTree`.

Transforms of a ``.../tf_static`` topic are valid for all time; those of
``/tf`` are interpolated between their stamps. A transform the tree refuses
(a frame given a second parent, a loop, a non-finite value) and a message
whose bytes cannot be decoded are skipped, counted and the first reason kept.
"""

from __future__ import annotations

from dataclasses import dataclass

from detector.bag import BadMessage, BagReader, BagTopic
from detector.transforms import TransformTree


@dataclass(frozen=True)
class TfReading:
    """The tf tree of a recording and what went into it."""

    tree: TransformTree
    topics: tuple[BagTopic, ...]
    """The TFMessage topics read."""
    transforms: int
    """Transforms added to the tree."""
    messages: int = 0
    """TFMessage messages read (decoded or not); fewer than the topics' counts when the storage gave no more."""
    refused: int = 0
    """Transforms the tree refused (skipped)."""
    first_refusal: str = ""
    unreadable: int = 0
    """TFMessage messages whose bytes could not be decoded (skipped)."""
    first_unreadable: str = ""

    @property
    def missing(self) -> int:
        """Messages the topics' counts list that could not be reached (damaged storage)."""
        return max(0, sum(t.count for t in self.topics) - self.messages)

    def jumps(self) -> list[str]:
        """One line per edge whose transforms jump back in time: how many, and the first jump."""
        lines = []
        for child, count in self.tree.out_of_order().items():
            jump = self.tree.first_jump(child)
            assert jump is not None
            lines.append(
                f"{count} transform(s) {self.tree.parent(child)} -> {child} stamped earlier than one before them "
                f"(first {jump[1]:.3f} s after {jump[0]:.3f} s): used in stamp order"
            )
        return lines


def read_tf(bag: BagReader, *, max_gap: float = 0.5, tolerance: float = 0.0) -> TfReading:
    """Every transform of ``bag``'s TFMessage topics in a tree (see :class:`TransformTree` for the settings).

    ``tolerance`` defaults to 0: a stamp outside an edge's transforms gets no pose rather than the nearest one.
    """
    tree = TransformTree(max_gap=max_gap, tolerance=tolerance)
    added = refused = unreadable = read = 0
    first_refusal = first_unreadable = ""

    def skip(bad: BadMessage) -> None:
        nonlocal unreadable, first_unreadable, read
        unreadable += 1
        read += 1
        first_unreadable = first_unreadable or f"{bad.topic} at {bad.record_time:.3f} s: {bad.reason}"

    for topic, transforms in bag.tf_messages(on_bad=skip):
        read += 1
        for parent, child, stamp, pose in transforms:
            try:
                tree.add(parent, child, stamp, pose, static=topic.is_static_tf)
            except (ValueError, TypeError) as err:
                refused += 1
                first_refusal = first_refusal or f"{topic.name}: {err}"
            else:
                added += 1
    return TfReading(tree, tuple(bag.tf_topics), added, read, refused, first_refusal, unreadable, first_unreadable)


__all__ = ["TfReading", "read_tf"]
