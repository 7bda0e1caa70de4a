"""Family behaviour of the drivers, reconsidered every 0.3 s: highway lane choice and street passes.

Highway drivers change lanes MOBIL-style (:func:`highway_lateral`: incentive with politeness, a
safety bound on the new follower's braking, a latent desired lane, mandatory merges from the
on-ramp acceleration lane); street drivers pass parked cars through the oncoming lane when the
oncoming gap is accepted, else wait behind them (:func:`street_lateral`). Both return new
lateral targets ``d_target [A]`` (m, route frame); vectorised over agents and candidates.
"""

from __future__ import annotations

from typing import Final

import numpy as np

from mind.data.synthetic.interactions import idm_accel

MOBIL_THRESHOLD_MPS2: Final[float] = 0.3
MOBIL_SAFE_BRAKE_MPS2: Final[float] = 3.0
LANE_CHANGE_COOLDOWN_S: Final[float] = 4.0
PASS_TRIGGER_M: Final[float] = 25.0
PASS_CLEAR_M: Final[float] = 5.0
_LANE_STEPS: Final[np.ndarray] = np.array([[-1, 0, 1]])


def highway_lateral(state, world, p, mov, gap, ahead, pair_ok, half, front, v0_eff):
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
        return idm_accel(i_v, i_v0, lead_v, lead_gap, pa[1][who], pa[2][who], pa[3][who], pa[4][who])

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


def street_lateral(state, world, p, mov, proj, pair_ok, ahead, front, rear):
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
