"""Find moving objects in 2D range scans and point clouds (Algorithms 1 and 2 of the paper)."""

from detector.config import BankConfig, bank_size_for_rate
from detector.objects import FrameColumns, FrameState, MovingObject, MovingObjectArray

__all__ = [
    "BankConfig",
    "bank_size_for_rate",
    "FrameColumns",
    "FrameState",
    "MovingObject",
    "MovingObjectArray",
]
