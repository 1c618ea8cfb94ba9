"""Detected moving objects: one object, its state per frame, and the array a bank reports.

A :class:`MovingObjectArray` stores its objects as columns of numpy arrays, so
vectorised consumers (a planner, an environment) read ``array.positions`` or
``array.frame("map").positions`` directly; indexing or iterating it yields
:class:`MovingObject` records with every field of the reference's
``MovingObject.msg``.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from typing import Any, Iterator, Mapping, Sequence, overload

import numpy as np

Vec2 = tuple[float, float]


@dataclass(frozen=True, slots=True)
class FrameState:
    """An object's state in one frame: position, velocity and closest point (m, m/s)."""

    frame: str
    position: Vec2
    velocity: Vec2
    velocity_normalized: Vec2
    speed: float
    closest_point: Vec2

    def to_dict(self) -> dict[str, Any]:
        return {
            "frame": self.frame,
            "position": self.position,
            "velocity": self.velocity,
            "velocity_normalized": self.velocity_normalized,
            "speed": self.speed,
            "closest_point": self.closest_point,
        }


@dataclass(frozen=True, slots=True)
class MovingObject:
    """One detected object. Top-level vectors are in the sensor frame.

    Angles (rad) and distances (m) are measured from the sensor; ``frames``
    holds the state in every frame whose pose was known for both the newest
    and the oldest scan (always the sensor frame).
    """

    stamp: float
    sensor_frame: str
    position: Vec2
    velocity: Vec2
    velocity_normalized: Vec2
    speed: float
    closest_point: Vec2
    seen_width: float
    angle_begin: float
    angle_end: float
    distance_at_angle_begin: float
    distance_at_angle_end: float
    distance: float
    closest_distance: float
    angle_for_closest_distance: float
    confidence: float
    frames: Mapping[str, FrameState]
    dt: float
    """Time between the oldest and newest scans the velocity was measured over (s)."""
    width_old: float
    """Seen width in the oldest scan (m)."""
    position_old: Vec2
    """Position in the oldest scan, sensor frame of that scan."""
    transform_ok: bool
    """Whether every requested frame could be given."""
    track_id: int = -1
    """The track layer's id of the object, stable over its track's life (-1: Algorithm 1's report, no track)."""
    position_covariance: tuple[Vec2, Vec2] | None = None
    """The track's position covariance (m^2) in the sensor frame (None: no track)."""
    velocity_covariance: tuple[Vec2, Vec2] | None = None
    """The track's velocity covariance ((m/s)^2) in the sensor frame (None: no track)."""

    @property
    def map_frame(self) -> str | None:
        return "map" if "map" in self.frames else None

    @property
    def fixed_frame(self) -> str | None:
        return "odom" if "odom" in self.frames else None

    @property
    def base_frame(self) -> str | None:
        return "base_link" if "base_link" in self.frames else None

    def to_dict(self) -> dict[str, Any]:
        """A plain dict of built-in types (JSON-ready)."""
        out = {name: getattr(self, name) for name in _OBJECT_FIELDS}
        out["frames"] = {name: state.to_dict() for name, state in self.frames.items()}
        out["map_frame"] = self.map_frame
        out["fixed_frame"] = self.fixed_frame
        out["base_frame"] = self.base_frame
        return out


_OBJECT_FIELDS = tuple(f.name for f in dataclasses.fields(MovingObject))


@dataclass(frozen=True)
class FrameColumns:
    """Positions, velocities and closest points of all objects of an array in one frame."""

    positions: np.ndarray
    velocities: np.ndarray
    closest_points: np.ndarray

    @property
    def speeds(self) -> np.ndarray:
        return np.hypot(self.velocities[:, 0], self.velocities[:, 1])

    @property
    def velocities_normalized(self) -> np.ndarray:
        speed = self.speeds[:, None]
        return np.divide(self.velocities, speed, out=np.zeros_like(self.velocities), where=speed > 0)


class TableFrames(Mapping[str, FrameColumns]):
    """Frames whose columns are blocks of one table: for frame ``i`` of ``names``, position,
    velocity and closest point are the six columns from ``first + width * i``.

    The :class:`FrameColumns` of a frame are made when it is first read.
    """

    def __init__(self, table: np.ndarray, names: Sequence[str], first: int, width: int) -> None:
        self._table, self._names, self._first, self._width = table, tuple(names), first, width
        self._made: dict[str, FrameColumns] = {}

    def __getitem__(self, name: str) -> FrameColumns:
        made = self._made.get(name)
        if made is None:
            if name not in self._names:
                raise KeyError(name)
            col = self._first + self._width * self._names.index(name)
            t = self._table
            made = self._made[name] = FrameColumns(t[:, col : col + 2], t[:, col + 2 : col + 4], t[:, col + 4 : col + 6])
        return made

    def __contains__(self, name: object) -> bool:
        return name in self._names

    def __iter__(self) -> Iterator[str]:
        return iter(self._names)

    def __len__(self) -> int:
        return len(self._names)


_SCALAR_COLUMNS = (
    "seen_width", "angle_begin", "angle_end", "distance_at_angle_begin",
    "distance_at_angle_end", "distance", "closest_distance",
    "angle_for_closest_distance", "confidence", "width_old",
)


@dataclass(frozen=True)
class MovingObjectArray(Sequence[MovingObject]):
    """The objects a bank reports for one scan (a ``MovingObjectArray`` message).

    Columns have one row per object; ``frames`` maps each available frame
    name (the sensor frame first) to that frame's :class:`FrameColumns`.
    """

    stamp: float
    stamp_old: float
    origin: str
    sensor_frame: str
    frames: Mapping[str, FrameColumns]
    seen_width: np.ndarray
    angle_begin: np.ndarray
    angle_end: np.ndarray
    distance_at_angle_begin: np.ndarray
    distance_at_angle_end: np.ndarray
    distance: np.ndarray
    closest_distance: np.ndarray
    angle_for_closest_distance: np.ndarray
    confidence: np.ndarray
    width_old: np.ndarray
    positions_old: np.ndarray
    beams: np.ndarray
    """(K, 2) first and last beam index of each object in the newest scan (inclusive)."""
    transform_ok: bool = True
    extra: Mapping[str, Any] = field(default_factory=dict)
    track_ids: np.ndarray | None = None
    """(K,) int64 ids of the track layer's tracks (None: Algorithm 1's report, no tracks)."""
    position_covariances: np.ndarray | None = None
    """(K, 2, 2) the tracks' position covariances (m^2), sensor frame."""
    velocity_covariances: np.ndarray | None = None
    """(K, 2, 2) the tracks' velocity covariances ((m/s)^2), sensor frame."""

    # ------------------------------------------------------------- sequence
    def __len__(self) -> int:
        return int(self.confidence.shape[0])

    @overload
    def __getitem__(self, index: int) -> MovingObject: ...
    @overload
    def __getitem__(self, index: slice) -> list[MovingObject]: ...
    def __getitem__(self, index: int | slice) -> MovingObject | list[MovingObject]:
        if isinstance(index, slice):
            return [self._object(i) for i in range(len(self))[index]]
        k = range(len(self))[index]
        return self._object(k)

    def __iter__(self) -> Iterator[MovingObject]:
        return (self._object(i) for i in range(len(self)))

    # -------------------------------------------------------- column access
    @property
    def dt(self) -> float:
        return self.stamp - self.stamp_old

    def frame(self, name: str) -> FrameColumns:
        """Columns in one frame; a clear error lists the frames that are there."""
        try:
            return self.frames[name]
        except KeyError:
            raise KeyError(f"frame {name!r} not in this array; available: {list(self.frames)}") from None

    @property
    def positions(self) -> np.ndarray:
        return self.frames[self.sensor_frame].positions

    @property
    def velocities(self) -> np.ndarray:
        return self.frames[self.sensor_frame].velocities

    @property
    def closest_points(self) -> np.ndarray:
        return self.frames[self.sensor_frame].closest_points

    def with_confidence(self, confidence: np.ndarray) -> MovingObjectArray:
        """A copy with new confidences (used by the confidence enhancer)."""
        confidence = np.asarray(confidence, dtype=float)
        if confidence.shape != self.confidence.shape:
            raise ValueError(f"expected {self.confidence.shape} confidences, got {confidence.shape}")
        return self._replace(confidence=confidence)

    def select(self, keep: np.ndarray) -> MovingObjectArray:
        """A copy holding only the rows where ``keep`` (a boolean mask or index array) selects."""
        frames = {
            name: FrameColumns(c.positions[keep], c.velocities[keep], c.closest_points[keep])
            for name, c in self.frames.items()
        }
        columns = {name: getattr(self, name)[keep] for name in _SCALAR_COLUMNS}
        tracks = {name: None if getattr(self, name) is None else getattr(self, name)[keep] for name in _TRACK_COLUMNS}
        return self._replace(frames=frames, positions_old=self.positions_old[keep], beams=self.beams[keep],
                             **columns, **tracks)

    def _replace(self, **changes: Any) -> MovingObjectArray:
        # A shallow copy with fields set directly: dataclasses.replace re-runs __init__ and is slow here.
        new = object.__new__(type(self))
        new.__dict__.update(self.__dict__, **changes)
        return new

    # ---------------------------------------------------------- conversion
    def _object(self, k: int) -> MovingObject:
        states = {
            name: FrameState(
                frame=name,
                position=_vec(c.positions[k]),
                velocity=_vec(c.velocities[k]),
                velocity_normalized=_vec(_normalized(c.velocities[k])),
                speed=float(np.hypot(*c.velocities[k])),
                closest_point=_vec(c.closest_points[k]),
            )
            for name, c in self.frames.items()
        }
        own = states[self.sensor_frame]
        tracked = self.track_ids is not None
        return MovingObject(
            stamp=self.stamp,
            sensor_frame=self.sensor_frame,
            position=own.position,
            velocity=own.velocity,
            velocity_normalized=own.velocity_normalized,
            speed=own.speed,
            closest_point=own.closest_point,
            frames=states,
            dt=self.dt,
            position_old=_vec(self.positions_old[k]),
            transform_ok=self.transform_ok,
            track_id=int(self.track_ids[k]) if tracked else -1,
            position_covariance=_matrix(self.position_covariances[k]) if tracked else None,
            velocity_covariance=_matrix(self.velocity_covariances[k]) if tracked else None,
            **{name: float(getattr(self, name)[k]) for name in _SCALAR_COLUMNS},
        )

    def to_dict(self) -> dict[str, Any]:
        """The whole array as built-in types (JSON-ready)."""
        return {
            "stamp": self.stamp,
            "origin_node_name": self.origin,
            "sensor_frame": self.sensor_frame,
            "objects": [o.to_dict() for o in self],
        }

    def to_json(self) -> str:
        """One JSON line."""
        return json.dumps(self.to_dict(), separators=(",", ":"))

    @classmethod
    def empty(cls, stamp: float, origin: str, sensor_frame: str, frames: Sequence[str] = ()) -> MovingObjectArray:
        """An array with no objects, with (0, 2) columns in the sensor frame and in each of ``frames``."""
        none2, none = _NONE2, _NONE
        no_columns = FrameColumns(none2, none2, none2)
        return cls(
            stamp=stamp, stamp_old=stamp, origin=origin, sensor_frame=sensor_frame,
            frames=dict.fromkeys((sensor_frame, *frames), no_columns),
            positions_old=none2, beams=_NO_BEAMS,
            **{name: none for name in _SCALAR_COLUMNS},
        )


_TRACK_COLUMNS = ("track_ids", "position_covariances", "velocity_covariances")
_NONE = np.zeros(0)
_NONE2 = np.zeros((0, 2))
_NO_BEAMS = np.zeros((0, 2), dtype=np.intp)
for _empty in (_NONE, _NONE2, _NO_BEAMS):
    _empty.flags.writeable = False


def _vec(v: np.ndarray) -> Vec2:
    return (float(v[0]), float(v[1]))


def _matrix(m: np.ndarray) -> tuple[Vec2, Vec2]:
    return ((float(m[0, 0]), float(m[0, 1])), (float(m[1, 0]), float(m[1, 1])))


def _normalized(v: np.ndarray) -> np.ndarray:
    n = float(np.hypot(v[0], v[1]))
    return v / n if n > 0 else np.zeros(2)


__all__ = ["FrameState", "MovingObject", "MovingObjectArray", "FrameColumns"]
