"""Synthetic traffic on a real Argoverse 2 map: ``(map, seed) -> Scenario`` with latent intents.

A scene draws (from ``numpy.random.default_rng([REAL_MAP_CODE, crc32(map id), seed, attempt])``)
the ego and the other agents on routes of :func:`~mind.data.synthetic.real_map_layout.real_map_layout`
(the real lane graph: successor chains, lane changes into neighbours, crosswalk walks):

* the ego (simulation agent 0) on a vehicle route, routes through an intersection
  ``ego_intersection_weight`` times likelier, timed to reach its first intersection lane
  ``ego_arrival_s`` after step 0, with a desired speed that keeps it on the map for the 11 s;
* other vehicles (a ``cyclist_prob`` share of them cyclists, on bike lanes where the map has
  them), a ``conflict_share`` of them on routes that cross or merge into the ego's, timed to reach
  that conflict ``conflict_arrival_s`` after step 0 (the procedural intersection's recipe),
  the rest anywhere on the map; a ``late_entry_prob`` share enters later at its route start;
* pedestrians on crosswalk walks, most entering during the scene;
* every agent a latent style (timid / normal / aggressive) that sets its IDM parameters and
  critical gap.

The agents present at step 0 are spaced greedily (ego first); the rest enter later at their
route start or are dropped. The reactive drivers (:func:`mind.data.synthetic.rollout.rollout`)
resolve the real conflict points by gap acceptance. The scene is checked as procedural scenes
are (ego present at every step, a fully observed agent besides the ego, oriented boxes never
overlap, ``|a| <= max_abs_accel_mps2``); an agent in a box overlap or over the acceleration bound
is removed and the scene re-run (up to ``max_repairs`` times) before the draw is redrawn with the
next ``attempt``, so the output is a pure function of ``(map, seed, cfg)``. The scene is output in
the real map's frame (:mod:`mind.data.synthetic.real_map_output`).
"""

from __future__ import annotations

import logging
import zlib
from dataclasses import dataclass, fields, replace
from typing import Final

import numpy as np

from mind.data.scenario import ScenarioError
from mind.data.synthetic.checks import finite_difference_accel, oriented_box_overlaps
from mind.data.synthetic.driver_state import DriverParams, World, initial_state
from mind.data.synthetic.drivers import route_poses
from mind.data.synthetic.real_map_layout import RealMapLayout, RouteClass
from mind.data.synthetic.rollout import Rollout, local_tracks, rollout
from mind.data.synthetic.route_tables import Relation
from mind.data.synthetic.sampling import SceneSetup, style_params
from mind.types import BOX_SIZE_M, DT_S, NUM_TOTAL_STEPS, ObjectType
from mind.utils.validate import check_numeric_fields

logger = logging.getLogger(__name__)

REAL_MAP_CODE: Final[int] = 4  # after the procedural families' codes 1..3
#: Agents seen at fewer steps are not tracks (as in the procedural checks).
_HORIZON_S: Final[float] = NUM_TOTAL_STEPS * DT_S


@dataclass(frozen=True)
class RealMapConfig:
    """Settings of :func:`generate_real_map_scene` (SI units; ``*_min`` / ``*_max`` pairs are ranges).

    Attributes:
        min_vehicles, max_vehicles: other vehicles (cyclists included) drawn per scene.
        max_pedestrians: pedestrians drawn per scene (0 on maps without crosswalks).
        cyclist_prob: share of the other vehicles that are cyclists.
        vehicle_speed_mps: desired speed of a normal-style driver before the curvature limit.
        cyclist_speed_mps: desired speed of a normal-style cyclist.
        ego_speed_min_mps, ego_speed_max_mps: the ego's speed at step 0.
        ego_arrival_min_s, ego_arrival_max_s: when the ego reaches its first intersection lane.
        ego_intersection_weight: sampling weight of ego routes through an intersection (others: 1).
        conflict_share: share of the other vehicles timed at a conflict with the ego's route.
        conflict_arrival_min_s, conflict_arrival_max_s: when those reach the conflict.
        other_speed_min_mps, other_speed_max_mps: speed at step 0 of the other vehicles.
        late_entry_prob: share of the other vehicles that enter later at their route start.
        pedestrian_late_prob: share of pedestrians that enter during the scene.
        style_prob_timid, style_prob_normal, style_prob_aggressive: prior of the latent style.
        scored_radius_m: fully observed moving agents this close to the ego now are scored.
        max_abs_accel_mps2: acceptance bound on ``|a|`` from positions.
        max_repairs: re-runs with the offending agents removed before a redraw.
        max_attempts: redraws before the scene fails.
    """

    min_vehicles: int = 4
    max_vehicles: int = 12
    max_pedestrians: int = 4
    cyclist_prob: float = 0.15
    vehicle_speed_mps: float = 11.0
    cyclist_speed_mps: float = 5.0
    ego_speed_min_mps: float = 4.0
    ego_speed_max_mps: float = 10.0
    ego_arrival_min_s: float = 3.0
    ego_arrival_max_s: float = 7.0
    ego_intersection_weight: float = 4.0
    conflict_share: float = 0.5
    conflict_arrival_min_s: float = 1.0
    conflict_arrival_max_s: float = 10.0
    other_speed_min_mps: float = 3.0
    other_speed_max_mps: float = 10.0
    late_entry_prob: float = 0.2
    pedestrian_late_prob: float = 0.6
    style_prob_timid: float = 0.25
    style_prob_normal: float = 0.5
    style_prob_aggressive: float = 0.25
    scored_radius_m: float = 40.0
    max_abs_accel_mps2: float = 6.0
    max_repairs: int = 4
    max_attempts: int = 12

    def __post_init__(self) -> None:
        check_numeric_fields(self, "RealMapConfig")
        for f in fields(self):
            if getattr(self, f.name) < 0:
                raise ValueError(f"RealMapConfig.{f.name}: must be >= 0, got {getattr(self, f.name)}")
        for lo, hi in (("min_vehicles", "max_vehicles"), ("ego_speed_min_mps", "ego_speed_max_mps"),
                       ("ego_arrival_min_s", "ego_arrival_max_s"), ("conflict_arrival_min_s", "conflict_arrival_max_s"),
                       ("other_speed_min_mps", "other_speed_max_mps")):
            if getattr(self, lo) > getattr(self, hi):
                raise ValueError(f"RealMapConfig.{lo}={getattr(self, lo)} exceeds {hi}={getattr(self, hi)}")
        if self.min_vehicles < 1:
            raise ValueError("RealMapConfig.min_vehicles: a scene needs at least one other vehicle")
        for name in ("cyclist_prob", "conflict_share", "late_entry_prob", "pedestrian_late_prob"):
            if getattr(self, name) > 1:
                raise ValueError(f"RealMapConfig.{name}: a probability, got {getattr(self, name)}")
        total = self.style_prob_timid + self.style_prob_normal + self.style_prob_aggressive
        if abs(total - 1.0) > 1e-6:
            raise ValueError(f"RealMapConfig.style_prob_*: must sum to 1, got {total}")
        if self.max_abs_accel_mps2 < 5.0:
            raise ValueError("RealMapConfig.max_abs_accel_mps2: drivers brake at up to 5 m/s^2; use >= 5")
        if self.max_attempts < 1:
            raise ValueError("RealMapConfig.max_attempts: must be >= 1")
        if self.vehicle_speed_mps <= 0 or self.cyclist_speed_mps <= 0:
            raise ValueError("RealMapConfig.vehicle_speed_mps / cyclist_speed_mps: must be > 0")

    @property
    def style_probs(self) -> tuple[float, float, float]:
        return (self.style_prob_timid, self.style_prob_normal, self.style_prob_aggressive)


def map_seed(map_id: str) -> int:
    """The map's part of the scene seed: CRC-32 of its id (stable across runs and machines)."""
    return int(zlib.crc32(map_id.encode()))


def _footprint(otype: np.ndarray) -> np.ndarray:
    """float64 ``[A, 2]`` (length, width) in metres per object type."""
    table = np.array([BOX_SIZE_M[t] for t in ObjectType], dtype=np.float64)
    return table[otype]


def _driver_params(rng: np.random.Generator, otype: np.ndarray, cfg: RealMapConfig) -> dict[str, np.ndarray]:
    """Style and IDM parameters ``[A]`` of agents of types ``otype`` (the procedural generator's
    style table, :func:`mind.data.synthetic.sampling.style_params`)."""
    style = rng.choice(3, size=len(otype), p=np.asarray(cfg.style_probs))
    return style_params(rng, style, otype, cfg.vehicle_speed_mps, cfg.cyclist_speed_mps)


def _draw_ego(rl: RealMapLayout, rng: np.random.Generator, cfg: RealMapConfig) -> tuple[int, float, float, float]:
    """Route, arc length (m), speed (m/s) and desired-speed cap (m/s) of the ego."""
    rt = rl.layout.routes
    veh = np.flatnonzero(rl.route_class == RouteClass.VEHICLE)
    if len(veh) == 0:
        raise ScenarioError(f"{rl.source}: no vehicle route for the ego")
    weight = np.where(np.isfinite(rl.intersection_s_m[veh]), cfg.ego_intersection_weight, 1.0) * rt.length_m[veh]
    route = int(rng.choice(veh, p=weight / weight.sum()))
    v = float(rng.uniform(cfg.ego_speed_min_mps, cfg.ego_speed_max_mps))
    s_inter = rl.intersection_s_m[route]
    length = float(rt.length_m[route])
    if np.isfinite(s_inter):
        s = s_inter - v * rng.uniform(cfg.ego_arrival_min_s, cfg.ego_arrival_max_s)
    else:
        s = rng.uniform(0.0, 0.3 * length)
    s = float(np.clip(s, 0.0, max(length - 10.0, 0.0)))
    cap = (length - s - BOX_SIZE_M[ObjectType.VEHICLE][0]) / (_HORIZON_S + 0.5)  # stays on the map for 11 s
    return route, s, min(v, max(cap, 0.0)), cap


def _draw_others(rl: RealMapLayout, rng: np.random.Generator, cfg: RealMapConfig, ego_route: int):
    """Object types, routes, arc lengths (m), speeds (m/s) and entry steps ``[N]`` of the other agents."""
    rt, pt = rl.layout.routes, rl.layout.pairs
    cls = rl.route_class
    veh_routes = np.flatnonzero(cls == RouteClass.VEHICLE)
    bike_routes = np.flatnonzero(cls == RouteClass.BIKE)
    walks = np.flatnonzero(cls == RouteClass.WALK)
    n_veh = int(rng.integers(cfg.min_vehicles, cfg.max_vehicles + 1))
    n_ped = int(rng.integers(0, cfg.max_pedestrians + 1)) if len(walks) else 0
    otype = np.concatenate([np.full(n_veh, int(ObjectType.VEHICLE)), np.full(n_ped, int(ObjectType.PEDESTRIAN))])
    otype[:n_veh] = np.where(rng.random(n_veh) < cfg.cyclist_prob, int(ObjectType.CYCLIST), otype[:n_veh])
    n = len(otype)
    ped = otype == ObjectType.PEDESTRIAN
    cyc = otype == ObjectType.CYCLIST
    conflict = np.flatnonzero(((pt.relation[:, ego_route] == Relation.CROSS) | (pt.relation[:, ego_route] == Relation.MERGE))
                              & (cls == RouteClass.VEHICLE))
    timed = ~ped & ~cyc & (rng.random(n) < cfg.conflict_share) & (len(conflict) > 0)
    route = rng.choice(veh_routes, n)
    if len(conflict):
        route = np.where(timed, rng.choice(conflict, n), route)
    if len(bike_routes):
        route = np.where(cyc, rng.choice(bike_routes, n), route)
    route = np.where(ped, rng.choice(walks, n) if len(walks) else 0, route)
    v = np.where(ped, 0.0, rng.uniform(cfg.other_speed_min_mps, cfg.other_speed_max_mps, n))
    v = np.where(cyc, np.minimum(v, cfg.cyclist_speed_mps), v)
    length = rt.length_m[route]
    t_arr = rng.uniform(cfg.conflict_arrival_min_s, cfg.conflict_arrival_max_s, n)
    s = np.where(timed, pt.zone_start_m[route, ego_route] - 3.0 - v * t_arr, rng.uniform(0.0, 0.8, n) * length)
    s = np.where(ped, rng.uniform(0.0, 1.5, n), s)
    enter = np.where(s < 0, np.ceil(-s / np.maximum(v, 1.0) / DT_S), 0).astype(np.int64)
    late = ~ped & ~timed & (rng.random(n) < cfg.late_entry_prob)
    enter = np.where(late, rng.integers(5, 60, n), enter)
    enter = np.where(ped & (rng.random(n) < cfg.pedestrian_late_prob), rng.integers(0, 70, n), enter)
    s = np.where((enter > 0) | (s < 0), 0.0, s)
    return otype.astype(np.int64), route.astype(np.int64), s, v, enter


def _place(rl: RealMapLayout, route: np.ndarray, s: np.ndarray, v: np.ndarray, size: np.ndarray,
           present: np.ndarray) -> np.ndarray:
    """Greedy spacing of the agents present at step 0 (agent 0 first): bool ``[A]`` kept.

    An agent is not placed closer than ``(L_i + L_j)/2 + 1 m`` (centres) to a placed agent, nor,
    on a shared lane (``FOLLOW`` / ``MERGE``), closer than ``(L_i + L_j)/2 + 2 m + v`` along it.
    """
    lay = rl.layout
    xy, _ = route_poses(lay, route, s, np.zeros_like(s), np.zeros_like(s))
    rel = lay.pairs.relation[np.ix_(route, route)]
    offset = lay.pairs.offset_m[np.ix_(route, route)]
    shared = (rel == Relation.FOLLOW) | (rel == Relation.MERGE)
    half = 0.5 * (size[:, 0][:, None] + size[:, 0][None, :])
    dist = np.linalg.norm(xy[:, None] - xy[None, :], axis=-1)
    along = np.abs(s[None, :] - offset - s[:, None])
    need = half + 2.0 + np.maximum(v[:, None], v[None, :])
    clash = (dist < half + 1.0) | (shared & (along < need))
    kept = np.zeros(len(s), bool)
    for i in np.flatnonzero(present):
        if not np.any(kept & (clash[i] | clash[:, i])):
            kept[i] = True
    return kept


def sample_real_setup(rl: RealMapLayout, rng: np.random.Generator, cfg: RealMapConfig) -> SceneSetup:
    """Draw one scene on ``rl`` (see the module docstring); agent 0 is the ego."""
    ego_route, ego_s, ego_v, ego_cap = _draw_ego(rl, rng, cfg)
    otype, route, s, v, enter = _draw_others(rl, rng, cfg, ego_route)
    otype = np.concatenate([[int(ObjectType.VEHICLE)], otype])
    route = np.concatenate([[ego_route], route])
    s = np.concatenate([[ego_s], s])
    v = np.concatenate([[ego_v], v])
    enter = np.concatenate([[0], enter])
    a = len(otype)
    size = _footprint(otype)
    kept = _place(rl, route, s, v, size, enter == 0)
    movable = otype != ObjectType.PEDESTRIAN
    late = (enter == 0) & ~kept & movable
    enter = np.where(late, rng.integers(5, 60, a), enter)
    s = np.where(late, 0.0, s)
    keep = ~((enter == 0) & ~kept & ~movable) & (enter < 90)
    keep[0] = True
    pkw = _driver_params(rng, otype, cfg)
    pkw["desired_speed"][0] = float(np.clip(pkw["desired_speed"][0], 1.0, max(ego_cap, 1.0)))
    rt = rl.layout.routes
    v_curve = rt.speed_limit[route, np.minimum((s / rt.ds_m).astype(np.int64), rt.speed_limit.shape[1] - 1)]
    v = np.minimum(np.minimum(v, pkw["desired_speed"]), v_curve)  # no spawn above the curve's speed limit
    params = DriverParams(
        **pkw,
        length_m=size[:, 0],
        width_m=size[:, 1],
        is_static=np.zeros(a, bool),
        is_ped=otype == ObjectType.PEDESTRIAN,
        enter_step=enter.astype(np.int64),
        desired_lane=np.full(a, -1, np.int64),
        is_ramp=np.zeros(a, bool),
    )
    return _subset(rl, params, otype, route, s, v, enter == 0, keep)


def _subset(rl: RealMapLayout, params: DriverParams, otype: np.ndarray, route: np.ndarray, s: np.ndarray,
            v: np.ndarray, active: np.ndarray, keep: np.ndarray) -> SceneSetup:
    """The setup of the agents in ``keep`` (bool ``[A]``), in the map frame."""
    lay = rl.layout
    params = DriverParams(**{k: getattr(params, k)[keep] for k in params.__dataclass_fields__})
    zeros = np.zeros(int(keep.sum()))
    state = initial_state(lay, route[keep], s[keep], zeros, v[keep], active[keep])
    return SceneSetup(lay, World(layout=lay), params, state, otype[keep], np.eye(2), np.zeros(2))


def _problems(setup: SceneSetup, ro: Rollout, cfg: RealMapConfig) -> tuple[str | None, np.ndarray]:
    """The first failing check (``None`` when accepted) and bool ``[A]`` agents to remove to repair it."""
    xy, heading, valid = local_tracks(setup, ro)
    a = len(valid)
    drop = np.zeros(a, bool)
    if not valid[0].all():
        return "the ego leaves the map or is not present at every step", drop
    sizes = np.stack([setup.params.length_m, setup.params.width_m], -1)
    hits = oriented_box_overlaps(xy, heading, valid, sizes)
    if len(hits):
        drop[np.where(hits[:, 0] == 0, hits[:, 1], np.maximum(hits[:, 0], hits[:, 1]))] = True
        return f"{len(hits)} box overlaps (first: agents {hits[0, 0]}, {hits[0, 1]} at step {hits[0, 2]})", drop
    acc = finite_difference_accel(xy, valid)
    over = acc.max(axis=1) > cfg.max_abs_accel_mps2
    if over.any():
        drop = over.copy()
        return f"|a| = {acc.max():.2f} m/s^2 exceeds {cfg.max_abs_accel_mps2}", drop
    full = valid.all(axis=1) & ~setup.params.is_static
    full[0] = False
    if not full.any():
        return "no fully observed agent besides the ego", drop
    return None, drop


@dataclass(frozen=True)
class RealMapDraw:
    """An accepted simulation on a real map: the setup, its rollout and the draw that produced it."""

    layout: RealMapLayout
    setup: SceneSetup
    rollout: Rollout
    attempt: int
    repairs: int


def simulate_real_map(rl: RealMapLayout, seed: int, cfg: RealMapConfig) -> RealMapDraw:
    """Draw, simulate, check and repair a scene on ``rl`` (see the module docstring).

    Raises:
        ValueError: negative seed.
        ScenarioError: no valid scene within ``cfg.max_attempts`` draws.
    """
    if int(seed) < 0:
        raise ValueError(f"seed must be >= 0, got {seed}")
    last = ""
    for attempt in range(cfg.max_attempts):
        rng = np.random.default_rng([REAL_MAP_CODE, map_seed(rl.map_id), int(seed), attempt])
        setup = sample_real_setup(rl, rng, cfg)
        for repair in range(cfg.max_repairs + 1):
            ro = rollout(setup)
            problem, drop = _problems(setup, ro, cfg)
            if problem is None:
                return RealMapDraw(rl, setup, ro, attempt, repair)
            last = problem
            if drop[0] or not drop.any() or repair == cfg.max_repairs:
                break
            keep = ~drop
            setup = replace(setup, params=DriverParams(**{k: getattr(setup.params, k)[keep]
                                                            for k in setup.params.__dataclass_fields__}),
                            state=initial_state(rl.layout, setup.state.route[keep], setup.state.s[keep],
                                                setup.state.d[keep], setup.state.v[keep], setup.state.active[keep]),
                            object_types=setup.object_types[keep])
        logger.debug("real map %s seed %d attempt %d rejected: %s", rl.map_id, seed, attempt, last)
    raise ScenarioError(f"av2map-{rl.map_id}-{int(seed):06d}: no valid scene in {cfg.max_attempts} attempts ({last})")
