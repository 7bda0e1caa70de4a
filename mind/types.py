"""Constants with units, named indices and enums shared by every stage.

Values follow the Argoverse 2 motion-forecasting protocol (10 Hz, 5 s observed, 6 s future).
"""

from __future__ import annotations

from enum import Enum, IntEnum
from typing import Final

import numpy as np

# --- time ----------------------------------------------------------------------------------
SAMPLE_RATE_HZ: Final[int] = 10
DT_S: Final[float] = 1.0 / SAMPLE_RATE_HZ
NUM_OBSERVED_STEPS: Final[int] = 50  # 5 s of history, the last one is "now"
NUM_FUTURE_STEPS: Final[int] = 60  # 6 s predicted
NUM_TOTAL_STEPS: Final[int] = NUM_OBSERVED_STEPS + NUM_FUTURE_STEPS  # 110 (11 s)

EGO_TRACK_ID: Final[str] = "AV"

# --- ego actuation bounds (the simulator enforces them; planners bound their controls by them) ----
MAX_JERK_MPS3: Final[float] = 30.0
MAX_STEER_RATE_RADPS: Final[float] = 2.0


class ObjectType(IntEnum):
    """Object types with the same meaning (and order) as ``av2`` ``ObjectType``."""

    VEHICLE = 0
    PEDESTRIAN = 1
    MOTORCYCLIST = 2
    CYCLIST = 3
    BUS = 4
    STATIC = 5
    BACKGROUND = 6
    CONSTRUCTION = 7
    RIDERLESS_BICYCLE = 8
    UNKNOWN = 9

    @property
    def av2_name(self) -> str:
        """The string used in AV2 parquet files (``"vehicle"``, ``"pedestrian"``, ...)."""
        return self.name.lower()

    @classmethod
    def from_av2_name(cls, name: str) -> ObjectType:
        try:
            return cls[name.upper()]
        except KeyError as err:
            raise ValueError(f"unknown AV2 object type {name!r}; known: {[m.av2_name for m in cls]}") from err


# --- what a road user can drive (the prediction metric's plausibility checks, and the bounds the
# predictor's kinematic decoder keeps its futures within) -------------------------------------
#: Largest plausible |longitudinal acceleration| of a road user (m/s^2).
MAX_LON_ACCEL_MPS2: Final[float] = 8.0
#: Largest plausible path curvature per type (1/m): a car or bus turns no tighter than a 4 m
#: radius, a two-wheeler than 2 m; a pedestrian may turn on the spot (no limit).
MAX_CURVATURE_PER_M: Final[dict[ObjectType, float]] = {
    ObjectType.VEHICLE: 0.25, ObjectType.BUS: 0.25, ObjectType.MOTORCYCLIST: 0.5, ObjectType.CYCLIST: 0.5,
}
#: Below this speed (m/s) a road user has no direction of travel (its velocity is noise).
STATIONARY_MPS: Final[float] = 0.5


def curvature_limits(unlimited: float = np.inf, fraction: float = 1.0) -> np.ndarray:
    """Curvature bound per :class:`ObjectType` code, float64 ``[len(ObjectType)]`` (1/m):
    ``fraction`` of :data:`MAX_CURVATURE_PER_M`, ``unlimited`` for the types it does not list."""
    table = np.full(len(ObjectType), float(unlimited))
    for kind, value in MAX_CURVATURE_PER_M.items():
        table[int(kind)] = fraction * value
    return table


class TrackCategory(IntEnum):
    """Track categories, numerically identical to ``av2`` ``TrackCategory``."""

    TRACK_FRAGMENT = 0
    UNSCORED_TRACK = 1
    SCORED_TRACK = 2
    FOCAL_TRACK = 3


class ScenarioKind(str, Enum):
    """Scene families used throughout (Table II groups by these)."""

    HIGHWAY = "highway"
    STREET = "street"
    INTERSECTION = "intersection"

    @classmethod
    def parse(cls, value: str | ScenarioKind) -> ScenarioKind:
        if isinstance(value, ScenarioKind):
            return value
        try:
            return cls(str(value).lower())
        except ValueError as err:
            raise ValueError(
                f"unknown scenario kind {value!r}; expected one of {[k.value for k in cls]}"
            ) from err


class LaneType(IntEnum):
    """AV2 lane types."""

    VEHICLE = 0
    BIKE = 1
    BUS = 2


# Oriented-box footprint (length, width) in metres per object type, used for collision checks
# (AV2 tracks carry no box size). Values follow common AV2 practice.
BOX_SIZE_M: Final[dict[ObjectType, tuple[float, float]]] = {
    ObjectType.VEHICLE: (4.6, 1.9),
    ObjectType.PEDESTRIAN: (0.6, 0.6),
    ObjectType.MOTORCYCLIST: (2.0, 0.8),
    ObjectType.CYCLIST: (1.8, 0.7),
    ObjectType.BUS: (11.0, 2.6),
    ObjectType.STATIC: (4.6, 1.9),  # AV2 "static" tracks are mostly parked vehicles
    ObjectType.BACKGROUND: (1.0, 1.0),
    ObjectType.CONSTRUCTION: (1.0, 1.0),
    ObjectType.RIDERLESS_BICYCLE: (1.8, 0.7),
    ObjectType.UNKNOWN: (1.0, 1.0),
}


def box_sizes(object_types: np.ndarray) -> np.ndarray:
    """Per-agent (length, width) in metres for an int array of :class:`ObjectType` values.

    Args:
        object_types: int array ``[...]``.
    Returns:
        float array ``[..., 2]``.
    """
    table = np.array([BOX_SIZE_M[ObjectType(i)] for i in range(len(ObjectType))], dtype=np.float64)
    return table[np.asarray(object_types, dtype=np.int64)]


def wrap_angle(angle):
    """Wrap angles (numpy or torch) to [-pi, pi)."""
    return (angle + np.pi) % (2 * np.pi) - np.pi
