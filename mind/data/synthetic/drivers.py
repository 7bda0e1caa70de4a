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

Conflicts (crossing or merging routes, crosswalks) are resolved per pair by gap acceptance
(:mod:`mind.data.synthetic.interactions`). Family behaviour (reconsidered every 0.3 s) is in
:mod:`mind.data.synthetic.lane_choice`: highway drivers change lanes MOBIL-style, street drivers
pass parked cars through the oncoming lane. Leaders are detected by lateral overlap now or at
either agent's lateral target, so a lane change or a pass is seen by the other drivers from its
start.

Every array in :class:`~mind.data.synthetic.driver_state.SimState` and
:class:`~mind.data.synthetic.driver_state.DriverParams` is per agent ``[A]`` (or ``[A, A]`` per
ordered pair); the step has no Python loop over agents. The closed-loop simulator can drive
an agent externally (the ego) by overwriting its ``(s, d, e, v)`` in the state before each step.
"""

from __future__ import annotations

from typing import Final

import numpy as np

from mind.data.synthetic.driver_state import DriverParams, SimState, World, new_state
from mind.data.synthetic.interactions import decide, pair_geometry
from mind.data.synthetic.lane_choice import highway_lateral, street_lateral
from mind.data.synthetic.layouts import Layout
from mind.types import ScenarioKind

MAX_BRAKE_MPS2: Final[float] = 5.0
MAX_FEEDBACK_CURVATURE: Final[float] = 0.2
MAX_FEEDBACK_LAT_ACCEL_MPS2: Final[float] = 2.0
MAX_LATERAL_SPEED_MPS: Final[float] = 1.2
LANE_CHOICE_PERIOD_STEPS: Final[int] = 3  # lane choice and pass decisions every 0.3 s
PARKED_WAIT_EXTRA_M: Final[float] = 5.0


def _lookup(table: np.ndarray, route: np.ndarray, s: np.ndarray, ds: float) -> np.ndarray:
    """Linear interpolation of ``table[R, N, C]`` at arc lengths ``s [A]`` on routes ``route [A]`` -> ``[A, C]``."""
    n = table.shape[1]
    x = np.minimum(np.maximum(s / ds, 0.0), n - 1.001)
    i0 = x.astype(np.int64)
    f = (x - i0)[:, None]
    flat = table.reshape(-1, table.shape[2])
    idx = route * n + i0
    return flat[idx] * (1.0 - f) + flat[idx + 1] * f


def step(state: SimState, world: World, p: DriverParams) -> SimState:
    """Advance every agent by one step (pure; see the module docstring).

    Five stages, one function each: agents due to appear enter (:func:`_arrivals`), leaders and
    conflict decisions give each agent its constraining gaps (:func:`_leaders`), the family
    behaviour updates the lateral targets (:func:`_lateral_targets`), IDM gives the acceleration
    (:func:`_idm_command`) and the route-frame bicycle is integrated (:func:`_integrate`).
    """
    lay = world.layout
    rt = lay.routes
    route, s = state.route, state.s
    half_len = p.half_length
    proj, overlap, gap, ahead = pair_geometry(state, p, lay.kind is not ScenarioKind.INTERSECTION)
    act = _arrivals(state, p, proj, overlap)
    pair_ok = act[:, None] & act[None, :] & p.off_diagonal
    mov = act & ~p.is_static
    front = s + half_len
    rear = s - half_len
    k_ref, v_lim = _lookup(rt.profile, route, s, rt.ds_m).T
    v0_eff = np.minimum(p.desired_speed, v_lim)
    order, latched, g_all, v_lead = _leaders(state, p, pair_ok, overlap, gap, ahead, front, rear)
    d_target, timer, passing, wall = _lateral_targets(state, world, p, mov, proj, gap, ahead, pair_ok, front, rear,
                                                      v0_eff)
    acc = _idm_command(state.v, p, mov, g_all, v_lead, wall, v0_eff, v_lim)
    s_new, d_new, e_new, v_new, d_target = _integrate(state, world, p, mov, acc, k_ref, d_target)
    left = act & (s_new + half_len > rt.length_m[route])
    return new_state(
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
        pairs=state.pairs,
    )


def _arrivals(state: SimState, p: DriverParams, proj: np.ndarray, overlap: np.ndarray) -> np.ndarray:
    """bool ``[A]`` active after this step's arrivals: agents due to appear enter when their route
    start is clear (of active agents and of earlier arrivals)."""
    act0 = state.active
    pending = ~act0 & ~state.done & (state.step + 1 >= p.enter_step)
    if not pending.any():
        return act0
    pv = state.pairs
    s, v_col = state.s, state.v[:, None]
    near = pv.shared & overlap & p.off_diagonal & (np.abs(proj - s[:, None]) < p.pair_half_length + 8.0 + v_col * 1.5)
    earlier_pending = pending[None, :] & p.index_below
    pending = pending & ~(near & (act0[None, :] | earlier_pending)).any(axis=1)
    return act0 | pending


def _leaders(state: SimState, p: DriverParams, pair_ok: np.ndarray, overlap: np.ndarray, gap: np.ndarray,
             ahead: np.ndarray, front: np.ndarray, rear: np.ndarray):
    """Conflict decisions and the constraining leaders of every agent.

    Returns ``(order, latched, g_all, v_lead)``: the updated decisions (:class:`SimState`), the gap
    ``[A, A]`` (m) to every leader or stop line (``inf`` where none) and the leaders' speed along
    the agent's route ``[A, A]`` (m/s).
    """
    pv = state.pairs
    v = state.v
    in_shared_j = (rear[None, :] < pv.zone_end_t) & (front[:, None] > pv.decision_start_m)
    base_lead = pair_ok & ahead if overlap is p.all_pairs else pair_ok & overlap & ahead
    if pv.has_conflicts:
        def slow() -> np.ndarray:
            return base_lead & pv.follow & in_shared_j & (v < 2.0)[None, :] & (gap < (10.0 + 1.5 * v)[:, None])

        order, latched, entered, cleared = decide(state, p, pv, pair_ok, front, rear, slow)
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
    return order, latched, g_all, v_lead


def _lateral_targets(state: SimState, world: World, p: DriverParams, mov: np.ndarray, proj: np.ndarray,
                     gap: np.ndarray, ahead: np.ndarray, pair_ok: np.ndarray, front: np.ndarray, rear: np.ndarray,
                     v0_eff: np.ndarray):
    """The family behaviour of this step (:mod:`mind.data.synthetic.lane_choice`).

    Returns ``(d_target, lane_change_timer, passing, wall)``; ``wall`` float ``[A]`` is the
    distance (m) to the end of the highway acceleration lane for agents on it (``None``
    without a ramp).
    """
    lay = world.layout
    kind = lay.kind
    d_target, timer, passing = state.d_target, state.lane_change_timer, state.passing
    wall = None
    if kind is ScenarioKind.HIGHWAY:
        if state.step % LANE_CHOICE_PERIOD_STEPS == 0:
            d_target, timer = highway_lateral(state, world, p, mov, gap, ahead, pair_ok, p.pair_half_length, front,
                                              v0_eff)
        else:
            timer = state.lane_change_timer - world.dt_s
        if lay.has_ramp:
            in_aux = state.d < -0.5 * lay.lane_width_m
            wall = np.where(in_aux & (state.s < lay.aux_end_m), lay.aux_end_m - front, np.inf)
    elif kind is ScenarioKind.STREET and state.step % LANE_CHOICE_PERIOD_STEPS == 0:
        d_target, passing = street_lateral(state, world, p, mov, proj, pair_ok, ahead, front, rear)
    return d_target, timer, passing, wall


def _idm_command(v: np.ndarray, p: DriverParams, mov: np.ndarray, g_all: np.ndarray, v_lead: np.ndarray,
                 wall: np.ndarray | None, v0_eff: np.ndarray, v_lim: np.ndarray) -> np.ndarray:
    """IDM acceleration ``[A]`` (m/s^2) against the most constraining leader (interaction term
    ``(s*/gap)^2`` maximised over leaders) and the acceleration-lane end, clipped to
    ``[-MAX_BRAKE_MPS2, a_max]``; 0 for agents that do not move."""
    v_col = v[:, None]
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
    return np.where(mov, acc, 0.0)


def _integrate(state: SimState, world: World, p: DriverParams, mov: np.ndarray, acc: np.ndarray,
               k_ref: np.ndarray, d_target: np.ndarray):
    """Lateral control and one step of the route-frame bicycle (see the module docstring).

    Returns ``(s, d, e, v, d_target)`` after the step; on a highway on-ramp curve the state
    follows the ramp exactly.
    """
    lay = world.layout
    dt = world.dt_s
    s, d, e, v = state.s, state.d, state.e, state.v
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
    if lay.kind is ScenarioKind.HIGHWAY and lay.has_ramp:  # the ramp curve is followed exactly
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
    return s_new, d_new, e_new, v_new, d_target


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
