"""Reactive rule-based drivers: a pure, vectorised ``step(state, world, params) -> state``.

Every agent follows a route of its :class:`~mind.data.synthetic.layouts.Layout` as a kinematic
bicycle written in the route's Frenet frame: state ``(s, d, e, v)`` = arc length, lateral offset
(left positive), heading relative to the route tangent, speed. Per step of ``dt`` (10 Hz)::

    v'  = clip(v + a dt, 0, .)           travel = (v + v') / 2 * dt
    s' += travel * cos(e) / (1 - k_ref d)
    d' += travel * sin(e)
    e' += travel * kappa - k_ref * ds

The curvature command ``kappa = k_ref + (e_des - e) / L_e`` tracks the route (``k_ref`` is the
route curvature) and a lateral target ``d_target`` (a lane change, a pass) through a
desired heading ``e_des = clip((d_target - d) / (3 L_e), +-e_max)``; its feedback part is bounded
by ``min(0.2 1/m, 2 m/s^2 / v^2)`` and ``e_max`` by a 1.2 m/s lateral speed. With
``d_target = 0`` and ``d = e = 0`` the agent tracks the route exactly.

Longitudinal control is IDM (Treiber) against the most constraining of: leaders on shared lanes
that overlap laterally (an oncoming car in the agent's lane counts as a leader closing at
``-v``), stop points in front of conflict zones the agent must yield at, the end of a highway
acceleration lane, and the route's curvature speed limit; the command is clipped to
``[-5, a_max]`` m/s^2.

Conflicts (crossing or merging routes, crosswalks) are resolved per pair by gap acceptance:
the agent without the right of way (or, on equal rights, the later arrival) goes first only if
it reaches the conflict zone at least its style's critical gap (s) ahead of the other; an agent
that can no longer stop comfortably (3.5 m/s^2) is committed and goes first; a decision is
re-evaluated every step (with hysteresis) until one of the two commits, then latched until the
zone is cleared. Agents queued behind a slow leader yield.

Family behaviour (reconsidered every 0.3 s): highway drivers change lanes MOBIL-style
(incentive with politeness, a safety bound on the new follower's braking, a latent desired lane,
mandatory merges from the on-ramp acceleration lane); street drivers pass parked cars through
the oncoming lane when the oncoming gap is accepted, else wait behind them. Leaders are
detected by lateral overlap now or at either agent's lateral target, so a lane change or a
pass is seen by the other drivers from its start.

Every array in :class:`SimState` and :class:`DriverParams` is per agent ``[A]`` (or ``[A, A]``
per ordered pair); the step has no Python loop over agents. The closed-loop simulator can drive
an agent externally (the ego) by overwriting its ``(s, d, e, v)`` in the state before each step.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, replace
from typing import Final

import numpy as np

from mind.data.synthetic.layouts import Layout, Relation
from mind.types import DT_S, ScenarioKind

MAX_BRAKE_MPS2: Final[float] = 5.0
COMMIT_BRAKE_MPS2: Final[float] = 3.5
DECISION_RANGE_M: Final[float] = 40.0
STOP_MARGIN_M: Final[float] = 1.5
DECISION_HYSTERESIS_S: Final[float] = 0.5
LATERAL_MARGIN_M: Final[float] = 0.3
MAX_FEEDBACK_CURVATURE: Final[float] = 0.2
MAX_FEEDBACK_LAT_ACCEL_MPS2: Final[float] = 2.0
MAX_LATERAL_SPEED_MPS: Final[float] = 1.2
MOBIL_THRESHOLD_MPS2: Final[float] = 0.3
MOBIL_SAFE_BRAKE_MPS2: Final[float] = 3.0
LANE_CHANGE_COOLDOWN_S: Final[float] = 4.0
LANE_CHOICE_PERIOD_STEPS: Final[int] = 3  # lane choice and pass decisions every 0.3 s
PARKED_WAIT_EXTRA_M: Final[float] = 5.0
PASS_TRIGGER_M: Final[float] = 25.0
PASS_CLEAR_M: Final[float] = 5.0
# plain ints of :class:`Relation` for the hot path (enum attribute access is slow)
_FOLLOW: Final[int] = int(Relation.FOLLOW)
_MERGE: Final[int] = int(Relation.MERGE)
_CROSS: Final[int] = int(Relation.CROSS)
_OPPOSITE: Final[int] = int(Relation.OPPOSITE)
_LANE_STEPS: Final[np.ndarray] = np.array([[-1, 0, 1]])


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
    """The layout's :class:`~mind.data.synthetic.layouts.PairTable` gathered for the agents' routes ``[A, A]``."""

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
        return self.relation == _OPPOSITE

    @functools.cached_property
    def follow(self) -> np.ndarray:
        return self.relation == _FOLLOW

    @functools.cached_property
    def shared(self) -> np.ndarray:
        return (self.relation == _FOLLOW) | (self.relation == _MERGE)

    @functools.cached_property
    def conflict(self) -> np.ndarray:
        return (self.relation == _CROSS) | (self.relation == _MERGE)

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
            has_conflicts=bool(np.any((relation == _CROSS) | (relation == _MERGE))),
            has_opposite=bool(np.any(relation == _OPPOSITE)),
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


_I8_ONE: Final = np.int8(1)
_I8_MINUS_ONE: Final = np.int8(-1)
_I8_ZERO: Final = np.int8(0)


def _lookup(table: np.ndarray, route: np.ndarray, s: np.ndarray, ds: float) -> np.ndarray:
    """Linear interpolation of ``table[R, N, C]`` at arc lengths ``s [A]`` on routes ``route [A]`` -> ``[A, C]``."""
    n = table.shape[1]
    x = np.minimum(np.maximum(s / ds, 0.0), n - 1.001)
    i0 = x.astype(np.int64)
    f = (x - i0)[:, None]
    flat = table.reshape(-1, table.shape[2])
    idx = route * n + i0
    return flat[idx] * (1.0 - f) + flat[idx + 1] * f


def idm_interaction(v, v_lead, gap, s0, headway, a_max, b):
    """IDM interaction term ``(s*/gap)^2`` (broadcasts; ``gap = inf`` gives 0)."""
    s_star = s0 + np.maximum(0.0, v * headway + v * (v - v_lead) / (2.0 * np.sqrt(a_max * b)))
    return (s_star / np.maximum(gap, 0.05)) ** 2


def _idm_accel(v, v0, v_lead, gap, p_s0, p_t, a_max, b):
    return a_max * (1.0 - (v / np.maximum(v0, 0.1)) ** 4 - idm_interaction(v, v_lead, gap, p_s0, p_t, a_max, b))


def _pair_geometry(state: SimState, p: DriverParams, lateral: bool):
    """Pair geometry ``[A, A]``: ``(proj, overlap, gap, ahead)``; ``proj[i, j]`` is agent ``j``'s
    position on ``i``'s route (m), ``gap`` the bumper gap (m), ``overlap`` lateral overlap now or
    at either agent's lateral target."""
    pv = state.pairs
    s, d = state.s, state.d
    s_col = s[:, None]
    if pv.has_opposite:
        sign = pv.proj_sign
        proj = sign * s[None, :] + pv.proj_offset
    else:
        proj = s[None, :] - pv.offset_m
    if lateral:
        dt = state.d_target
        lat = sign * d[None, :] + pv.lateral_offset if pv.has_opposite else d[None, :]
        d_col = d[:, None]
        if not (dt == d).all():
            lat_t = sign * dt[None, :] + pv.lateral_offset if pv.has_opposite else dt[None, :]
            dt_col = dt[:, None]
            # lateral overlap now or at either agent's lateral target (lane changes, passes)
            sep = np.minimum(
                np.minimum(np.abs(lat - d_col), np.abs(lat_t - d_col)),
                np.minimum(np.abs(lat - dt_col), np.abs(lat_t - dt_col)),
            )
            overlap = sep < p.pair_width
        else:  # nobody is moving sideways
            overlap = np.abs(lat - d_col) < p.pair_width
    else:  # every agent on its route centre
        overlap = p.all_pairs
    gap = proj - s_col - p.pair_half_length
    ahead = proj > s_col
    return proj, overlap, gap, ahead


def _decide(state, p, pv, pair_ok, front, rear, lead_follow_slow):
    """Gap-acceptance decisions for conflicting pairs; returns (order, latched, entered, cleared).

    ``lead_follow_slow`` is a callable giving bool ``[A, A]`` slow leaders on a shared lane
    (evaluated only when some conflicting pair is within the decision range).
    """
    de = pv.zone_start_m - front[:, None]
    entered = de < 0.0
    cleared = rear[:, None] > pv.zone_end_m
    conf = pair_ok & pv.conflict & ~(cleared | cleared.T)
    decide = conf & (np.minimum(de, de.T) < DECISION_RANGE_M)
    keep = state.latched & conf
    order0 = state.order
    if not decide.any():  # nothing to decide: latched decisions stay, the others are reset
        return np.where(keep, order0, _I8_ZERO), keep, entered, cleared
    v = state.v
    queued = lead_follow_slow().any(axis=1)
    t_arr = np.maximum(de, 0.0) / np.maximum(v, 0.5)[:, None]
    t_arr = np.where(queued[:, None] & ~entered, 1e3, t_arr)
    commit = de < (v**2 / (2.0 * COMMIT_BRAKE_MPS2) + 0.5)[:, None]
    t_j, commit_j = t_arr.T, commit.T
    earlier = (t_arr < t_j) | ((t_arr == t_j) & p.row_before_column)
    cand = pv.yields | (pv.equal_rights & ~earlier)
    crit = p.critical_gap_s
    i_go = (t_j - t_arr) >= crit[:, None] + np.where(order0 == -1, DECISION_HYSTERESIS_S, 0.0)
    j_go = (t_arr - t_j) >= crit[None, :] + np.where(order0 == 1, DECISION_HYSTERESIS_S, 0.0)
    i_first = np.where(cand, i_go, ~j_go)
    # both committed: the earlier goes first; one committed: it goes first
    i_first = np.where(commit_j, commit & earlier, commit | i_first)
    fresh = np.where(decide, np.where(i_first, _I8_ONE, _I8_MINUS_ONE), _I8_ZERO)
    order = np.where(keep, order0, fresh)
    latched = keep | (decide & (commit | commit_j))
    return order, latched, entered, cleared


def _highway_lateral(state, world, p, mov, gap, ahead, pair_ok, half, front, v0_eff):
    """MOBIL lane choice; returns the new ``d_target`` and lane-change timer."""
    lay = world.layout
    w = lay.lane_width_m
    n = lay.num_lanes
    s, d, v = state.s, state.d, state.v
    has_ramp = lay.has_ramp
    centres = (np.arange(n + 1) - 1) * w  # K = n + 1 lanes, K index 0 is the acceleration lane
    reach = 0.5 * w + 0.5 * p.width_m[:, None] - 0.3
    occ = (np.abs(d[:, None] - centres[None, :]) < reach) | (np.abs(state.d_target[:, None] - centres[None, :]) < reach)
    cur = np.minimum(np.maximum(np.rint(state.d_target / w).astype(np.int64) + 1, 0), n)
    cand = cur[:, None] + _LANE_STEPS  # right, stay, left  [A, 3]
    valid = (cand >= 1) & (cand <= n)
    valid[:, 1] = True
    occ_c = occ.T[np.minimum(np.maximum(cand, 0), n)] & pair_ok[:, None, :]  # [A, 3, A]
    g = gap[:, None, :]
    ahead3 = ahead[:, None, :]
    lg = np.where(occ_c & ahead3, g, np.inf)
    li = np.argmin(lg, axis=-1)
    lgap = lg.min(axis=-1)
    lv = v[li]
    if has_ramp:
        wall = np.where(cand == 0, lay.aux_end_m - front[:, None], np.inf)
        use_wall = wall < lgap
        lgap = np.where(use_wall, wall, lgap)
        lv = np.where(use_wall, 0.0, lv)
    bg = np.where(occ_c & ~ahead3, -g - 2.0 * half[:, None, :], np.inf)
    fi = np.argmin(bg, axis=-1)
    bgap = bg.min(axis=-1)
    has_f = np.isfinite(bgap)
    pa = (p.desired_speed, p.min_gap_m, p.headway_s, p.max_accel, p.comfort_decel)

    def acc(i_v, i_v0, lead_v, lead_gap, who):
        return _idm_accel(i_v, i_v0, lead_v, lead_gap, pa[1][who], pa[2][who], pa[3][who], pa[4][who])

    ar = p.agent_index[:, None]
    a_self = acc(v[:, None], v0_eff[:, None], lv, lgap, ar)
    v_fi = v[fi]
    v0_fi = pa[0][fi]
    a_f_new = np.where(has_f, acc(v_fi, v0_fi, v[:, None], bgap, fi), 0.0)
    a_f_old = np.where(has_f, acc(v_fi, v0_fi, lv, bgap + p.length_m[:, None] + lgap, fi), 0.0)
    safe = (~has_f | ((a_f_new > -MOBIL_SAFE_BRAKE_MPS2) & (bgap > 1.0 + 0.3 * v_fi))) & (lgap > 2.0 + 0.3 * v[:, None])
    desired = p.desired_lane[:, None] + 1
    toward = np.where(p.desired_lane[:, None] >= 0, np.sign(desired - cur[:, None]) * (cand - cur[:, None]), 0)
    bias = 1.0 * toward
    if has_ramp:
        in_aux_range = (s > lay.ramp_end_m) & (s < lay.aux_end_m)
        aux_now = cur == 0
        bias = np.where(aux_now[:, None] & in_aux_range[:, None], np.where(cand == 1, 3.0, bias), bias)
    gain = a_self - a_self[:, 1:2] + p.politeness[:, None] * (a_f_new - a_f_old) + bias
    ok = valid & safe & (gain > MOBIL_THRESHOLD_MPS2)
    ok[:, 1] = False
    gain = np.where(ok, gain, -np.inf)
    best = np.argmax(gain, axis=1)
    changing = np.abs(state.d_target - d) > 0.25
    eligible = mov & ~changing & (state.lane_change_timer <= 0.0) & np.isfinite(gain.max(axis=1))
    if has_ramp:
        ramp_curve = p.is_ramp & (s < lay.ramp_end_m)
        eligible &= ~ramp_curve
        steer = mov & ~ramp_curve
    else:
        steer = mov
    new_lane = np.where(eligible, cand[p.agent_index, best], cur)
    d_target = np.where(steer, (new_lane - 1) * w, state.d_target)
    timer = np.where(eligible, LANE_CHANGE_COOLDOWN_S, state.lane_change_timer - world.dt_s)
    return d_target, timer


def _street_lateral(state, world, p, mov, proj, pair_ok, ahead, front, rear):
    """Passing the parked cars of route 0 through the oncoming lane; returns ``(d_target, passing)``."""
    lay = world.layout
    w = lay.lane_width_m
    if not np.isfinite(world.pass_start_m):
        return state.d_target, state.passing
    v = state.v
    on_route = mov & (state.route == 0) & ~p.is_ped
    dist = world.pass_start_m - front
    done = rear > world.pass_end_m + PASS_CLEAR_M
    passing = state.passing & ~done
    candidate = on_route & ~passing & (dist < PASS_TRIGGER_M) & ~done & (state.d < 0.5)
    d_need = world.pass_end_m + PASS_CLEAR_M + p.length_m - rear
    t_need = d_need / np.maximum(v, 5.0) + 0.5
    end_pt = world.pass_end_m + PASS_CLEAR_M + p.length_m
    oncoming = state.pairs.opposite & pair_ok & ahead
    clear = (proj - 0.5 * p.length_m[None, :] - v[None, :] * t_need[:, None] - end_pt[:, None]
             > 0.5 * p.critical_gap_s[:, None] * v[None, :] + 5.0)
    ok = np.all(clear | ~oncoming, axis=1)
    passing = passing | (candidate & ok)
    d_target = np.where(on_route, np.where(passing, w, 0.0), state.d_target)
    return d_target, passing


def step(state: SimState, world: World, p: DriverParams) -> SimState:
    """Advance every agent by one step (pure; see the module docstring)."""
    lay = world.layout
    rt = lay.routes
    dt = world.dt_s
    kind = lay.kind
    route, s, d, e, v = state.route, state.s, state.d, state.e, state.v
    pv = state.pairs
    half_len = p.half_length
    # agents due to appear enter when their route start is clear
    act0 = state.active
    pending = ~act0 & ~state.done & (state.step + 1 >= p.enter_step)
    proj, overlap, gap, ahead = _pair_geometry(state, p, kind is not ScenarioKind.INTERSECTION)
    v_col = v[:, None]
    if pending.any():
        near = pv.shared & overlap & p.off_diagonal & (np.abs(proj - s[:, None]) < p.pair_half_length + 8.0 + v_col * 1.5)
        earlier_pending = pending[None, :] & p.index_below
        pending = pending & ~(near & (act0[None, :] | earlier_pending)).any(axis=1)
        act = act0 | pending
    else:
        act = act0
    pair_ok = act[:, None] & act[None, :] & p.off_diagonal
    mov = act & ~p.is_static
    front = s + half_len
    rear = s - half_len
    k_ref, v_lim = _lookup(rt.profile, route, s, rt.ds_m).T
    v0_eff = np.minimum(p.desired_speed, v_lim)

    in_shared_j = (rear[None, :] < pv.zone_end_t) & (front[:, None] > pv.decision_start_m)
    base_lead = pair_ok & ahead if overlap is p.all_pairs else pair_ok & overlap & ahead
    if pv.has_conflicts:
        def slow() -> np.ndarray:
            return base_lead & pv.follow & in_shared_j & (v < 2.0)[None, :] & (gap < (10.0 + 1.5 * v)[:, None])

        order, latched, entered, cleared = _decide(state, p, pv, pair_ok, front, rear, slow)
    else:
        order, latched = state.order, state.latched
        entered = front[:, None] > pv.zone_start_m
    j_first = order == -1
    if pv.all_follow:  # shared and follow everywhere
        lead_rule = in_shared_j
    else:
        lead_rule = pv.shared & in_shared_j & (pv.follow | j_first | (entered & entered.T))
    if pv.has_opposite:
        lead_rule = lead_rule | pv.opposite
    lead = base_lead & lead_rule
    if p.any_static:
        wait_extra = np.where(p.is_static[None, :] & ~state.passing[:, None], PARKED_WAIT_EXTRA_M, 0.0)
        lead_gap = gap - wait_extra
    else:
        lead_gap = gap
    if pv.has_conflicts:
        stop = pair_ok & pv.conflict & j_first & ~cleared.T & ~entered & ~lead
        g_all = np.where(lead, lead_gap, np.where(stop, pv.stop_line_m - front[:, None], np.inf))
    else:
        g_all = np.where(lead, lead_gap, np.inf)
    v_lead = np.where(lead, pv.proj_sign * v[None, :] if pv.has_opposite else v[None, :], 0.0)

    d_target, timer, passing = state.d_target, state.lane_change_timer, state.passing
    wall = None
    if kind is ScenarioKind.HIGHWAY:
        if state.step % LANE_CHOICE_PERIOD_STEPS == 0:
            d_target, timer = _highway_lateral(state, world, p, mov, gap, ahead, pair_ok, p.pair_half_length, front,
                                               v0_eff)
        else:
            timer = state.lane_change_timer - dt
        if lay.has_ramp:
            in_aux = d < -0.5 * lay.lane_width_m
            wall = np.where(in_aux & (s < lay.aux_end_m), lay.aux_end_m - front, np.inf)
    elif kind is ScenarioKind.STREET and state.step % LANE_CHOICE_PERIOD_STEPS == 0:
        d_target, passing = _street_lateral(state, world, p, mov, proj, pair_ok, ahead, front, rear)

    # IDM against the most constraining leader (interaction term (s*/gap)^2, maximised over leaders)
    v_t = v * p.headway_s
    s0 = p.min_gap_m[:, None]
    root = p.idm_root
    s_star = s0 + np.maximum(0.0, v_t[:, None] + v_col * (v_col - v_lead) / root[:, None])
    inter = ((s_star / np.maximum(g_all, 0.05)) ** 2).max(axis=1)
    if wall is not None:  # the end of the acceleration lane, a standing obstacle
        s_wall = p.min_gap_m + np.maximum(0.0, v_t + v * v / root)
        inter = np.maximum(inter, (s_wall / np.maximum(wall, 0.05)) ** 2)
    acc = p.max_accel * (1.0 - (v / np.maximum(v0_eff, 0.1)) ** 4 - inter)
    acc = np.where(v > v_lim, np.minimum(acc, 1.5 * (v_lim - v)), acc)
    acc = np.minimum(np.maximum(acc, -MAX_BRAKE_MPS2), p.max_accel)
    acc = np.where(mov, acc, 0.0)

    # lateral control (bicycle curvature command in the route frame)
    preview = np.maximum(3.0, 0.5 * v)
    e_max = np.minimum(0.3, MAX_LATERAL_SPEED_MPS / np.maximum(v, 1.0))
    e_des = np.minimum(np.maximum((d_target - d) / (3.0 * preview), -e_max), e_max)
    fb_max = np.minimum(MAX_FEEDBACK_CURVATURE, MAX_FEEDBACK_LAT_ACCEL_MPS2 / np.maximum(v, 0.1) ** 2)
    kappa = k_ref + np.minimum(np.maximum((e_des - e) / preview, -fb_max), fb_max)

    v_new = np.where(mov, np.maximum(v + acc * dt, 0.0), v)
    travel = np.where(mov, 0.5 * (v + v_new) * dt, 0.0)
    ds = travel * np.cos(e) / np.maximum(1.0 - k_ref * d, 0.5)
    s_new = s + ds
    d_new = d + travel * np.sin(e)
    e_new = e + travel * kappa - k_ref * ds
    if kind is ScenarioKind.HIGHWAY and lay.has_ramp:  # the ramp curve is followed exactly
        on_curve = p.is_ramp & (s_new < lay.ramp_end_m)
        if on_curve.any():
            span = lay.ramp_end_m - lay.ramp_start_m
            u = np.minimum(np.maximum((s_new - lay.ramp_start_m) / span, 0.0), 1.0)
            amp = lay.ramp_lateral_m + lay.lane_width_m
            d_curve = -lay.lane_width_m + amp * 0.5 * (1.0 + np.cos(np.pi * u))
            e_curve = np.arctan(-amp * 0.5 * np.pi / span * np.sin(np.pi * u))
            d_new = np.where(on_curve, d_curve, d_new)
            e_new = np.where(on_curve, e_curve, e_new)
            d_target = np.where(on_curve, -lay.lane_width_m, d_target)
    left = act & (s_new + half_len > rt.length_m[route])
    return _new_state(
        step=state.step + 1,
        route=route,
        s=s_new,
        d=d_new,
        e=e_new,
        v=v_new,
        accel=acc,
        d_target=d_target,
        active=act & ~left,
        done=state.done | left,
        order=order,
        latched=latched,
        passing=passing,
        lane_change_timer=timer,
        pairs=pv,
    )


def _new_state(**fields: object) -> SimState:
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


def route_poses(layout: Layout, route: np.ndarray, s: np.ndarray, d: np.ndarray, e: np.ndarray):
    """Map-frame poses of Frenet states (any matching shapes): ``(xy [..., 2], heading [...])``."""
    rt = layout.routes
    x = np.clip(s / rt.ds_m, 0.0, rt.xy.shape[1] - 1.001)
    i0 = x.astype(np.int64)
    f = x - i0
    xy = rt.xy[route, i0] * (1.0 - f)[..., None] + rt.xy[route, i0 + 1] * f[..., None]
    h_ref = rt.heading[route, i0] * (1.0 - f) + rt.heading[route, i0 + 1] * f
    normal = np.stack([-np.sin(h_ref), np.cos(h_ref)], axis=-1)
    return xy + d[..., None] * normal, h_ref + e
