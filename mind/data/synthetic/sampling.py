"""Drawing a synthetic scene: layout variant, agents on routes, latent intents and driver parameters.

:func:`sample_setup` draws, from one ``numpy.random.Generator``, a layout variant of the family,
the ego (agent 0) and the other agents on routes of the layout (positions, speeds, entry steps),
each with a latent intent: a route choice, a desired lane, and a timid / normal / aggressive
style that sets the IDM parameters and the critical gap. Agents present at step 0 are spaced
greedily; one that does not fit enters later at its route start or is dropped.
:func:`redraw_intents` re-draws the intents that are still open at a given state (styles,
untaken turns, desired lanes).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Final

import numpy as np

from mind.data.synthetic.config import SyntheticConfig
from mind.data.synthetic.driver_state import DriverParams, SimState, World, initial_state, with_routes
from mind.data.synthetic.layouts import Layout, highway_layout, intersection_layout, street_layout
from mind.types import BOX_SIZE_M, DT_S, ObjectType, ScenarioKind

# latent style -> driver parameters; columns timid, normal, aggressive
_STYLE_SPEED_FACTOR = np.array([0.85, 1.0, 1.12])
_STYLE_HEADWAY_S = np.array([1.8, 1.4, 1.0])
_STYLE_MIN_GAP_M = np.array([3.0, 2.5, 2.0])
_STYLE_ACCEL = np.array([1.2, 1.6, 2.2])
_STYLE_DECEL = np.array([1.6, 2.0, 2.6])
_STYLE_GAP_S = np.array([4.0, 2.8, 1.6])
_STYLE_POLITENESS = np.array([0.5, 0.25, 0.05])
_PED_SPEED = np.array([1.1, 1.35, 1.6])
_PED_GAP_S = np.array([5.0, 3.5, 2.0])
_CYCLIST_SPEED = np.array([4.0, 5.0, 6.0])  # at the default cyclist_desired_speed_mps (5 m/s)
_CYCLIST_SPEED_REF_MPS: Final[float] = 5.0
_PARKED_LATERAL_M: Final[float] = -0.7


@dataclass(frozen=True)
class SceneSetup:
    """A drawn scene before simulation: layout, world, driver parameters, the state at step 0,
    object types ``[A]`` and the rigid transform local -> map frame (``rotation [2, 2]``,
    ``translation [2]``, m)."""

    layout: Layout
    world: World
    params: DriverParams
    state: SimState
    object_types: np.ndarray
    rotation: np.ndarray
    translation: np.ndarray


def _base_speed_mps(kind: ScenarioKind, cfg: SyntheticConfig) -> float:
    """Desired speed (m/s) of a normal-style driver of the family."""
    return {ScenarioKind.INTERSECTION: cfg.intersection_desired_speed_mps, ScenarioKind.STREET: cfg.street_desired_speed_mps,
            ScenarioKind.HIGHWAY: cfg.highway_desired_speed_mps}[kind]


def style_params(rng: np.random.Generator, style: np.ndarray, otype: np.ndarray, base_speed: float,
                  cyclist_speed_mps: float = _CYCLIST_SPEED_REF_MPS):
    """Driver parameter arrays for styles ``[A]`` and object types ``[A]`` (speeds in m/s)."""
    n = len(style)
    jitter = rng.uniform(0.92, 1.08, size=(3, n))
    ped = otype == ObjectType.PEDESTRIAN
    cyc = otype == ObjectType.CYCLIST
    cyc_speed = _CYCLIST_SPEED * (cyclist_speed_mps / _CYCLIST_SPEED_REF_MPS)
    v0 = np.where(ped, _PED_SPEED[style], np.where(cyc, cyc_speed[style], base_speed * _STYLE_SPEED_FACTOR[style]))
    return dict(
        desired_speed=v0 * jitter[0],
        headway_s=np.where(ped, 1.0, _STYLE_HEADWAY_S[style] * jitter[1]),
        min_gap_m=np.where(ped, 0.8, _STYLE_MIN_GAP_M[style]),
        max_accel=np.where(ped, 0.8, np.where(cyc, 1.0, _STYLE_ACCEL[style] * jitter[2])),
        comfort_decel=np.where(ped, 1.2, np.where(cyc, 1.5, _STYLE_DECEL[style])),
        critical_gap_s=np.where(ped, _PED_GAP_S[style], _STYLE_GAP_S[style]) * jitter[1],
        politeness=_STYLE_POLITENESS[style],
        style=style.astype(np.int64),
    )


def _place(keys: np.ndarray, s: np.ndarray, v: np.ndarray, length: np.ndarray, fixed: np.ndarray) -> np.ndarray:
    """Greedy spacing of agents present at step 0: returns bool ``[A]`` kept in place.

    Agents are taken fixed-first; one whose centre is closer than ``(L_i + L_j)/2 + 2 + v`` to an
    already placed agent with the same key is not placed (the caller lets it enter later or drops it).
    """
    order = np.concatenate([np.flatnonzero(fixed), np.flatnonzero(~fixed)])
    kept = np.zeros(len(s), bool)
    for i in order:
        same = kept & (keys == keys[i])
        need = 0.5 * (length + length[i]) + 2.0 + np.maximum(v, v[i])
        if not np.any(same & (np.abs(s - s[i]) < need)):
            kept[i] = True
    return kept


def _types(rng, n_veh: int, n_ped: int, n_static: int, cyclist_prob: float) -> np.ndarray:
    otype = np.concatenate([
        np.full(n_veh, int(ObjectType.VEHICLE)),
        np.full(n_ped, int(ObjectType.PEDESTRIAN)),
        np.full(n_static, int(ObjectType.STATIC)),
    ])
    if n_veh > 1 and rng.random() < cyclist_prob:
        otype[n_veh - 1] = int(ObjectType.CYCLIST)
    return otype


def _footprint(otype: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    table = {int(t): BOX_SIZE_M[t] for t in ObjectType}
    table[int(ObjectType.STATIC)] = BOX_SIZE_M[ObjectType.VEHICLE]  # parked cars
    size = np.array([table[int(t)] for t in otype], dtype=np.float64).reshape(-1, 2)
    return size[:, 0], size[:, 1]


def _group_members(layout: Layout) -> tuple[np.ndarray, np.ndarray]:
    g = layout.routes.group
    n_groups = int(g.max()) + 1
    counts = np.bincount(g, minlength=n_groups)
    table = np.full((n_groups, int(counts.max())), -1, np.int64)
    order = np.argsort(g, kind="stable")
    rank = np.arange(len(g)) - np.concatenate([[0], np.cumsum(counts)])[g[order]]
    table[g[order], rank] = order
    return table, counts


def _sample_intersection(rng, cfg: SyntheticConfig):
    layout = intersection_layout(int(rng.integers(1, 3)), int(rng.integers(1, 3)), float(rng.choice([3.4, 3.7])) + cfg.lane_width_offset_m)
    rt = layout.routes
    members, counts = _group_members(layout)
    n_veh = int(rng.integers(cfg.intersection_min_vehicles, cfg.intersection_max_vehicles + 1)) + 1
    n_ped = int(rng.integers(0, cfg.intersection_max_pedestrians + 1))
    otype = _types(rng, n_veh, n_ped, 0, cfg.cyclist_prob)
    otype[0] = int(ObjectType.VEHICLE)
    a = len(otype)
    ped = otype == ObjectType.PEDESTRIAN
    entry = layout.entry_groups
    out_groups = np.unique(rt.group[(rt.maneuver == 0) & ~rt.is_ped])
    ped_routes = np.flatnonzero(rt.is_ped)
    leaving = rng.random(a) < 0.2
    leaving[0] = False
    grp = np.where(leaving, rng.choice(out_groups, a), rng.choice(entry, a))
    route = members[grp, (rng.random(a) * counts[grp]).astype(np.int64)]
    route = np.where(ped, rng.choice(ped_routes, a), route)
    v = np.where(ped, 0.0, rng.uniform(6.0, 11.0, a))
    t_arr = np.where(np.arange(a) == 0, rng.uniform(4.5, 7.5, a), rng.uniform(1.0, 10.0, a))
    s = np.where(leaving, rng.uniform(0.0, 40.0, a), rt.split_m[route] - 3.0 - v * t_arr)
    s = np.where(ped, rng.uniform(0.0, 1.5, a), s)
    enter = np.where(s < 0, np.ceil(-s / np.maximum(v, 1.0) / DT_S), 0).astype(np.int64)
    enter = np.where(ped & (rng.random(a) < 0.6), rng.integers(0, 70, a), enter)
    s = np.maximum(s, 0.0)
    return layout, otype, route, s, np.zeros(a), v, enter, np.zeros(a, bool), rt.group[route], {}


def _sample_street(rng, cfg: SyntheticConfig):
    layout = street_layout(float(rng.choice([3.3, 3.6])) + cfg.lane_width_offset_m)
    n_total = int(rng.integers(cfg.street_min_agents, cfg.street_max_agents + 1))
    n_park = int(rng.integers(1, 4))
    n_ped = int(rng.integers(0, min(cfg.street_max_pedestrians, n_total - n_park - 1) + 1))
    n_veh = max(n_total - n_park - n_ped, 1) + 1
    otype = _types(rng, n_veh, n_ped, n_park, cfg.cyclist_prob)
    otype[0] = int(ObjectType.VEHICLE)
    a = len(otype)
    ped = otype == ObjectType.PEDESTRIAN
    static = otype == ObjectType.STATIC
    cyc = otype == ObjectType.CYCLIST
    s_ego = rng.uniform(15.0, 40.0)
    v_ego = rng.uniform(7.0, 10.0)
    first = min(s_ego + v_ego * rng.uniform(3.0, 5.0) + 10.0, layout.crosswalk_s_m - 30.0 - 6.5 * n_park)
    route = np.where(rng.random(a) < 0.6, 0, 1)
    route = np.where(cyc, 1, route)
    route[0] = 0
    route = np.where(static, 0, route)
    route = np.where(ped, rng.choice([2, 3], a), route)
    v = np.where(ped | static, 0.0, rng.uniform(7.0, 11.0, a))
    v = np.where(cyc, rng.uniform(4.0, 5.5, a), v)
    v[0] = v_ego
    behind = rng.uniform(0.0, max(s_ego - 12.0, 0.0), a)
    beyond = rng.uniform(first + 6.5 * n_park + 10.0, 200.0, a)
    s = np.where(rng.random(a) < 0.5, behind, beyond)
    s = np.where(route == 1, rng.uniform(-60.0, 200.0, a), s)
    s[0] = s_ego
    park_idx = np.flatnonzero(static)
    s[park_idx] = first + 6.5 * np.arange(n_park)
    s = np.where(ped, rng.uniform(0.0, 1.5, a), s)
    d = np.where(static, _PARKED_LATERAL_M, 0.0)
    d = np.where(cyc, -0.8, d)
    enter = np.where(s < 0, np.ceil(-s / np.maximum(v, 1.0) / DT_S), 0).astype(np.int64)
    enter = np.where(ped & (rng.random(a) < 0.5), rng.integers(0, 60, a), enter)
    s = np.maximum(s, 0.0)
    pass_span = dict(pass_start_m=float(first - 2.3), pass_end_m=float(first + 6.5 * (n_park - 1) + 2.3))
    return layout, otype, route, s, d, v, enter, np.zeros(a, bool), route.astype(np.int64), pass_span


def _sample_highway(rng, cfg: SyntheticConfig):
    ramp = bool(rng.random() < cfg.ramp_prob)
    n_lanes = int(rng.integers(3, 5))
    layout = highway_layout(n_lanes, float(rng.choice([3.5, 3.7])) + cfg.lane_width_offset_m, ramp)
    w = layout.lane_width_m
    n_veh = int(rng.integers(cfg.highway_min_vehicles, cfg.highway_max_vehicles + 1)) + 1
    otype = _types(rng, n_veh, 0, 0, 0.0)
    a = len(otype)
    s_ego = rng.uniform(150.0, 230.0)
    lane = rng.integers(0, n_lanes, a)
    s = rng.uniform(max(s_ego - 170.0, -100.0), s_ego + 230.0, a)
    s[0] = s_ego
    v = rng.uniform(21.0, 28.0, a)
    is_ramp = np.zeros(a, bool)
    d = lane * w
    e = np.zeros(a)
    if ramp:
        n_ramp = int(rng.integers(1, 3))
        is_ramp[a - n_ramp :] = True
        s = np.where(is_ramp, rng.uniform(layout.ramp_start_m - 40.0, layout.ramp_end_m + 40.0, a), s)
        v = np.where(is_ramp, rng.uniform(14.0, 20.0, a), v)
        span = layout.ramp_end_m - layout.ramp_start_m
        u = np.clip((s - layout.ramp_start_m) / span, 0.0, 1.0)
        amp = layout.ramp_lateral_m + w
        d = np.where(is_ramp, -w + amp * 0.5 * (1.0 + np.cos(np.pi * u)), d)
        e = np.where(is_ramp, np.arctan(-amp * 0.5 * np.pi / span * np.sin(np.pi * u)), e)
        lane = np.where(is_ramp, -1, lane)
    enter = np.where(s < 0, np.ceil(-s / v / DT_S), 0).astype(np.int64)
    enter = np.where(is_ramp & (s < layout.ramp_start_m), np.ceil((layout.ramp_start_m - s) / v / DT_S), enter)
    s = np.where(is_ramp, np.maximum(s, layout.ramp_start_m), np.maximum(s, 0.0))
    want = rng.random(a) < cfg.lane_change_intent_prob
    desired = np.where(want, rng.integers(0, n_lanes, a), -1)
    extra = dict(desired_lane=desired, e=e)
    return layout, otype, np.zeros(a, np.int64), s, d, v, enter.astype(np.int64), is_ramp, lane, extra


_SAMPLERS = {
    ScenarioKind.INTERSECTION: _sample_intersection,
    ScenarioKind.STREET: _sample_street,
    ScenarioKind.HIGHWAY: _sample_highway,
}


def sample_setup(kind: ScenarioKind, rng: np.random.Generator, cfg: SyntheticConfig) -> SceneSetup:
    layout, otype, route, s, d, v, enter, is_ramp, keys, extra = _SAMPLERS[kind](rng, cfg)
    a = len(otype)
    length, width = _footprint(otype)
    static = otype == ObjectType.STATIC
    present = enter == 0
    fixed = np.zeros(a, bool)
    fixed[0] = True
    fixed |= static
    kept = _place(np.where(present, keys, -1000 - np.arange(a)), s, v, length, fixed & present)
    # a present agent that does not fit enters later at its route start (vehicles), or is dropped
    movable = ~static & (otype != ObjectType.PEDESTRIAN) & ~is_ramp
    late = present & ~kept & movable
    enter = np.where(late, rng.integers(5, 60, a), enter)
    s = np.where(late, 0.0, s)
    if kind == ScenarioKind.HIGHWAY:
        d = np.where(late, rng.integers(0, layout.num_lanes, a) * layout.lane_width_m, d)
    keep = ~(present & ~kept & ~movable) & (enter < 90)
    keep[0] = True
    style = rng.choice(3, size=a, p=np.asarray(cfg.style_probs))
    pkw = style_params(rng, style, otype, _base_speed_mps(kind, cfg), cfg.cyclist_desired_speed_mps)
    v = np.minimum(v, pkw["desired_speed"])
    params = DriverParams(
        **pkw,
        length_m=length,
        width_m=width,
        is_static=static,
        is_ped=otype == ObjectType.PEDESTRIAN,
        enter_step=enter,
        desired_lane=extra.get("desired_lane", np.full(a, -1)),
        is_ramp=is_ramp,
    )
    params = DriverParams(**{k: getattr(params, k)[keep] for k in params.__dataclass_fields__})
    e = extra.get("e", np.zeros(a))
    world = World(layout=layout, **{k: extra[k] for k in ("pass_start_m", "pass_end_m") if k in extra})
    state = initial_state(layout, route[keep], s[keep], d[keep], np.where(static, 0.0, v)[keep],
                          (enter == 0)[keep], e=e[keep])
    theta = rng.uniform(-np.pi, np.pi)
    rot = np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])
    trans = rng.uniform(-cfg.frame_offset_m, cfg.frame_offset_m, 2)
    return SceneSetup(layout, world, params, state, otype[keep], rot, trans)


def redraw_intents(setup: SceneSetup, state: SimState, params: DriverParams, rng: np.random.Generator,
                    cfg: SyntheticConfig) -> tuple[SimState, DriverParams]:
    """Re-draw the latent intents that are still open (styles, untaken turns, desired lanes)."""
    layout = setup.layout
    a = len(state.s)
    style = rng.choice(3, size=a, p=np.asarray(cfg.style_probs))
    pkw = style_params(rng, style, setup.object_types, _base_speed_mps(layout.kind, cfg), cfg.cyclist_desired_speed_mps)
    desired = params.desired_lane
    if layout.kind == ScenarioKind.HIGHWAY:
        want = rng.random(a) < cfg.lane_change_intent_prob
        desired = np.where(want, rng.integers(0, layout.num_lanes, a), -1)
    new_params = replace(params, **pkw, desired_lane=desired)
    if layout.kind == ScenarioKind.INTERSECTION:
        rt = layout.routes
        members, counts = _group_members(layout)
        grp = rt.group[state.route]
        pick = members[grp, (rng.random(a) * counts[grp]).astype(np.int64)]
        front = state.s + 0.5 * params.length_m
        open_turn = ~state.done & ~params.is_ped & (front < rt.split_m[state.route] - np.maximum(state.v**2 / 4.0, 3.0))
        state = with_routes(state, layout, np.where(open_turn, pick, state.route))
    return state, new_params
