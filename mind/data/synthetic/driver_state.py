"""State, parameters and world of the reactive drivers (:func:`mind.data.synthetic.drivers.step`).

Every array in :class:`SimState` and :class:`DriverParams` is per agent ``[A]`` (or ``[A, A]``
per ordered pair); :class:`PairView` gathers the layout's pair table for the agents' routes.
Pairwise constants derived from the parameters or the routes are cached properties, computed
once per parameter set or route assignment instead of once per step.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, replace
from typing import Final

import numpy as np

from mind.data.synthetic.layouts import Layout
from mind.data.synthetic.route_tables import Relation
from mind.types import DT_S

#: Lateral clearance (m) added to the mean width of two agents for a lateral overlap.
LATERAL_MARGIN_M: Final[float] = 0.3
#: Conflicts closer than this (m) to both agents' fronts are decided (gap acceptance).
DECISION_RANGE_M: Final[float] = 40.0
#: A yielding agent stops this far (m) before the conflict zone.
STOP_MARGIN_M: Final[float] = 1.5
# plain ints of :class:`Relation` for the hot path (enum attribute access is slow)
FOLLOW: Final[int] = int(Relation.FOLLOW)
MERGE: Final[int] = int(Relation.MERGE)
CROSS: Final[int] = int(Relation.CROSS)
OPPOSITE: Final[int] = int(Relation.OPPOSITE)


@dataclass(frozen=True)
class DriverParams:
    """Per-agent driver settings (all ``[A]``).

    Attributes:
        desired_speed: IDM ``v0`` (m/s).
        headway_s: IDM time headway ``T`` (s).
        min_gap_m: IDM jam distance ``s0`` (m).
        max_accel: IDM ``a`` (m/s^2).
        comfort_decel: IDM ``b`` (m/s^2).
        critical_gap_s: gap acceptance at conflicts (s).
        politeness: MOBIL politeness factor.
        style: int 0 timid, 1 normal, 2 aggressive (the latent style).
        length_m, width_m: footprint (m).
        is_static, is_ped: bool.
        enter_step: int step at which the agent appears at its route start (0: present at once).
        desired_lane: int highway lane the driver wants (``-1``: none).
        is_ramp: bool starts on the highway on-ramp.
    """

    desired_speed: np.ndarray
    headway_s: np.ndarray
    min_gap_m: np.ndarray
    max_accel: np.ndarray
    comfort_decel: np.ndarray
    critical_gap_s: np.ndarray
    politeness: np.ndarray
    style: np.ndarray
    length_m: np.ndarray
    width_m: np.ndarray
    is_static: np.ndarray
    is_ped: np.ndarray
    enter_step: np.ndarray
    desired_lane: np.ndarray
    is_ramp: np.ndarray

    # pairwise constants derived once per parameter set (not fields)
    @functools.cached_property
    def pair_half_length(self) -> np.ndarray:
        return 0.5 * (self.length_m[:, None] + self.length_m[None, :])

    @functools.cached_property
    def pair_width(self) -> np.ndarray:
        return 0.5 * (self.width_m[:, None] + self.width_m[None, :]) + LATERAL_MARGIN_M

    @functools.cached_property
    def off_diagonal(self) -> np.ndarray:
        return ~np.eye(len(self.length_m), dtype=bool)

    @functools.cached_property
    def row_before_column(self) -> np.ndarray:
        return np.triu(np.ones((len(self.length_m),) * 2, bool), 1)

    @functools.cached_property
    def all_pairs(self) -> np.ndarray:
        return np.ones((len(self.length_m),) * 2, bool)

    @functools.cached_property
    def no_pairs(self) -> np.ndarray:
        return np.zeros((len(self.length_m),) * 2, bool)

    @functools.cached_property
    def idm_root(self) -> np.ndarray:
        """``[A]`` IDM ``2 sqrt(a b)``."""
        return 2.0 * np.sqrt(self.max_accel * self.comfort_decel)

    @functools.cached_property
    def half_length(self) -> np.ndarray:
        return 0.5 * self.length_m

    @functools.cached_property
    def any_static(self) -> bool:
        return bool(self.is_static.any())

    @functools.cached_property
    def agent_index(self) -> np.ndarray:
        return np.arange(len(self.length_m))

    @functools.cached_property
    def index_below(self) -> np.ndarray:
        """bool ``[A, A]``: column index < row index."""
        idx = np.arange(len(self.length_m))
        return idx[None, :] < idx[:, None]


@dataclass(frozen=True)
class PairView:
    """The layout's :class:`~mind.data.synthetic.route_tables.PairTable` gathered for the agents' routes ``[A, A]``."""

    relation: np.ndarray
    zone_start_m: np.ndarray
    zone_end_m: np.ndarray
    offset_m: np.ndarray
    lateral_m: np.ndarray
    priority: np.ndarray
    has_conflicts: bool = True
    has_opposite: bool = True

    # relation masks and constants derived once per route assignment (not fields)
    @functools.cached_property
    def opposite(self) -> np.ndarray:
        return self.relation == OPPOSITE

    @functools.cached_property
    def follow(self) -> np.ndarray:
        return self.relation == FOLLOW

    @functools.cached_property
    def shared(self) -> np.ndarray:
        return (self.relation == FOLLOW) | (self.relation == MERGE)

    @functools.cached_property
    def conflict(self) -> np.ndarray:
        return (self.relation == CROSS) | (self.relation == MERGE)

    @functools.cached_property
    def all_follow(self) -> bool:
        """Every pair shares one lane from the start (a single route, e.g. the highway)."""
        return bool(self.follow.all())

    @functools.cached_property
    def proj_sign(self) -> np.ndarray:
        """``[A, A]`` ``-1`` on opposite pairs else ``+1``: ``proj = sign * s_j + proj_offset``."""
        return np.where(self.opposite, -1.0, 1.0)

    @functools.cached_property
    def proj_offset(self) -> np.ndarray:
        return np.where(self.opposite, self.offset_m, -self.offset_m)

    @functools.cached_property
    def lateral_offset(self) -> np.ndarray:
        """``[A, A]`` ``lateral_m`` on opposite pairs else 0: ``lat = sign * d_j + lateral_offset``."""
        return np.where(self.opposite, self.lateral_m, 0.0)

    @functools.cached_property
    def zone_end_t(self) -> np.ndarray:
        return np.ascontiguousarray(self.zone_end_m.T)

    @functools.cached_property
    def decision_start_m(self) -> np.ndarray:
        return self.zone_start_m - DECISION_RANGE_M

    @functools.cached_property
    def stop_line_m(self) -> np.ndarray:
        return self.zone_start_m - STOP_MARGIN_M

    @functools.cached_property
    def yields(self) -> np.ndarray:
        return self.priority < 0

    @functools.cached_property
    def equal_rights(self) -> np.ndarray:
        return self.priority == 0

    @staticmethod
    def gather(layout: Layout, route: np.ndarray) -> PairView:
        pt = layout.pairs
        ix = np.ix_(route, route)
        relation = pt.relation[ix]
        return PairView(
            has_conflicts=bool(np.any((relation == CROSS) | (relation == MERGE))),
            has_opposite=bool(np.any(relation == OPPOSITE)),
            relation=relation,
            zone_start_m=pt.zone_start_m[ix],
            zone_end_m=pt.zone_end_m[ix],
            offset_m=pt.offset_m[ix],
            lateral_m=pt.lateral_m[ix],
            priority=pt.priority[ix],
        )


@dataclass(frozen=True)
class World:
    """What a step needs besides the state: the layout and scene-fixed obstacles.

    Attributes:
        layout: the road layout.
        pass_start_m, pass_end_m: street: arc-length span (rear of first to front of last) of the
            parked cars on route 0 (``nan`` without parked cars).
        dt_s: step length.
    """

    layout: Layout
    pass_start_m: float = float("nan")
    pass_end_m: float = float("nan")
    dt_s: float = DT_S


@dataclass(frozen=True)
class SimState:
    """Simulation state at one step.

    Attributes:
        step: step index.
        route: int64 ``[A]`` route index into the layout's route table.
        s, d, e, v, accel: float64 ``[A]`` arc length (m), lateral offset (m), heading error (rad),
            speed (m/s), last acceleration command (m/s^2).
        d_target: float64 ``[A]`` lateral target (m).
        active: bool ``[A]`` present in the scene now.
        done: bool ``[A]`` has left the scene (end of route).
        order: int8 ``[A, A]`` conflict decision: ``+1`` row agent goes first, ``-1`` column agent.
        latched: bool ``[A, A]`` the decision is final.
        passing: bool ``[A]`` committed to a pass through the oncoming lane.
        lane_change_timer: float64 ``[A]`` seconds until the next lane change may start.
        pairs: :class:`PairView` for ``route``.
    """

    step: int
    route: np.ndarray
    s: np.ndarray
    d: np.ndarray
    e: np.ndarray
    v: np.ndarray
    accel: np.ndarray
    d_target: np.ndarray
    active: np.ndarray
    done: np.ndarray
    order: np.ndarray
    latched: np.ndarray
    passing: np.ndarray
    lane_change_timer: np.ndarray
    pairs: PairView

    @property
    def maneuvering(self) -> np.ndarray:
        """bool ``[A]``: changing lanes or passing (the agent may leave its lane)."""
        return self.passing | (np.abs(self.d_target - self.d) > 0.1)


def new_state(**fields: object) -> SimState:
    """A :class:`SimState` from all its fields (the frozen dataclass ``__init__`` costs a few
    microseconds per field, which matters at one state per agent step)."""
    st = object.__new__(SimState)
    st.__dict__.update(fields)
    return st


def initial_state(layout: Layout, route: np.ndarray, s: np.ndarray, d: np.ndarray, v: np.ndarray,
                  active: np.ndarray, e: np.ndarray | None = None) -> SimState:
    """State at step 0 for agents on ``route`` at ``(s, d)`` with speed ``v`` (all ``[A]``)."""
    a = len(route)
    return SimState(
        step=0,
        route=np.asarray(route, np.int64),
        s=np.asarray(s, np.float64),
        d=np.asarray(d, np.float64),
        e=np.zeros(a) if e is None else np.asarray(e, np.float64),
        v=np.asarray(v, np.float64),
        accel=np.zeros(a),
        d_target=np.asarray(d, np.float64).copy(),
        active=np.asarray(active, bool),
        done=np.zeros(a, bool),
        order=np.zeros((a, a), np.int8),
        latched=np.zeros((a, a), bool),
        passing=np.zeros(a, bool),
        lane_change_timer=np.zeros(a),
        pairs=PairView.gather(layout, np.asarray(route, np.int64)),
    )


def with_routes(state: SimState, layout: Layout, route: np.ndarray) -> SimState:
    """The same state with new routes (same arc lengths; used when intents are re-drawn)."""
    route = np.asarray(route, np.int64)
    return replace(state, route=route, pairs=PairView.gather(layout, route))
