"""Algorithm 1 written out plainly, beam by beam, as an oracle for tests and a speed baseline.

It follows the paper preset's semantics exactly: position on the visible
surface (mean range at the middle beam), tracking seeded at the same beam
index in every older scan (no ego compensation, no prediction, no shadow
suppression), EMA against the newest stored scan, wrap-around only for
sensors that see 360 degrees, a fixed bank size, the confidence of the
paper's Eq. 1, and the "is it moving" test in the sensor frame (no poses).
Nothing here is vectorised; clarity over speed.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Any, Iterable

from detector import BankConfig

Ranges = list[float | None]
"""One scan after cleaning: a range per beam, or None for no return."""


@dataclass(frozen=True)
class Run:
    """Consecutive valid beams: ``length`` beams from ``begin`` (indices modulo n)."""

    begin: int
    length: int
    mean: float


class ReferenceBank:
    """The paper's bank of the last ``config.bank_size`` scans of one sensor."""

    def __init__(
        self,
        config: BankConfig,
        angle_min: float,
        angle_increment: float,
        n_points: int,
        range_min: float,
        range_max: float,
        *,
        transform_ok: bool = True,
    ) -> None:
        """``transform_ok`` is the flag Eq. 1 receives (no frames are asked for, so all are given)."""
        if config.bank_size is None:
            raise ValueError("the reference bank needs a fixed config.bank_size")
        if n_points < 1 or angle_increment == 0:
            raise ValueError("need n_points >= 1 and a non-zero angle_increment")
        self.config = config
        self.angle_min = angle_min
        self.angle_increment = angle_increment
        self.n = n_points
        self.range_min = range_min
        self.range_max = range_max
        self.transform_ok = transform_ok
        step = abs(angle_increment)
        self.sees_360 = n_points * step >= 2 * math.pi - step / 2
        self.scans: deque[tuple[float, Ranges]] = deque(maxlen=config.bank_size)

    # ------------------------------------------------------------- input
    def add_scan(self, stamp: float, ranges: Iterable[float]) -> list[dict[str, Any]]:
        """Store one scan; return the moving objects found (empty until the bank is full)."""
        ranges = [float(r) for r in ranges]
        if len(ranges) != self.n:
            raise ValueError(f"expected {self.n} ranges, got {len(ranges)}")
        if self.scans and stamp <= self.scans[-1][0]:
            raise ValueError(f"stamp {stamp} is not after the previous one {self.scans[-1][0]}")
        cleaned = [self.as_return(r) for r in ranges]
        if self.scans:
            newest = self.scans[-1][1]
            cleaned = [self.smoothed(new, old) for new, old in zip(cleaned, newest)]
        self.scans.append((stamp, cleaned))
        if len(self.scans) < self.config.bank_size:
            return []
        return self.find_moving_objects()

    def as_return(self, r: float) -> float | None:
        """A range, or None when the beam got no return."""
        if math.isnan(r) or math.isinf(r):
            return None
        if r < 0:
            raise ValueError(f"negative range {r}")
        if r < self.range_min or r > self.range_max:
            return None
        return r

    def smoothed(self, new: float | None, old: float | None) -> float | None:
        """EMA against the newest stored scan, when both beams have a return."""
        if new is None or old is None:
            return new
        alpha = self.config.alpha
        return alpha * new + (1 - alpha) * old

    # ------------------------------------------------------ segmentation
    def is_valid(self, r: float | None) -> bool:
        return r is not None and self.config.th_dist_min <= r <= self.config.th_dist_max

    def linked(self, scan: Ranges, i: int, j: int) -> bool:
        """Beams i and j are valid and their ranges differ by at most th_edge_max."""
        a, b = scan[i], scan[j]
        return self.is_valid(a) and self.is_valid(b) and abs(a - b) <= self.config.th_edge_max

    def run_containing(self, scan: Ranges, seed: int) -> Run | None:
        """The maximal run through beam ``seed``, or None when that beam is not valid."""
        if not self.is_valid(scan[seed]):
            return None
        begin = end = seed  # not reduced modulo n while growing
        while True:
            before = begin - 1
            if before < 0 and not self.sees_360:
                break
            if end - before + 1 > self.n or not self.linked(scan, before % self.n, begin % self.n):
                break
            begin = before
        while True:
            after = end + 1
            if after >= self.n and not self.sees_360:
                break
            if after - begin + 1 > self.n or not self.linked(scan, end % self.n, after % self.n):
                break
            end = after
        total = 0.0
        for k in range(begin, end + 1):
            total += scan[k % self.n]
        length = end - begin + 1
        if length == self.n:
            begin = 0  # a closed ring of linked beams has no ends; it starts at beam 0
        return Run(begin % self.n, length, total / length)

    def segment(self, scan: Ranges) -> list[Run]:
        """All runs of at least th_pts_min beams, ordered by their first beam."""
        taken = [False] * self.n
        runs = []
        for i in range(self.n):
            if taken[i] or not self.is_valid(scan[i]):
                continue
            run = self.run_containing(scan, i)
            for k in range(run.length):
                taken[(run.begin + k) % self.n] = True
            if run.length >= self.config.th_pts_min:
                runs.append(run)
        return sorted(runs, key=lambda run: run.begin)

    # ----------------------------------------------------------- geometry
    def angle(self, beam: int) -> float:
        return self.angle_min + beam * self.angle_increment

    def beams(self, run: Run) -> list[int]:
        return [(run.begin + k) % self.n for k in range(run.length)]

    def middle(self, run: Run) -> int:
        return (run.begin + (run.length - 1) // 2) % self.n

    def position(self, run: Run) -> tuple[float, float]:
        """The mean range placed at the middle beam's angle: a point on the visible surface."""
        a = self.angle(self.middle(run))
        return (run.mean * math.cos(a), run.mean * math.sin(a))

    def closest_point(self, scan: Ranges, run: Run) -> tuple[float, float]:
        """The first beam of minimum range, as a point."""
        best = None
        for beam in self.beams(run):
            if best is None or scan[beam] < scan[best]:
                best = beam
        a = self.angle(best)
        return (scan[best] * math.cos(a), scan[best] * math.sin(a))

    def seen_width(self, scan: Ranges, run: Run) -> float:
        """Law of cosines between the end points, over L - 1 beam gaps."""
        beams = self.beams(run)
        rb, re = scan[beams[0]], scan[beams[-1]]
        gap = (run.length - 1) * abs(self.angle_increment)
        return math.sqrt(max(0.0, rb * rb + re * re - 2 * rb * re * math.cos(gap)))

    # ----------------------------------------------------------- tracking
    def track(self, run: Run) -> Run | None:
        """Follow a run of the newest scan back to the oldest; None when a level fails."""
        cfg = self.config
        newer = run
        for index in range(len(self.scans) - 2, -1, -1):
            older = self.run_containing(self.scans[index][1], self.middle(newer))
            if older is None or older.length < cfg.th_pts_min:
                return None
            if abs(older.length - newer.length) > cfg.th_width_max:
                return None
            if abs(older.mean - newer.mean) > cfg.th_dist_delta_max:
                return None
            newer = older
        return newer

    def confidence(self, width: float, width_old: float, dt: float) -> float:
        """The paper's Eq. 1."""
        cfg = self.config
        value = cfg.alpha * (
            (0.5 if self.transform_ok else 0.0)
            + (-10.0 / 3.0) * (dt - 0.2) * (dt - 0.8)
            - 5.0 * abs(width - width_old)
            + cfg.base_confidence
        )
        return min(1.0, max(0.0, value))

    def find_moving_objects(self) -> list[dict[str, Any]]:
        stamp_old, oldest = self.scans[0]
        stamp_new, newest = self.scans[-1]
        dt = stamp_new - stamp_old
        found = []
        for run in self.segment(newest):
            old = self.track(run)
            if old is None:
                continue
            x, y = self.position(run)
            x_old, y_old = self.position(old)
            velocity = ((x - x_old) / dt, (y - y_old) / dt)
            width = self.seen_width(newest, run)
            confidence = self.confidence(width, self.seen_width(oldest, old), dt)
            speed = math.hypot(*velocity)
            if confidence < self.config.th_conf_min or speed < self.config.th_speed_min:
                continue
            end = (run.begin + run.length - 1) % self.n
            found.append(
                {
                    "position": (x, y),
                    "velocity": velocity,
                    "closest_point": self.closest_point(newest, run),
                    "seen_width": width,
                    "confidence": confidence,
                    "distance": run.mean,
                    "angle_begin": self.angle(run.begin),
                    "angle_end": self.angle(end),
                    "beam_begin": run.begin,
                    "beam_end": end,
                }
            )
        return found
