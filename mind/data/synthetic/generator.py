"""Scene sampling and simulation: ``(kind, seed) -> Scenario`` with latent intents.

A scene draws (from ``numpy.random.default_rng([kind code, seed, attempt])``) a layout variant,
the ego and the other agents on routes of the layout, each with a latent intent (route choice,
desired lane, a timid / normal / aggressive style setting IDM parameters and the critical gap),
then runs :func:`mind.data.synthetic.drivers.step` for 110 steps (11 s at 10 Hz). Agents that are
due to appear later enter at their route start (partial tracks, as in AV2); agents leave at the
end of their route. The result is checked (ego fully observed, oriented boxes never overlap,
``|a| <= max_abs_accel_mps2``, a focal candidate exists); a failing draw is redrawn with the next
``attempt``, so the output is still a pure function of ``(kind, seed, cfg)``.

``intent_seed`` re-draws every latent intent that is still open at the current step (t = 4.9 s,
step 49) from ``default_rng([kind code, seed, attempt, intent_seed, k])``: the first 50 steps
are identical for every ``intent_seed``, the future differs (a different style changes who
yields; a vehicle that has not reached its turn may pick another route; a highway driver may
want another lane).

Track categories follow AV2: the ego ``"AV"`` and fully observed tracks far from it are
``UNSCORED_TRACK``; one fully observed moving agent that comes closest to the ego in the future
is ``FOCAL_TRACK``; other fully observed moving agents within ``scored_radius_m`` of the ego at
the current step are ``SCORED_TRACK``; partially observed tracks are ``TRACK_FRAGMENT``.
Parked cars are ``ObjectType.STATIC`` (their true footprint, 4.6 x 1.9 m, is in
:attr:`SyntheticScene.footprint_m`).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace
from typing import Final

import numpy as np

from mind.core.geometry import boxes_overlap
from mind.data.scenario import Crosswalks, Scenario, ScenarioError, ScenarioMap, Tracks
from mind.data.synthetic.config import SyntheticConfig
from mind.data.synthetic.drivers import (
    DriverParams,
    SimState,
    World,
    initial_state,
    route_poses,
    step,
    with_routes,
)
from mind.data.synthetic.layouts import Layout, highway_layout, intersection_layout, street_layout
from mind.types import (
    BOX_SIZE_M,
    DT_S,
    EGO_TRACK_ID,
    NUM_OBSERVED_STEPS,
    NUM_TOTAL_STEPS,
    ObjectType,
    ScenarioKind,
    TrackCategory,
    wrap_angle,
)

logger = logging.getLogger(__name__)

KIND_CODE: Final[dict[ScenarioKind, int]] = {
    ScenarioKind.HIGHWAY: 1,
    ScenarioKind.STREET: 2,
    ScenarioKind.INTERSECTION: 3,
}
CITY: Final[str] = "synthetic"
TIMESTEP_NS: Final[int] = 100_000_000
MIN_VALID_STEPS: Final[int] = 5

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
_CYCLIST_SPEED = np.array([4.0, 5.0, 6.0])
_BASE_SPEED = {ScenarioKind.INTERSECTION: 11.0, ScenarioKind.STREET: 10.0, ScenarioKind.HIGHWAY: 27.0}
_PARKED_LATERAL_M: Final[float] = -0.7


@dataclass(frozen=True)
class SyntheticScene:
    """A generated scenario together with the simulation that produced it.

    Arrays indexed ``[A, ...]`` are in the scenario's track order (ego last).

    Attributes:
        scenario: the scenario (map frame).
        layout: road layout (local frame); ``rotation``/``translation`` map local to map frame
            (``p_map = p_local @ rotation.T + translation``).
        world, params: the simulation setup (agent order of the simulation, see ``sim_index``).
        state_at_current: :class:`SimState` at the current step (49), in simulation order.
        sim_index: int64 ``[A]`` simulation index of each track.
        route: int64 ``[A, T]`` route followed at each step.
        maneuvering: bool ``[A, T]`` changing lanes or passing at that step.
        style: int64 ``[A]`` latent style (0 timid, 1 normal, 2 aggressive) in the future.
        footprint_m: float64 ``[A, 2]`` true (length, width).
        attempt: the redraw index that produced the scene.
    """

    scenario: Scenario
    layout: Layout
    rotation: np.ndarray
    translation: np.ndarray
    world: World
    params: DriverParams
    state_at_current: SimState
    sim_index: np.ndarray
    route: np.ndarray
    maneuvering: np.ndarray
    style: np.ndarray
    footprint_m: np.ndarray
    attempt: int


@dataclass(frozen=True)
class _Setup:
    layout: Layout
    world: World
    params: DriverParams
    state: SimState
    object_types: np.ndarray
    rotation: np.ndarray
    translation: np.ndarray


@dataclass(frozen=True)
class _Rollout:
    route: np.ndarray  # [T, A]
    s: np.ndarray
    d: np.ndarray
    e: np.ndarray
    v: np.ndarray
    valid: np.ndarray
    maneuvering: np.ndarray
    state_at_current: SimState
    params: DriverParams


# --- sampling ------------------------------------------------------------------------------


def _style_params(rng: np.random.Generator, style: np.ndarray, otype: np.ndarray, base_speed: float):
    """Driver parameter arrays for styles ``[A]`` and object types ``[A]``."""
    n = len(style)
    jitter = rng.uniform(0.92, 1.08, size=(3, n))
    ped = otype == ObjectType.PEDESTRIAN
    cyc = otype == ObjectType.CYCLIST
    v0 = np.where(ped, _PED_SPEED[style], np.where(cyc, _CYCLIST_SPEED[style], base_speed * _STYLE_SPEED_FACTOR[style]))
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
    layout = intersection_layout(int(rng.integers(1, 3)), int(rng.integers(1, 3)), float(rng.choice([3.4, 3.7])))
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
    layout = street_layout(float(rng.choice([3.3, 3.6])))
    n_total = int(rng.integers(cfg.street_min_agents, cfg.street_max_agents + 1))
    n_park = int(rng.integers(1, 4))
    n_ped = int(rng.integers(0, min(3, n_total - n_park - 1) + 1))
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
    layout = highway_layout(n_lanes, float(rng.choice([3.5, 3.7])), ramp)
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


def _setup(kind: ScenarioKind, rng: np.random.Generator, cfg: SyntheticConfig) -> _Setup:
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
    pkw = _style_params(rng, style, otype, _BASE_SPEED[kind])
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
    return _Setup(layout, world, params, state, otype[keep], rot, trans)


def _redraw_intents(setup: _Setup, state: SimState, params: DriverParams, rng: np.random.Generator,
                    cfg: SyntheticConfig) -> tuple[SimState, DriverParams]:
    """Re-draw the latent intents that are still open (styles, untaken turns, desired lanes)."""
    layout = setup.layout
    a = len(state.s)
    style = rng.choice(3, size=a, p=np.asarray(cfg.style_probs))
    pkw = _style_params(rng, style, setup.object_types, _BASE_SPEED[layout.kind])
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


# --- simulation and checks -----------------------------------------------------------------


def _run(setup: _Setup, state: SimState, params: DriverParams, first: int, out: dict[str, np.ndarray],
         snapshot_at: int | None = None) -> tuple[SimState, SimState | None]:
    """Record ``state`` at step ``first`` and step until the horizon, writing into ``out``
    (preallocated ``[T, A]`` buffers; ``maneuvering`` is filled from the recorded lateral targets)."""
    snap = None
    world = setup.world
    route, s, d, e, v = out["route"], out["s"], out["d"], out["e"], out["v"]
    valid, d_target, passing = out["valid"], out["d_target"], out["passing"]
    for t in range(first, NUM_TOTAL_STEPS):
        if t > first:
            state = step(state, world, params)
        route[t], s[t], d[t], e[t], v[t] = state.route, state.s, state.d, state.e, state.v
        valid[t], d_target[t], passing[t] = state.active, state.d_target, state.passing
        if t == snapshot_at:
            snap = state
    # SimState.maneuvering over all recorded steps at once
    sl = slice(first, NUM_TOTAL_STEPS)
    out["maneuvering"][sl] = passing[sl] | (np.abs(d_target[sl] - d[sl]) > 0.1)
    return state, snap


def _rollout(setup: _Setup, future: tuple[SimState, DriverParams] | None = None,
             base: _Rollout | None = None) -> _Rollout:
    a = len(setup.state.s)
    t = NUM_TOTAL_STEPS
    fields = ("route", "s", "d", "e", "v", "valid", "maneuvering")
    if base is None:
        out = {k: np.zeros((t, a)) for k in ("s", "d", "e", "v", "d_target")}
        out["route"] = np.zeros((t, a), np.int64)
        for k in ("valid", "maneuvering", "passing"):
            out[k] = np.zeros((t, a), bool)
        _, snap = _run(setup, setup.state, setup.params, 0, out, snapshot_at=NUM_OBSERVED_STEPS - 1)
        params = setup.params
    else:
        out = {k: getattr(base, k).copy() for k in fields}
        out["d_target"] = np.zeros((t, a))
        out["passing"] = np.zeros((t, a), bool)
        snap = base.state_at_current
        state, params = future
        cur = NUM_OBSERVED_STEPS - 1
        state = step(state, setup.world, params)
        _run(setup, state, params, cur + 1, out)
    return _Rollout(**{k: out[k] for k in fields}, state_at_current=snap, params=params)


def oriented_box_overlaps(positions: np.ndarray, headings: np.ndarray, valid: np.ndarray,
                          sizes: np.ndarray) -> np.ndarray:
    """Pairs of oriented boxes that overlap at some step (:func:`mind.core.geometry.boxes_overlap`
    on the pairs whose bounding circles meet).

    Args:
        positions: float ``[A, T, 2]`` box centres (m).
        headings: float ``[A, T]`` (rad).
        valid: bool ``[A, T]``.
        sizes: float ``[A, 2]`` (length, width) in metres.
    Returns:
        int64 ``[K, 3]`` rows ``(i, j, t)`` with ``i < j`` of overlapping boxes.
    """
    a = positions.shape[0]
    if a < 2:
        return np.zeros((0, 3), np.int64)
    iu, ju = np.triu_indices(a, 1)
    radius = 0.5 * np.hypot(sizes[:, 0], sizes[:, 1])
    dist = np.linalg.norm(positions[iu] - positions[ju], axis=-1)  # [P, T]
    cand = valid[iu] & valid[ju] & (dist < (radius[iu] + radius[ju])[:, None])
    p_idx, t_idx = np.nonzero(cand)
    if len(p_idx) == 0:
        return np.zeros((0, 3), np.int64)
    i, j = iu[p_idx], ju[p_idx]
    hit = boxes_overlap(positions[i, t_idx], headings[i, t_idx], sizes[i], positions[j, t_idx], headings[j, t_idx],
                        sizes[j])
    return np.stack([i[hit], j[hit], t_idx[hit]], axis=-1).astype(np.int64)


def finite_difference_accel(positions: np.ndarray, valid: np.ndarray, dt: float = DT_S) -> np.ndarray:
    """|acceleration| from positions ``[A, T, 2]`` (central second difference; 0 where undefined)."""
    acc = np.linalg.norm(positions[:, 2:] - 2 * positions[:, 1:-1] + positions[:, :-2], axis=-1) / dt**2
    ok = valid[:, 2:] & valid[:, 1:-1] & valid[:, :-2]
    out = np.zeros(valid.shape)
    out[:, 1:-1] = np.where(ok, acc, 0.0)
    return out


def _local_tracks(setup: _Setup, ro: _Rollout):
    xy, heading = route_poses(setup.layout, ro.route.T, ro.s.T, ro.d.T, ro.e.T)
    return xy, heading, ro.valid.T  # [A, T, 2], [A, T], [A, T]


def _size_problem(kind: ScenarioKind, otype: np.ndarray, cfg: SyntheticConfig) -> str | None:
    """Scene-size rule per family (agents besides the ego); ``None`` when it holds."""
    ped = int(np.sum(otype == ObjectType.PEDESTRIAN))
    veh = int(np.sum((otype == ObjectType.VEHICLE) | (otype == ObjectType.CYCLIST)))
    if kind is ScenarioKind.INTERSECTION:
        lo, hi, n = cfg.intersection_min_vehicles, cfg.intersection_max_vehicles, veh
        if ped > cfg.intersection_max_pedestrians:
            return f"{ped} pedestrians > {cfg.intersection_max_pedestrians}"
    elif kind is ScenarioKind.STREET:
        lo, hi, n = cfg.street_min_agents, cfg.street_max_agents, len(otype)
    else:
        lo, hi, n = cfg.highway_min_vehicles, cfg.highway_max_vehicles, veh
    return None if lo <= n <= hi else f"{n} agents outside [{lo}, {hi}]"


def _check(setup: _Setup, ro: _Rollout, cfg: SyntheticConfig) -> str | None:
    xy, heading, valid = _local_tracks(setup, ro)
    if not valid[0].all():
        return "the ego leaves the map or is not present at every step"
    full = valid.all(axis=1) & ~setup.params.is_static
    full[0] = False
    if not full.any():
        return "no fully observed agent besides the ego"
    seen = valid.sum(axis=1) >= MIN_VALID_STEPS
    seen[0] = False
    problem = _size_problem(setup.layout.kind, setup.object_types[seen], cfg)
    if problem:
        return problem
    sizes = np.stack([setup.params.length_m, setup.params.width_m], -1)
    hits = oriented_box_overlaps(xy, heading, valid, sizes)
    if len(hits):
        return f"{len(hits)} box overlaps (first: agents {hits[0, 0]}, {hits[0, 1]} at step {hits[0, 2]})"
    acc = finite_difference_accel(xy, valid)
    if acc.max() > cfg.max_abs_accel_mps2:
        return f"|a| = {acc.max():.2f} m/s^2 exceeds {cfg.max_abs_accel_mps2}"
    return None


# --- output --------------------------------------------------------------------------------


def _transform_map(m: ScenarioMap, rot: np.ndarray, trans: np.ndarray) -> ScenarioMap:
    ln = m.lanes
    lanes = replace(
        ln,
        centerlines=ln.centerlines.transform(rot, trans),
        left_boundaries=ln.left_boundaries.transform(rot, trans),
        right_boundaries=ln.right_boundaries.transform(rot, trans),
    )
    cw = m.crosswalks
    crosswalks = Crosswalks(ids=cw.ids, edge1=cw.edge1 @ rot.T + trans, edge2=cw.edge2 @ rot.T + trans)
    return ScenarioMap(lanes=lanes, crosswalks=crosswalks, drivable_areas=m.drivable_areas.transform(rot, trans))


def _to_scene(kind: ScenarioKind, seed: int, setup: _Setup, ro: _Rollout, cfg: SyntheticConfig,
              attempt: int, rng_noise: np.random.Generator) -> SyntheticScene:
    xy, heading, valid = _local_tracks(setup, ro)
    # agents seen at fewer than MIN_VALID_STEPS steps are not tracks; ego last, so that track ids
    # sort as strings the way AV2's groupby orders them
    seen = np.flatnonzero(valid[1:].sum(axis=1) >= MIN_VALID_STEPS) + 1
    perm = np.concatenate([seen, [0]])
    a = len(perm)
    xy, heading, valid = xy[perm], heading[perm], valid[perm]
    rot, trans = setup.rotation, setup.translation
    theta = float(np.arctan2(rot[1, 0], rot[0, 0]))
    pos = xy @ rot.T + trans
    hdg = wrap_angle(heading + theta)
    speed = ro.v.T[perm]
    vel = speed[..., None] * np.stack([np.cos(hdg), np.sin(hdg)], -1)
    if cfg.position_noise_m > 0:
        noise = rng_noise.normal(0.0, cfg.position_noise_m, pos.shape)
        noise[-1] = 0.0
        pos = pos + noise
    pos = np.where(valid[..., None], pos, 0.0)
    hdg = np.where(valid, hdg, 0.0)
    vel = np.where(valid[..., None], vel, 0.0)
    otype = setup.object_types[perm].astype(np.int64)
    static = otype == ObjectType.STATIC
    ego = a - 1
    cur = NUM_OBSERVED_STEPS - 1
    full = valid.all(axis=1)
    moving = full & ~static
    moving[ego] = False
    dist_future = np.linalg.norm(pos[:, cur:] - pos[ego, cur:][None], axis=-1).min(axis=1)
    score = np.where(moving, dist_future - 50.0 * (otype == ObjectType.VEHICLE), np.inf)
    focal = int(np.argmin(score))
    near = np.linalg.norm(pos[:, cur] - pos[ego, cur], axis=-1) < cfg.scored_radius_m
    cat = np.full(a, int(TrackCategory.TRACK_FRAGMENT), np.int64)
    cat[full] = int(TrackCategory.UNSCORED_TRACK)
    cat[moving & near] = int(TrackCategory.SCORED_TRACK)
    cat[focal] = int(TrackCategory.FOCAL_TRACK)
    cat[ego] = int(TrackCategory.UNSCORED_TRACK)
    # ids name the simulated agent (stable across intent re-draws); equal widths sort like numbers
    ids = np.array([f"{10000 + int(k)}" for k in perm[:-1]] + [EGO_TRACK_ID])
    tracks = Tracks(track_ids=ids, object_types=otype, categories=cat, positions=pos, headings=hdg,
                    velocities=vel, valid=valid)
    scenario = Scenario(
        scenario_id=f"synthetic-{kind.value}-{seed:06d}",
        city=CITY,
        kind=kind,
        timestamps_ns=np.arange(NUM_TOTAL_STEPS, dtype=np.int64) * TIMESTEP_NS,
        tracks=tracks,
        map=_transform_map(setup.layout.map, rot, trans),
        ego_index=ego,
        focal_index=focal,
        num_observed_steps=NUM_OBSERVED_STEPS,
    ).validate()
    return SyntheticScene(
        scenario=scenario,
        layout=setup.layout,
        rotation=rot,
        translation=trans,
        world=setup.world,
        params=ro.params,
        state_at_current=ro.state_at_current,
        sim_index=perm,
        route=ro.route.T[perm],
        maneuvering=ro.maneuvering.T[perm],
        style=ro.params.style[perm],
        footprint_m=np.stack([setup.params.length_m, setup.params.width_m], -1)[perm],
        attempt=attempt,
    )


def generate_scene(kind: str | ScenarioKind, seed: int, cfg: SyntheticConfig | None = None,
                   intent_seed: int | None = None) -> SyntheticScene:
    """Generate one scene with its simulation record (see the module docstring).

    Args:
        kind: ``"intersection"``, ``"street"`` or ``"highway"``.
        seed: non-negative scene seed.
        cfg: settings (defaults: :class:`SyntheticConfig`).
        intent_seed: ``None`` keeps the latent intents over the whole scene; an int re-draws the
            open intents at the current step (the first 50 steps do not depend on it).
    Raises:
        ValueError: unknown kind or negative seed.
        ScenarioError: no valid scene within ``cfg.max_attempts`` redraws.
    """
    kind = ScenarioKind.parse(kind)
    cfg = cfg or SyntheticConfig()
    if int(seed) < 0:
        raise ValueError(f"seed must be >= 0, got {seed}")
    seed = int(seed)
    code = KIND_CODE[kind]
    last = ""
    for attempt in range(cfg.max_attempts):
        rng = np.random.default_rng([code, seed, attempt])
        setup = _setup(kind, rng, cfg)
        ro = _rollout(setup)
        last = _check(setup, ro, cfg) or ""
        if not last:
            break
        logger.debug("synthetic %s seed %d attempt %d rejected: %s", kind.value, seed, attempt, last)
    else:
        raise ScenarioError(f"synthetic-{kind.value}-{seed:06d}: no valid scene in {cfg.max_attempts} attempts ({last})")
    if intent_seed is not None:
        ro = _resample(kind, seed, attempt, int(intent_seed), setup, ro, cfg)
    return _to_scene(kind, seed, setup, ro, cfg, attempt, np.random.default_rng([code, seed, attempt, 7]))


def _resample(kind, seed, attempt, intent_seed, setup, base: _Rollout, cfg) -> _Rollout:
    code = KIND_CODE[kind]
    for k in range(cfg.max_attempts):
        rng = np.random.default_rng([code, seed, attempt, 1 + intent_seed, k])
        future = _redraw_intents(setup, base.state_at_current, setup.params, rng, cfg)
        ro = _rollout(setup, future=future, base=base)
        problem = _check(setup, ro, cfg)
        if problem is None:
            return ro
        logger.debug("synthetic %s seed %d intent %d try %d rejected: %s", kind.value, seed, intent_seed, k, problem)
    logger.warning("synthetic-%s-%06d: no valid future for intent_seed=%d; keeping the original intents",
                   kind.value, seed, intent_seed)
    return base


def generate_scenario(kind: str | ScenarioKind, seed: int, cfg: SyntheticConfig | None = None,
                      intent_seed: int | None = None) -> Scenario:
    """Generate one synthetic :class:`~mind.data.scenario.Scenario` (see :func:`generate_scene`)."""
    return generate_scene(kind, seed, cfg, intent_seed).scenario


def resample_future(kind: str | ScenarioKind, seed: int, intent_seed: int,
                    cfg: SyntheticConfig | None = None) -> Scenario:
    """The scene ``(kind, seed)`` with the same first 5 s and intents re-drawn from ``intent_seed``."""
    return generate_scenario(kind, seed, cfg, intent_seed=intent_seed)
