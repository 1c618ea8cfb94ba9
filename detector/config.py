"""Configuration of a bank (Algorithm 1): thresholds, bank size and options."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal, Mapping

from detector.track_config import TrackLayerConfig
from detector.validation import check_bool, check_int, check_number, from_mapping

PositionEstimate = Literal["surface", "centre"]

RANGE_LIMIT = 1e5
"""Largest ``th_dist_max`` (m): farther than any range sensor sees, near enough that sums of ranges stay finite."""

MAX_BANK_SIZE = 1000
"""Most scans a bank holds: 0.5 s of a 2 kHz source; a larger bank comes from mistaken stamps."""


@dataclass(frozen=True)
class BankConfig:
    """Settings of one bank; validated at construction.

    Distances in metres, times in seconds, widths in beams ("points").
    The bare constructor gives the project's default for a 2D lidar:
    ``BankConfig() == BankConfig.lidar()``; fields given to it change that
    default. The presets name their source: :meth:`paper_laserscan` and
    :meth:`paper_pointcloud` are the paper's Table 1 (every option beyond
    the paper off); :meth:`lidar` and :meth:`camera` are this project's best
    measured settings.
    """

    bank_size: int | None = None
    """Scans kept in the bank (at most ``MAX_BANK_SIZE``); ``None`` chooses it from the measured message rate."""
    bank_span: float = 0.5
    """Desired time covered by the bank when its size is automatic."""
    rate_window: float = 1.5
    """Automatic size: measure the rate over this long (or ``rate_messages``)."""
    rate_messages: int = 100
    alpha: float = 1.0
    """EMA weight of the new range (1: no smoothing)."""
    th_edge_max: float = 0.2
    """Largest range jump between neighbouring beams of one object."""
    th_pts_min: int = 4
    """Fewest beams of an object."""
    th_dist_min: float = 0.01
    th_dist_max: float = 8.0
    """Valid ranges lie in [th_dist_min, th_dist_max]."""
    th_dist_delta_max: float = 0.4
    """Tracking: largest change of an object's mean range between two scans."""
    th_width_max: int = 20
    """Tracking: largest change of an object's width in beams between two scans."""
    th_conf_min: float = 0.5
    """Objects with a lower confidence are not reported."""
    th_speed_min: float = 0.1
    """Objects slower than this (in the world-fixed frame when one is given) are not moving."""
    move_beams: float = 1.25
    """Objects that moved less than this many beam gaps at their range are not moving either: a beam
    more or less at a run's end shifts its centre by half a gap, so this much motion is not seen."""
    base_confidence: float = 0.3
    """Trust in the sensor used by the paper's confidence (0.3 lidar, 0.4 camera)."""
    width_slack: float = 0.035
    """Eq. 1 ignores this much width change per metre of range (rad): what beam quantisation explains
    (0.035: two beams of a 1-degree lidar, one at each end of the run)."""
    position_estimate: PositionEstimate = "centre"
    """``surface``: the paper's mean range at the middle beam; ``centre``: the object's centre."""
    radius_max: float = 0.6
    """Centre estimate: the largest object radius the circle model may assume."""
    shadow_suppression: bool = True
    """Drop runs whose apparent motion comes from changes of a static surface's visible extent:
    occlusion by something in front (a walker's shadow) or ends where beams graze a long wall."""
    ego_compensation: bool = True
    """Seed tracking in older scans where the sensor's own motion moved the object."""
    predictive_seeding: bool = True
    """A run that its own seed finds no parent for continues the previous scan's run whose motion over the
    two scans before carries it there: objects moving more than half their width per scan stay tracked."""
    sweep_compensation: bool = True
    """A spinning sensor takes beam ``i`` at ``stamp + i * time_increment`` (the bank's ``time_increment``):
    report each object's position at the stamp, not where it was when its beams were taken."""
    static_tolerance: float = 0.06
    """Shadow suppression: a beam whose range changed less than this is static."""
    static_fraction: float = 0.6
    """Shadow suppression: a run with at least this share of static beams is static."""
    track_layer: TrackLayerConfig | None = field(default_factory=TrackLayerConfig)
    """The track layer (:mod:`detector.track_layer`; ``{}`` in a mapping for its defaults): segments across
    dropouts, static structure left out, legs paired into persons, a Kalman filter per track; the report is
    its moving tracks, with ids and covariances, instead of Algorithm 1's. ``None``: Algorithm 1's report
    (the paper presets' and the camera's)."""
    name: str = "lidar"
    """The preset these settings come from (``lidar`` for the bare constructor's)."""

    NESTED: ClassVar[dict[str, type]] = {"track_layer": TrackLayerConfig}

    def __post_init__(self) -> None:
        check_int("bank_size", self.bank_size, 2, MAX_BANK_SIZE, optional=True)
        check_number("bank_span", self.bank_span, 0.0, math.inf, low_open=True)
        check_number("rate_window", self.rate_window, 0.0, math.inf, low_open=True)
        check_int("rate_messages", self.rate_messages, 2)
        check_number("alpha", self.alpha, 0.0, 1.0, low_open=True)
        check_number("th_edge_max", self.th_edge_max, 0.0, math.inf, low_open=True)
        check_int("th_pts_min", self.th_pts_min, 1)
        check_number("th_dist_min", self.th_dist_min, 0.0, math.inf)
        check_number("th_dist_max", self.th_dist_max, 0.0, RANGE_LIMIT, low_open=True)
        if self.th_dist_max <= self.th_dist_min:
            raise ValueError(
                f"th_dist_max ({self.th_dist_max}) must be greater than th_dist_min ({self.th_dist_min})"
            )
        check_number("th_dist_delta_max", self.th_dist_delta_max, 0.0, math.inf, low_open=True)
        check_int("th_width_max", self.th_width_max, 0)
        check_number("th_conf_min", self.th_conf_min, 0.0, 1.0)
        check_number("th_speed_min", self.th_speed_min, 0.0, math.inf)
        check_number("move_beams", self.move_beams, 0.0, math.inf)
        check_number("base_confidence", self.base_confidence, 0.0, 1.0)
        check_number("width_slack", self.width_slack, 0.0, math.pi)
        if self.position_estimate not in ("surface", "centre"):
            raise ValueError(
                f"position_estimate must be 'surface' or 'centre', got {self.position_estimate!r}"
            )
        check_number("radius_max", self.radius_max, 0.0, math.inf, low_open=True)
        for flag in ("shadow_suppression", "ego_compensation", "predictive_seeding", "sweep_compensation"):
            check_bool(flag, getattr(self, flag))
        check_number("static_tolerance", self.static_tolerance, 0.0, math.inf, low_open=True)
        check_number("static_fraction", self.static_fraction, 0.0, 1.0, low_open=True)
        if self.track_layer is not None and not isinstance(self.track_layer, TrackLayerConfig):
            raise TypeError(f"track_layer must be a TrackLayerConfig, a mapping of its fields or None, "
                            f"got {type(self.track_layer).__name__}")

    # ----------------------------------------------------------------- presets
    @classmethod
    def paper_laserscan(cls, **overrides: Any) -> BankConfig:
        """The paper's Table 1, LaserScan column (RPLIDAR A2M8), with every option beyond the paper off."""
        return cls.from_dict(
            _PAPER
            | dict(
                alpha=1.0, th_edge_max=0.2, th_pts_min=4, th_dist_min=0.01, th_dist_max=8.0,
                th_dist_delta_max=0.4, th_width_max=20, th_conf_min=0.5, th_speed_min=0.1,
                base_confidence=0.3, name="paper_laserscan",
            )
            | overrides
        )

    @classmethod
    def paper_pointcloud(cls, **overrides: Any) -> BankConfig:
        """The paper's Table 1, PointCloud2 column (RealSense D435), with every option beyond the paper off."""
        return cls.from_dict(
            _PAPER
            | dict(
                alpha=1.0, th_edge_max=0.15, th_pts_min=4, th_dist_min=0.01, th_dist_max=6.5,
                th_dist_delta_max=0.4, th_width_max=50, th_conf_min=0.5, th_speed_min=0.1,
                base_confidence=0.4, name="paper_pointcloud",
            )
            | overrides
        )

    @classmethod
    def lidar(cls, **overrides: Any) -> BankConfig:
        """This project's default for a 2D lidar (also the bare constructor's): the track layer on
        Algorithm 1's scans (Algorithm 1's own report with ``track_layer=None``, with every improvement)."""
        return cls.from_dict(overrides)

    @classmethod
    def camera(cls, **overrides: Any) -> BankConfig:
        """This project's default for a depth camera projected to a 2D bank."""
        # Two bins of the paper's 180-degree, 360-bin projection; range jumps and static
        # tolerance that follow a depth camera's noise, which grows with the square of depth
        # (to 0.19 m at 6.2 m for 5 mm at 1 m: farther, walls break into pieces that seem to move).
        # th_width_max and base_confidence: the paper's PointCloud2 column.
        # The camera sees bodies, not legs, through a projection whose noise the track layer is not made for.
        camera = {"th_width_max": 50, "base_confidence": 0.4, "width_slack": 0.0175, "th_edge_max": 0.3,
                  "static_tolerance": 0.15, "th_dist_max": 6.2, "name": "camera", "track_layer": None}
        return cls.from_dict(camera | overrides)

    # ------------------------------------------------------------ conversions
    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> BankConfig:
        """Build from a mapping (``track_layer`` as a sub-mapping or None); unknown keys raise an error
        listing the valid ones."""
        return from_mapping(cls, values, cls.NESTED)

    def replace(self, **changes: Any) -> BankConfig:
        """A copy with some fields changed (validated, unknown keys rejected)."""
        return BankConfig.from_dict(dataclasses.asdict(self) | changes)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


_PAPER: dict[str, Any] = dict(
    move_beams=0.0,
    width_slack=0.0,
    position_estimate="surface",
    shadow_suppression=False,
    ego_compensation=False,
    predictive_seeding=False,
    sweep_compensation=False,
    track_layer=None,
)
"""The options beyond the paper, all off."""


def bank_size_for_rate(rate_hz: float, span: float) -> int:
    """The bank size covering ``span`` seconds at ``rate_hz`` (the reference's rule).

    ``ceil(span * rate)``, plus one when that product is whole, and at least 2.
    """
    if not (rate_hz > 0 and math.isfinite(rate_hz)):
        raise ValueError(f"message rate must be positive and finite, got {rate_hz!r}")
    product = span * rate_hz
    size = math.ceil(product)
    if math.isclose(product, round(product), abs_tol=1e-9):
        size = round(product) + 1
    return max(2, size)


__all__ = ["BankConfig", "MAX_BANK_SIZE", "RANGE_LIMIT", "bank_size_for_rate", "PositionEstimate"]
