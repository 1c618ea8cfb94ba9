"""Settings of the track layer, its tracks and its static memory: light dataclasses, checked at construction.

They live apart from the code that runs them (:mod:`detector.track_layer`,
:mod:`detector.tracks`, :mod:`detector.static_memory`) so that a
:class:`~detector.config.BankConfig` is made without importing scipy or numba.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal, Mapping

from detector.validation import check_bool, check_choice, check_int, check_number, from_mapping

Report = Literal["moving", "people"]


@dataclass(frozen=True)
class TrackConfig:
    """Settings of the track layer; metres, seconds."""

    acceleration_noise: float = 0.35
    """Spectral density of the white-noise acceleration (m^2/s^3): how fast a track's velocity may change."""
    measurement_noise: float = 0.05
    """Standard deviation of a measured position (m), unless the caller gives one per measurement."""
    initial_speed: float = 0.8
    """Standard deviation of a new track's velocity (m/s) in each axis."""
    gate: float = 3.0
    """A measurement may update a track within this Mahalanobis distance of its prediction."""
    max_gate_distance: float = 1.0
    """... and within this many metres of it, however uncertain the track."""
    confirm_hits: int = 5
    """Updates after which a track is confirmed."""
    max_coast: float = 0.4
    """A track unseen for longer than this (s) is deleted ..."""
    tentative_coast: float = 0.15
    """... and a tentative one unseen for longer than this (0: at its first miss)."""
    merge_distance: float = 0.6
    """Of two tracks closer than this (m) whose velocities differ by less than ``merge_speed``, the one
    with fewer updates is deleted: one object (a person's two legs), two tracks (0: never merged)."""
    merge_speed: float = 0.5
    """... (m/s)."""
    min_speed: float = 0.15
    """A track moves only above this speed (m/s) ..."""
    moving_sigmas: float = 1.0
    """... and above this many standard deviations of its speed."""
    still_sigmas: float = 0.5
    """A walker's moving track (one ever measured as a pair of legs) stays moving while its speed exceeds
    ``min_speed`` and this many standard deviations (at most ``moving_sigmas``): a walker's speed dips at
    every step, a stopped one's falls below ``min_speed``."""

    def __post_init__(self) -> None:
        check_number("tracks.acceleration_noise", self.acceleration_noise, 0.0, 1e4, low_open=True)
        check_number("tracks.measurement_noise", self.measurement_noise, 0.0, 10.0, low_open=True)
        check_number("tracks.initial_speed", self.initial_speed, 0.0, 100.0, low_open=True)
        check_number("tracks.gate", self.gate, 0.0, 100.0, low_open=True)
        check_number("tracks.max_gate_distance", self.max_gate_distance, 0.0, 100.0, low_open=True)
        check_int("tracks.confirm_hits", self.confirm_hits, 1, 1000)
        check_number("tracks.max_coast", self.max_coast, 0.0, 60.0)
        check_number("tracks.tentative_coast", self.tentative_coast, 0.0, self.max_coast)
        check_number("tracks.merge_distance", self.merge_distance, 0.0, 100.0)
        check_number("tracks.merge_speed", self.merge_speed, 0.0, 100.0)
        check_number("tracks.min_speed", self.min_speed, 0.0, 100.0)
        check_number("tracks.moving_sigmas", self.moving_sigmas, 0.0, 100.0)
        check_number("tracks.still_sigmas", self.still_sigmas, 0.0, self.moving_sigmas)


@dataclass(frozen=True)
class StaticMemoryConfig:
    """Grid and time constants; metres and seconds."""

    resolution: float = 0.1
    extent: float = 30.0
    """Side of the square of the world the grid covers, centred near the sensor."""
    fade: float = 3.0
    """Time constant of the evidence's fading."""
    static_after: float = 1.5
    """A cell hit in ``hit_share`` of the scans for this long is static (the threshold follows from ``fade``)."""
    hit_share: float = 0.6
    """Share of scans that hit a static cell: dropouts leave a wall's cells out of some scans."""
    static_share: float = 0.5
    """A segment with at least this share of its returns in static cells is static."""

    def __post_init__(self) -> None:
        check_number("static_memory.resolution", self.resolution, 0.0, 10.0, low_open=True)
        check_number("static_memory.extent", self.extent, 2 * self.resolution, 1e4)
        if self.extent / self.resolution > 4096:
            raise ValueError(f"static_memory.extent / resolution must be at most 4096 cells a side, "
                             f"got {self.extent / self.resolution:.0f}")
        check_number("static_memory.fade", self.fade, 0.0, 3600.0, low_open=True)
        check_number("static_memory.static_after", self.static_after, 0.0, 3600.0, low_open=True)
        check_number("static_memory.hit_share", self.hit_share, 0.0, 1.0, low_open=True)
        check_number("static_memory.static_share", self.static_share, 0.0, 1.0, low_open=True)

    def threshold(self, rate: float) -> float:
        """Evidence of a cell hit in ``hit_share`` of the scans, at ``rate`` Hz, for ``static_after`` seconds."""
        step = math.exp(-1.0 / (rate * self.fade))
        hits = max(1, round(self.static_after * rate))
        return self.hit_share * (1.0 - step**hits) / (1.0 - step)


@dataclass(frozen=True)
class TrackLayerConfig:
    """Settings of the track layer; metres, seconds."""

    NESTED: ClassVar[dict[str, type]] = {"tracks": TrackConfig, "static": StaticMemoryConfig}

    cluster_distance: float = 0.13
    """Consecutive returns (skipping beams without one) farther apart than this start a new segment ..."""
    grazing_angle: float = 0.26
    """... unless a surface seen at this angle (rad, between beam and surface) would space its returns
    farther apart: at the returns' range and angular gap, that spacing is the threshold ..."""
    cluster_distance_max: float = 0.4
    """... up to this (m)."""
    min_beams: int = 2
    """Segments of fewer returns start no track, ..."""
    min_object_width: float | None = None
    """... but where an object this wide (m) spans fewer beams (far away), as many returns as it spans do,
    as one leg of a pair (``None``: ``min_beams`` at every range) ..."""
    track_beams: int = 1
    """... but, with this many or more, update the confirmed tracks they meet (a far leg between two beams)."""
    max_width: float = 0.8
    """Wider segments are structure."""
    pair_legs: bool = True
    """Pair leg-sized segments into persons (a lidar at leg height)."""
    leg_width: float = 0.25
    """Segments up to this wide are legs."""
    radius_max: float = 0.6
    """The largest radius the circle model of a segment's centre may assume."""
    pair_distance: float = 1.0
    """Two legs whose centres lie this close are one person's (a walker's feet are up to a step apart: 0.9 m
    at 2 m/s by the walk ratio)."""
    leg_noise: float = 0.45
    """Position uncertainty (m) of a person seen by one leg (a leg swings up to half a step from the body)."""
    person_noise: float = 0.08
    """... seen by both legs."""
    object_noise: float = 0.05
    """... of a segment that is not a leg (or of any segment when legs are not paired)."""
    occluded_noise: float = 2.0
    """Uncertainty (m) along a flat segment whose end is hidden (next to a nearer return, a beam without
    one, or the edge of the view): its visible extent, and so its centre, slides along it as the hiding
    thing or the sensor moves, while its position across stays known (but for a round object partly
    hidden, whose centre may lie as deep as the circle model puts it)."""
    moving_guard: float = 0.5
    """A segment whose returns' mean lies this close (m) to where a moving track is predicted is that
    track's object: it is not static structure, and its returns do not build the static memory (a slow,
    wide object would otherwise hit the same cells for seconds)."""
    report: Report = "moving"
    """What the bank reports: ``moving``, the tracks that move faster than their uncertainty (confidence:
    the probability that they move faster than ``tracks.min_speed``); ``people``, every confirmed track
    once seen as a pair of legs, moving or not (confidence 1), as people trackers report them; the static
    memory is kept clear where such a track is (``moving_guard``), so a person standing still stays one."""
    tracks: TrackConfig = field(default_factory=TrackConfig)
    static: StaticMemoryConfig | None = field(default_factory=StaticMemoryConfig)
    """The static memory (``None``: off)."""

    def __post_init__(self) -> None:
        check_number("track_layer.cluster_distance", self.cluster_distance, 0.0, 10.0, low_open=True)
        check_number("track_layer.grazing_angle", self.grazing_angle, 0.0, math.pi / 2, low_open=True)
        check_number("track_layer.cluster_distance_max", self.cluster_distance_max, self.cluster_distance, 10.0)
        check_int("track_layer.min_beams", self.min_beams, 1, 10_000)
        check_int("track_layer.track_beams", self.track_beams, 1, self.min_beams)
        if self.min_object_width is not None:
            check_number("track_layer.min_object_width", self.min_object_width, 0.0, 100.0, low_open=True)
        check_number("track_layer.max_width", self.max_width, 0.0, 100.0, low_open=True)
        check_bool("track_layer.pair_legs", self.pair_legs)
        check_number("track_layer.leg_width", self.leg_width, 0.0, self.max_width, low_open=True)
        check_number("track_layer.radius_max", self.radius_max, 0.0, 10.0)
        check_number("track_layer.pair_distance", self.pair_distance, 0.0, 10.0)
        check_number("track_layer.moving_guard", self.moving_guard, 0.0, 10.0)
        check_choice("track_layer.report", self.report, ("moving", "people"))
        if self.report == "people" and not self.pair_legs:
            raise ValueError("track_layer.report 'people' needs pair_legs: people are found as pairs of legs")
        for name in ("leg_noise", "person_noise", "object_noise", "occluded_noise"):
            check_number(f"track_layer.{name}", getattr(self, name), 0.0, 10.0, low_open=True)
        if not isinstance(self.tracks, TrackConfig):
            raise TypeError(f"track_layer.tracks must be a TrackConfig, got {type(self.tracks).__name__}")
        if self.static is not None and not isinstance(self.static, StaticMemoryConfig):
            raise TypeError(f"track_layer.static must be a StaticMemoryConfig or None, got {type(self.static).__name__}")

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> TrackLayerConfig:
        """Build from a mapping (``tracks`` and ``static`` as sub-mappings); unknown keys raise listing the valid ones."""
        return from_mapping(cls, values, cls.NESTED)


__all__ = ["Report", "StaticMemoryConfig", "TrackConfig", "TrackLayerConfig"]
