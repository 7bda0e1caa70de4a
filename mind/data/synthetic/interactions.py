"""How two drivers interact: pair geometry, the IDM interaction term and gap acceptance at conflicts.

Conflicts (crossing or merging routes, crosswalks) are resolved per pair by gap acceptance
(:func:`decide`): the agent without the right of way (or, on equal rights, the later arrival)
goes first only if it reaches the conflict zone at least its style's critical gap (s) ahead of
the other; an agent that can no longer stop comfortably (:data:`COMMIT_BRAKE_MPS2`) is committed
and goes first; a decision is re-evaluated every step (with hysteresis) until one of the two
commits, then latched until the zone is cleared. Agents queued behind a slow leader yield.
Every function is vectorised over ordered pairs ``[A, A]``.
"""

from __future__ import annotations

from typing import Final

import numpy as np

from mind.data.synthetic.driver_state import DECISION_RANGE_M, DriverParams, SimState

#: Braking (m/s^2) beyond which an agent can no longer stop before a conflict: it is committed.
COMMIT_BRAKE_MPS2: Final[float] = 3.5
#: Extra gap (s) needed to reverse an earlier decision.
DECISION_HYSTERESIS_S: Final[float] = 0.5
_I8_ONE: Final = np.int8(1)
_I8_MINUS_ONE: Final = np.int8(-1)
_I8_ZERO: Final = np.int8(0)


def idm_interaction(v, v_lead, gap, s0, headway, a_max, b):
    """IDM interaction term ``(s*/gap)^2`` (broadcasts; ``gap = inf`` gives 0)."""
    s_star = s0 + np.maximum(0.0, v * headway + v * (v - v_lead) / (2.0 * np.sqrt(a_max * b)))
    return (s_star / np.maximum(gap, 0.05)) ** 2


def idm_accel(v, v0, v_lead, gap, p_s0, p_t, a_max, b):
    """IDM acceleration (m/s^2) at speed ``v`` towards ``v0`` behind a leader (broadcasts)."""
    return a_max * (1.0 - (v / np.maximum(v0, 0.1)) ** 4 - idm_interaction(v, v_lead, gap, p_s0, p_t, a_max, b))


def pair_geometry(state: SimState, p: DriverParams, lateral: bool):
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


def decide(state, p, pv, pair_ok, front, rear, lead_follow_slow):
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
