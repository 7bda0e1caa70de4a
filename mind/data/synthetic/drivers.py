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

    @staticmethod
    def gather(layout: Layout, route: np.ndarray) -> PairView:
        pt = layout.pairs
        ix = np.ix_(route, route)
        relation = pt.relation[ix]
        return PairView(
            has_conflicts=bool(np.any((relation == _CROSS) | (relation == _MERGE))),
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


def _lookup(table: np.ndarray, route: np.ndarray, s: np.ndarray, ds: float) -> np.ndarray:
    """Linear interpolation of ``table[R, N, C]`` at arc lengths ``s [A]`` on routes ``route [A]`` -> ``[A, C]``."""
    x = np.clip(s / ds, 0.0, table.shape[1] - 1.001)
    i0 = x.astype(np.int64)
    f = (x - i0)[:, None]
    return table[route, i0] * (1.0 - f) + table[route, i0 + 1] * f


def idm_interaction(v, v_lead, gap, s0, headway, a_max, b):
    """IDM interaction term ``(s*/gap)^2`` (broadcasts; ``gap = inf`` gives 0)."""
    s_star = s0 + np.maximum(0.0, v * headway + v * (v - v_lead) / (2.0 * np.sqrt(a_max * b)))
    return (s_star / np.maximum(gap, 0.05)) ** 2


def _idm_accel(v, v0, v_lead, gap, p_s0, p_t, a_max, b):
    return a_max * (1.0 - (v / np.maximum(v0, 0.1)) ** 4 - idm_interaction(v, v_lead, gap, p_s0, p_t, a_max, b))


def _pair_geometry(state: SimState, p: DriverParams, act: np.ndarray, lateral: bool):
    pv = state.pairs
    s, d = state.s, state.d
    if pv.has_opposite:
        opp = pv.relation == _OPPOSITE
        proj = np.where(opp, pv.offset_m - s[None, :], s[None, :] - pv.offset_m)
    else:
        opp = p.no_pairs
        proj = s[None, :] - pv.offset_m
    if lateral and not np.array_equal(state.d_target, d):
        dt = state.d_target
        lat = np.where(opp, pv.lateral_m - d[None, :], d[None, :])
        lat_t = np.where(opp, pv.lateral_m - dt[None, :], dt[None, :])
        # lateral overlap now or at either agent's lateral target (lane changes, passes)
        sep = np.minimum(
            np.minimum(np.abs(lat - d[:, None]), np.abs(lat_t - d[:, None])),
            np.minimum(np.abs(lat - dt[:, None]), np.abs(lat_t - dt[:, None])),
        )
        overlap = sep < p.pair_width
    elif lateral:  # nobody is moving sideways
        lat = np.where(opp, pv.lateral_m - d[None, :], d[None, :]) if pv.has_opposite else d[None, :]
        overlap = np.abs(lat - d[:, None]) < p.pair_width
    else:  # every agent on its route centre
        overlap = p.all_pairs
    pair_ok = act[:, None] & act[None, :] & p.off_diagonal
    gap = proj - s[:, None] - p.pair_half_length
    ahead = proj > s[:, None]
    return opp, proj, overlap, pair_ok, p.pair_half_length, gap, ahead


def _decide(state, p, pv, pair_ok, front, rear, lead_follow_slow):
    """Gap-acceptance decisions for conflicting pairs; returns (order, latched, entered, cleared)."""
    rel = pv.relation
    conflict = (rel == _CROSS) | (rel == _MERGE)
    de = pv.zone_start_m - front[:, None]
    entered = de < 0.0
    cleared = rear[:, None] > pv.zone_end_m
    v = state.v
    queued = lead_follow_slow.any(axis=1)
    t_arr = np.maximum(de, 0.0) / np.maximum(v, 0.5)[:, None]
    t_arr = np.where(queued[:, None] & ~entered, 1e3, t_arr)
    commit = de < v[:, None] ** 2 / (2.0 * COMMIT_BRAKE_MPS2) + 0.5
    t_j, commit_j = t_arr.T, commit.T
    conf = pair_ok & conflict & ~cleared & ~cleared.T
    near = np.minimum(de, de.T) < DECISION_RANGE_M
    lower_idx = p.row_before_column
    earlier = (t_arr < t_j) | ((t_arr == t_j) & lower_idx)
    prio = pv.priority
    cand = (prio < 0) | ((prio == 0) & ~earlier)
    hyst_i = np.where(state.order == -1, DECISION_HYSTERESIS_S, 0.0)
    hyst_j = np.where(state.order == 1, DECISION_HYSTERESIS_S, 0.0)
    i_go = (t_j - t_arr) >= p.critical_gap_s[:, None] + hyst_i
    j_go = (t_arr - t_j) >= p.critical_gap_s[None, :] + hyst_j
    i_first = np.where(cand, i_go, ~j_go)
    i_first = np.where(commit & commit_j, earlier, np.where(commit, True, np.where(commit_j, False, i_first)))
    decide = conf & near
    fresh = np.where(decide, np.where(i_first, 1, -1), 0).astype(np.int8)
    keep = state.latched & conf
    order = np.where(keep, state.order, fresh).astype(np.int8)
    latched = keep | (decide & (commit | commit_j))
    return order, latched, entered, cleared


def _highway_lateral(state, world, p, mov, gap, ahead, pair_ok, half, front, v0_eff):
    """MOBIL lane choice; returns the new ``d_target`` and lane-change timer."""
    lay = world.layout
    w = lay.lane_width_m
    n = lay.num_lanes
    s, d, v = state.s, state.d, state.v
    centres = (np.arange(n + 1) - 1) * w  # K = n + 1 lanes, K index 0 is the acceleration lane
    reach = 0.5 * w + 0.5 * p.width_m[:, None] - 0.3
    occ = (np.abs(d[:, None] - centres[None, :]) < reach) | (np.abs(state.d_target[:, None] - centres[None, :]) < reach)
    cur = np.clip(np.rint(state.d_target / w).astype(np.int64) + 1, 0, n)
    cand = np.stack([cur - 1, cur, cur + 1], axis=1)  # right, stay, left  [A, 3]
    in_aux_range = (s > lay.ramp_end_m) & (s < lay.aux_end_m) if lay.has_ramp else np.zeros_like(mov)
    valid = (cand >= 1) & (cand <= n)
    valid[:, 1] = True
    occ_c = occ.T[np.clip(cand, 0, n)] & pair_ok[:, None, :]  # [A, 3, A]
    g = gap[:, None, :]
    lg = np.where(occ_c & ahead[:, None, :], g, np.inf)
    li = np.argmin(lg, axis=-1)
    lgap = np.take_along_axis(lg, li[..., None], -1)[..., 0]
    lv = v[li]
    if lay.has_ramp:
        wall = np.where(cand == 0, lay.aux_end_m - front[:, None], np.inf)
        use_wall = wall < lgap
        lgap = np.where(use_wall, wall, lgap)
        lv = np.where(use_wall, 0.0, lv)
    bg = np.where(occ_c & ~ahead[:, None, :], -g - 2.0 * half[:, None, :], np.inf)
    fi = np.argmin(bg, axis=-1)
    bgap = np.take_along_axis(bg, fi[..., None], -1)[..., 0]
    has_f = np.isfinite(bgap)
    pa = (p.desired_speed, p.min_gap_m, p.headway_s, p.max_accel, p.comfort_decel)

    def acc(i_v, i_v0, lead_v, lead_gap, who):
        return _idm_accel(i_v, i_v0, lead_v, lead_gap, pa[1][who], pa[2][who], pa[3][who], pa[4][who])

    ar = np.arange(len(s))[:, None]
    a_self = acc(v[:, None], v0_eff[:, None], lv, lgap, ar)
    a_f_new = np.where(has_f, acc(v[fi], pa[0][fi], v[:, None], bgap, fi), 0.0)
    a_f_old = np.where(has_f, acc(v[fi], pa[0][fi], lv, bgap + p.length_m[:, None] + lgap, fi), 0.0)
    safe = (~has_f | ((a_f_new > -MOBIL_SAFE_BRAKE_MPS2) & (bgap > 1.0 + 0.3 * v[fi]))) & (lgap > 2.0 + 0.3 * v[:, None])
    desired = p.desired_lane[:, None] + 1
    toward = np.where(p.desired_lane[:, None] >= 0, np.sign(desired - cur[:, None]) * (cand - cur[:, None]), 0)
    bias = 1.0 * toward
    aux_now = cur == 0
    bias = np.where(aux_now[:, None] & in_aux_range[:, None], np.where(cand == 1, 3.0, bias), bias)
    gain = a_self - a_self[:, 1:2] + p.politeness[:, None] * (a_f_new - a_f_old) + bias
    ok = valid & safe & (gain > MOBIL_THRESHOLD_MPS2)
    ok[:, 1] = False
    gain = np.where(ok, gain, -np.inf)
    best = np.argmax(gain, axis=1)
    changing = np.abs(state.d_target - d) > 0.25
    ramp_curve = p.is_ramp & (s < lay.ramp_end_m) if lay.has_ramp else np.zeros_like(mov)
    eligible = mov & ~changing & (state.lane_change_timer <= 0.0) & ~ramp_curve & np.isfinite(gain.max(axis=1))
    new_lane = np.where(eligible, cand[np.arange(len(s)), best], cur)
    d_target = np.where(mov & ~ramp_curve, (new_lane - 1) * w, state.d_target)
    timer = np.where(eligible, LANE_CHANGE_COOLDOWN_S, state.lane_change_timer - world.dt_s)
    return d_target, timer


def _street_lateral(state, world, p, mov, opp, proj, pair_ok, ahead, front, rear):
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
    oncoming = opp & pair_ok & ahead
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
    route, s, d, e, v = state.route, state.s, state.d, state.e, state.v
    length_r = rt.length_m[route]
    # agents due to appear enter when their route start is clear
    pending = ~state.active & ~state.done & (state.step + 1 >= p.enter_step)
    act0 = state.active
    lateral = lay.kind is not ScenarioKind.INTERSECTION
    opp, proj, overlap, pair_ok0, half, gap, ahead = _pair_geometry(state, p, act0 | pending, lateral)
    if pending.any():
        shared = (state.pairs.relation == _FOLLOW) | (state.pairs.relation == _MERGE)
        near = shared & overlap & (np.abs(proj - s[:, None]) < half + 8.0 + v[:, None] * 1.5)
        np.fill_diagonal(near, False)
        earlier_pending = pending[None, :] & (np.arange(len(s))[None, :] < np.arange(len(s))[:, None])
        pending = pending & ~(near & (act0[None, :] | earlier_pending)).any(axis=1)
    act = act0 | pending
    pair_ok = pair_ok0 & act[:, None] & act[None, :]
    mov = act & ~p.is_static
    front = s + 0.5 * p.length_m
    rear = s - 0.5 * p.length_m
    pv = state.pairs
    rel = pv.relation
    k_ref, v_lim = _lookup(rt.profile, route, s, rt.ds_m).T
    v0_eff = np.minimum(p.desired_speed, v_lim)

    shared = (rel == _FOLLOW) | (rel == _MERGE)
    in_shared_j = (rear[None, :] < pv.zone_end_m.T) & (front[:, None] > pv.zone_start_m - DECISION_RANGE_M)
    base_lead = pair_ok & overlap & ahead
    follow_lead = base_lead & shared & in_shared_j & (rel == _FOLLOW)
    slow = follow_lead & (v[None, :] < 2.0) & (gap < 10.0 + 1.5 * v[:, None])
    if pv.has_conflicts:
        order, latched, entered, cleared = _decide(state, p, pv, pair_ok, front, rear, slow)
    else:
        order, latched = state.order, state.latched
        entered = front[:, None] > pv.zone_start_m
        cleared = rear[:, None] > pv.zone_end_m
    j_first = order == -1
    lead = base_lead & (opp | (shared & in_shared_j & ((rel == _FOLLOW) | j_first | (entered & entered.T))))
    conflict = (rel == _CROSS) | (rel == _MERGE)
    stop = pair_ok & conflict & j_first & ~cleared.T & ~entered & ~lead
    wait_extra = np.where(p.is_static[None, :] & ~state.passing[:, None], PARKED_WAIT_EXTRA_M, 0.0)
    g_all = np.where(lead, gap - wait_extra, np.where(stop, pv.zone_start_m - STOP_MARGIN_M - front[:, None], np.inf))
    v_lead = np.where(lead, np.where(opp, -v[None, :], v[None, :]), 0.0)

    d_target, timer, passing = state.d_target, state.lane_change_timer, state.passing
    if lay.kind is ScenarioKind.HIGHWAY:
        if state.step % LANE_CHOICE_PERIOD_STEPS == 0:
            d_target, timer = _highway_lateral(state, world, p, mov, gap, ahead, pair_ok, half, front, v0_eff)
        else:
            timer = state.lane_change_timer - world.dt_s
        if lay.has_ramp:
            in_aux = d < -0.5 * lay.lane_width_m
            wall = np.where(in_aux & (s < lay.aux_end_m), lay.aux_end_m - front, np.inf)
            g_all = np.concatenate([g_all, wall[:, None]], axis=1)
            v_lead = np.concatenate([v_lead, np.zeros((len(s), 1))], axis=1)
    elif lay.kind is ScenarioKind.STREET and state.step % LANE_CHOICE_PERIOD_STEPS == 0:
        d_target, passing = _street_lateral(state, world, p, mov, opp, proj, pair_ok, ahead, front, rear)

    inter = idm_interaction(
        v[:, None], v_lead, g_all, p.min_gap_m[:, None], p.headway_s[:, None],
        p.max_accel[:, None], p.comfort_decel[:, None],
    ).max(axis=1)
    acc = p.max_accel * (1.0 - (v / np.maximum(v0_eff, 0.1)) ** 4 - inter)
    acc = np.where(v > v_lim, np.minimum(acc, 1.5 * (v_lim - v)), acc)
    acc = np.clip(acc, -MAX_BRAKE_MPS2, p.max_accel)
    acc = np.where(mov, acc, 0.0)

    # lateral control (bicycle curvature command in the route frame)
    preview = np.maximum(3.0, 0.5 * v)
    e_max = np.minimum(0.3, MAX_LATERAL_SPEED_MPS / np.maximum(v, 1.0))
    e_des = np.clip((d_target - d) / (3.0 * preview), -e_max, e_max)
    fb_max = np.minimum(MAX_FEEDBACK_CURVATURE, MAX_FEEDBACK_LAT_ACCEL_MPS2 / np.maximum(v, 0.1) ** 2)
    kappa = k_ref + np.clip((e_des - e) / preview, -fb_max, fb_max)

    v_new = np.where(mov, np.maximum(v + acc * dt, 0.0), v)
    travel = np.where(mov, 0.5 * (v + v_new) * dt, 0.0)
    ds = travel * np.cos(e) / np.maximum(1.0 - k_ref * d, 0.5)
    s_new = s + ds
    d_new = d + travel * np.sin(e)
    e_new = e + travel * kappa - k_ref * ds
    if lay.kind is ScenarioKind.HIGHWAY and lay.has_ramp:  # the ramp curve is followed exactly
        on_curve = p.is_ramp & (s_new < lay.ramp_end_m)
        span = lay.ramp_end_m - lay.ramp_start_m
        u = np.clip((s_new - lay.ramp_start_m) / span, 0.0, 1.0)
        amp = lay.ramp_lateral_m + lay.lane_width_m
        d_curve = -lay.lane_width_m + amp * 0.5 * (1.0 + np.cos(np.pi * u))
        e_curve = np.arctan(-amp * 0.5 * np.pi / span * np.sin(np.pi * u))
        d_new = np.where(on_curve, d_curve, d_new)
        e_new = np.where(on_curve, e_curve, e_new)
        d_target = np.where(on_curve, -lay.lane_width_m, d_target)
    left = act & (s_new + 0.5 * p.length_m > length_r)
    return SimState(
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
