"""Other agents of the closed-loop simulator: log replay, reactive IDM followers, adversarial scripts.

Every non-ego track has one behaviour (``AgentsConfig.default_behavior`` or a per-track
:class:`AgentSpec`):

* **replay** (non-reactive): exactly the logged state at every step, invalid where the log is (and
  after the log ends).
* **reactive**: from its activation step (the handover step, or the first logged step after it
  when the track appears later) the agent follows its *path* with an IDM speed. The path is the
  geometry of its whole log (points at least ``path_spacing_m`` apart along the driven arc
  length), extended straight by ``path_extension_m`` at both ends; an agent that never moves gets a
  straight path along its logged heading. The IDM leader is the nearest agent ahead whose centre
  lies within ``lateral_threshold_m`` of the path inside the look-ahead window — the ego included,
  so the agent yields to an ego that is on its path. Gaps are centre arc-length differences minus
  the two half-lengths; the leader speed is its velocity projected on the path tangent.
  Where a follower's path crosses the ego's route (the first point ahead within
  ``conflict_radius_m`` of the route, at an angle of at least ``conflict_min_angle_deg``) it
  resolves the conflict with the ego by gap acceptance, like the synthetic generator's drivers do
  among themselves (``yield_to_ego``): it stops ``stop_margin_m`` before the conflict point unless it
  reaches the point more than ``critical_gap_s`` before the ego, or can no longer stop at
  ``commit_decel_mps2``, or the ego is stopped, farther than ``yield_range_m`` or already through.
* **adversarial** scripts, active from ``trigger_time_s`` on (a reactive follower before):
  ``sudden_accel`` — accelerate at ``accel_mps2`` up to ``target_speed_mps``, no longer braking for
  anyone; ``intention_switch`` — follow an alternative path from the map (``maneuver`` straight /
  left / right at the first fork of its logged lane chain; upstream's "turning -> straight"), with
  IDM up to ``target_speed_mps`` and max acceleration ``accel_mps2`` after the trigger;
  ``right_of_way`` — keep the logged path but remove the ego from the leader search and accelerate
  (IDM, ``accel_mps2`` / ``target_speed_mps``) into the conflict point with the ego, ignoring it.

The IDM acceleration is computed once per 10 Hz step and held over it (the speed is integrated
exactly, stopping at 0). All updates are vectorised over the followers.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from mind.core.geometry import (
    Route,
    dedupe_points,
    extend_straight,
    interpolate_polyline,
    project_to_polyline,
    resample_polyline,
)
from mind.data.scenario import Scenario
from mind.sim.agent_config import AgentsConfig, AgentSpec, Behavior, IDMConfig, Script
from mind.sim.route import MatchConfig, chain_polyline, extend_lane_chain, match_lanes, pick_branch
from mind.sim.state import FollowerState
from mind.types import DT_S, ObjectType, box_sizes

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class Followers:
    """Static data of the path-following agents (``N`` of them, ``M`` path vertices).

    Attributes:
        track_index: int64 ``[N]`` row in the scenario tracks.
        paths: float64 ``[N, M, 2]``; arc: float64 ``[N, M]`` arc length.
        half_length: float64 ``[N]`` half box length (m).
        activation_step: int64 ``[N]`` step at which the follower takes over from its log
            (``-1``: never, the track has no logged state at or after the handover).
        init_s, init_v: float64 ``[N]`` path arc length and speed at activation.
        trigger_step: int64 ``[N]`` step from which the post-trigger parameters apply.
        desired_speed: float64 ``[N, 2]`` (before, after trigger) m/s.
        max_accel: float64 ``[N, 2]`` (before, after) m/s².
        ignore_ego: bool ``[N, 2]`` (before, after).
        ignore_all: bool ``[N, 2]`` (before, after): no leader at all (pure acceleration).
        time_headway, comfort_decel: float64 ``[N]``.
        conflict_s: float64 ``[N]`` arc length of the follower's conflict point with the ego
            route (``nan``: none); ego_conflict_s: ``[N]`` its arc length on the ego route.
        ego_route: the ego's :class:`Route` (``None``: no conflicts with it).
    """

    track_index: np.ndarray
    paths: np.ndarray
    arc: np.ndarray
    half_length: np.ndarray
    activation_step: np.ndarray
    init_s: np.ndarray
    init_v: np.ndarray
    trigger_step: np.ndarray
    desired_speed: np.ndarray
    max_accel: np.ndarray
    ignore_ego: np.ndarray
    ignore_all: np.ndarray
    time_headway: np.ndarray
    comfort_decel: np.ndarray
    conflict_s: np.ndarray
    ego_conflict_s: np.ndarray
    ego_route: Route | None

    @property
    def num(self) -> int:
        return int(len(self.track_index))


def _logged_path(positions: np.ndarray, heading: float, cfg: IDMConfig) -> np.ndarray:
    """Path geometry of a logged track ``[K, 2]`` (valid steps in time order)."""
    if len(positions) >= 2:
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(positions, axis=0), axis=1))])
        bucket = np.floor(s / cfg.path_spacing_m).astype(np.int64)
        keep = np.concatenate([[True], bucket[1:] != bucket[:-1]])
        keep[-1] = True
        pts = dedupe_points(positions[keep], 0.05)
        if len(pts) >= 2 and s[-1] >= 2.0 * cfg.path_spacing_m:
            return pts
    d = np.array([np.cos(heading), np.sin(heading)])
    return np.stack([positions[-1], positions[-1] + d])


def _alternative_path(scenario: Scenario, row: int, step: int, maneuver: str, cfg: IDMConfig) -> np.ndarray | None:
    """Logged path up to ``step`` then the ``maneuver`` branch at the first fork of its lane chain."""
    lanes = scenario.map.lanes
    t = scenario.tracks
    valid = np.flatnonzero(t.valid[row])
    ahead = valid[valid >= step]
    chain = match_lanes(lanes, t.positions[row, ahead], t.headings[row, ahead], MatchConfig())
    if len(chain) == 0:
        return None
    chain = list(chain)
    pred = lanes.predecessors[lanes.predecessors[:, 0] == chain[0], 1] if len(lanes.predecessors) else []
    if len(pred):
        chain.insert(0, int(pred[0]))
    new = None
    for i in range(1, len(chain)):
        sib = lanes.successors[lanes.successors[:, 0] == chain[i - 1], 1]
        if len(sib) > 1:
            alt = pick_branch(lanes, sib, maneuver)
            if alt != chain[i]:
                new = chain[:i] + [alt]
                break
    if new is None:
        new = chain
    new = extend_lane_chain(lanes, np.asarray(new), 120.0, maneuver)
    poly = chain_polyline(lanes, new)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(poly, axis=0), axis=1))])
    s0, _ = project_to_polyline(t.positions[row, step], poly, arc)
    tail = poly[arc > s0 + cfg.path_spacing_m]
    past = valid[valid <= step]
    head = _logged_path(t.positions[row, past], float(t.headings[row, step]), cfg)
    if len(tail) == 0:
        return None
    return dedupe_points(np.concatenate([head, tail]), 0.05)


def route_conflicts(
    paths: np.ndarray, arc: np.ndarray, init_s: np.ndarray, route: Route, idm: IDMConfig,
) -> tuple[np.ndarray, np.ndarray]:
    """Where each path first meets the ego route ahead of ``init_s`` at a crossing angle.

    Args:
        paths ``[N, M, 2]``, arc ``[N, M]``: follower paths; init_s ``[N]``: their start arc lengths.
        route: the ego route.
    Returns:
        ``(conflict_s [N], ego_conflict_s [N])`` arc lengths on the path and on the route; ``nan``
        where the path never comes within ``conflict_radius_m`` ahead, or meets the route at less
        than ``conflict_min_angle_deg`` (a lane shared with the ego: the IDM leader rule applies).
    """
    n = len(paths)
    none = np.full(n, np.nan)
    if n == 0:
        return none, none.copy()
    route_points, route_arc = route.points, route.arc_length
    s_r, lat = route.project(paths)  # [N, M]
    near = (np.abs(lat) <= idm.conflict_radius_m) & (arc > init_s[:, None])
    has = near.any(axis=1)
    k = np.argmax(near, axis=1)  # first vertex ahead in the zone
    rows = np.arange(n)
    k1 = np.minimum(k + 1, paths.shape[1] - 1)
    k0 = np.maximum(k1 - 1, 0)
    t_path = paths[rows, k1] - paths[rows, k0]
    r_pts = np.broadcast_to(route_points, (n, *route_points.shape))
    r_arc = np.broadcast_to(route_arc, (n, len(route_arc)))
    ahead, _ = interpolate_polyline(r_pts, r_arc, np.minimum(s_r[rows, k] + 0.5, route_arc[-1]))
    behind, _ = interpolate_polyline(r_pts, r_arc, np.maximum(s_r[rows, k] - 0.5, 0.0))
    t_route = ahead - behind
    cos = np.sum(t_path * t_route, -1) / np.maximum(np.linalg.norm(t_path, axis=-1) * np.linalg.norm(t_route, axis=-1), 1e-9)
    crossing = has & (cos <= np.cos(np.radians(idm.conflict_min_angle_deg)))
    return np.where(crossing, arc[rows, k], np.nan), np.where(crossing, s_r[rows, k], np.nan)


def build_followers(
    scenario: Scenario, cfg: AgentsConfig, handover_step: int, rng: np.random.Generator,
    ego_route: Route | None = None,
) -> tuple[Followers, np.ndarray]:
    """Select and prepare the path-following agents.

    Args:
        scenario: the scenario (its log gives paths and activation states).
        cfg: :class:`AgentsConfig`.
        handover_step: step at which the ego is handed to the planner.
        rng: random generator (IDM parameter jitter).
        ego_route: the ego's route, for the conflicts with it (none: no yielding).
    Returns:
        ``(followers, is_follower bool [A])``.
    Raises:
        ValueError: a spec names a track id that is not in the scenario, or the ego.
    """
    t = scenario.tracks
    a = t.num_agents
    ids = np.asarray(t.track_ids).astype(str)
    specs: dict[int, AgentSpec] = {}
    for spec in cfg.agents:
        rows = np.flatnonzero(ids == spec.track_id)
        if len(rows) != 1:
            raise ValueError(f"sim agents: track_id {spec.track_id!r} is not in scenario {scenario.scenario_id}")
        if rows[0] == scenario.ego_index:
            raise ValueError(f"sim agents: track_id {spec.track_id!r} is the ego; it is driven by the planner")
        specs[int(rows[0])] = spec
    reactive_codes = np.array([int(ObjectType.from_av2_name(n)) for n in cfg.reactive_types], dtype=np.int64)
    is_follower = np.zeros(a, dtype=bool)
    if cfg.default_behavior == Behavior.REACTIVE:
        is_follower = np.isin(t.object_types, reactive_codes)
    for row, spec in specs.items():
        is_follower[row] = spec.behavior != Behavior.REPLAY
    is_follower[scenario.ego_index] = False

    idm = cfg.idm
    rows = np.flatnonzero(is_follower)
    paths, acts, init_s, init_v = [], [], [], []
    trig, v0, amax, ign_ego, ign_all = [], [], [], [], []
    speeds = np.linalg.norm(t.velocities, axis=-1)
    for row in rows:  # one-off set-up per follower (paths differ in length and source)
        valid = np.flatnonzero(t.valid[row])
        later = valid[valid >= handover_step]
        act = int(later[0]) if len(later) else -1
        ref = act if act >= 0 else int(valid[-1])
        spec = specs.get(int(row))
        poly = None
        if spec is not None and spec.script == Script.INTENTION_SWITCH and act >= 0:
            poly = _alternative_path(scenario, int(row), act, spec.maneuver, idm)
            if poly is None:
                logger.warning("agent %s: no alternative %s path on the map; keeping its log", ids[row], spec.maneuver)
        if poly is None:
            poly = _logged_path(t.positions[row, valid], float(t.headings[row, ref]), idm)
        poly = extend_straight(poly, idm.path_extension_m, idm.path_extension_m)
        poly = resample_polyline(poly, idm.path_points)
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(poly, axis=0), axis=1))])
        s0, _ = project_to_polyline(t.positions[row, ref], poly, arc)
        paths.append(poly)
        acts.append(act)
        init_s.append(float(s0))
        init_v.append(float(speeds[row, ref]))
        free = idm.desired_speed_mps if idm.desired_speed_mps is not None else float(speeds[row, valid].max())
        free = max(free, idm.min_desired_speed_mps)
        if spec is None or spec.script == Script.NONE:
            trig.append(np.iinfo(np.int64).max)
            v0.append((free, free))
            amax.append((idm.max_accel_mps2, idm.max_accel_mps2))
            ign_ego.append((False, False))
            ign_all.append((False, False))
        else:
            trig.append(int(round(spec.trigger_time_s / DT_S)))
            v0.append((free, spec.target_speed_mps))
            amax.append((idm.max_accel_mps2, spec.accel_mps2))
            ign_ego.append((False, spec.script in (Script.RIGHT_OF_WAY, Script.SUDDEN_ACCEL)))
            ign_all.append((False, spec.script == Script.SUDDEN_ACCEL))
    n = len(rows)
    jitter = 1.0 + idm.param_jitter * rng.standard_normal((3, n)) if idm.param_jitter > 0 else np.ones((3, n))
    jitter = np.clip(jitter, 0.5, 1.5)
    m = idm.path_points
    paths_arr = np.asarray(paths, dtype=np.float64).reshape(n, m, 2)
    arc_arr = np.asarray([np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))]) for p in paths]).reshape(n, m)
    init_arr = np.asarray(init_s, dtype=np.float64)
    if idm.yield_to_ego and ego_route is not None:
        conflict_s, ego_conflict_s = route_conflicts(paths_arr, arc_arr, init_arr, ego_route, idm)
    else:
        conflict_s, ego_conflict_s = np.full(n, np.nan), np.full(n, np.nan)
    followers = Followers(
        track_index=rows.astype(np.int64),
        paths=paths_arr,
        arc=arc_arr,
        half_length=box_sizes(t.object_types[rows])[:, 0] / 2.0 if n else np.zeros(0),
        activation_step=np.asarray(acts, dtype=np.int64),
        init_s=init_arr,
        init_v=np.asarray(init_v, dtype=np.float64),
        trigger_step=np.asarray(trig, dtype=np.int64),
        desired_speed=np.asarray(v0, dtype=np.float64).reshape(n, 2),
        max_accel=np.asarray(amax, dtype=np.float64).reshape(n, 2) * jitter[1][:, None],
        ignore_ego=np.asarray(ign_ego, dtype=bool).reshape(n, 2),
        ignore_all=np.asarray(ign_all, dtype=bool).reshape(n, 2),
        time_headway=idm.time_headway_s * jitter[0],
        comfort_decel=idm.comfort_decel_mps2 * jitter[2],
        conflict_s=conflict_s,
        ego_conflict_s=ego_conflict_s,
        ego_route=ego_route,
    )
    if n:
        logger.info("sim agents: %d path followers (%d scripted, %d crossing the ego route) among %d tracks",
                    n, len(specs), int(np.isfinite(conflict_s).sum()), a)
    return followers, is_follower


def initial_follower_state(followers: Followers, step: int) -> FollowerState:
    """Follower state at ``step``: those whose activation step is ``<= step`` start active."""
    active = (followers.activation_step >= 0) & (followers.activation_step <= step)
    return FollowerState(
        s=followers.init_s.copy(),
        v=followers.init_v.copy(),
        active=active,
        done=np.zeros(followers.num, dtype=bool),
    )


def _leaders(
    followers: Followers,
    state: FollowerState,
    positions: np.ndarray,
    velocities: np.ndarray,
    valid: np.ndarray,
    half_lengths: np.ndarray,
    exclude: np.ndarray,
    idm: IDMConfig,
) -> tuple[np.ndarray, np.ndarray]:
    """Gap (m, ``inf`` without leader) and leader speed along the path for every follower.

    Args:
        positions ``[A, 2]``, velocities ``[A, 2]``, valid ``[A]``, half_lengths ``[A]`` of all tracks;
        exclude: bool ``[N, A]`` tracks a follower does not consider (itself, the ego when ignored).
    Returns:
        ``(gap [N], leader_speed [N])``.
    """
    n, m = followers.paths.shape[:2]
    gap_out = np.full(n, np.inf)
    speed_out = np.zeros(n)
    here, _ = interpolate_polyline(followers.paths, followers.arc, state.s)
    # candidate pairs: valid, not excluded, within the look-ahead radius (keeps the work sparse)
    near = np.sum((positions[None] - here[:, None]) ** 2, -1) <= (idm.lookahead_m + idm.lateral_threshold_m) ** 2
    cand = near & valid[None] & ~exclude & (state.active & ~state.done)[:, None]
    fi, aj = np.nonzero(cand)  # [P]
    spacing = followers.arc[:, -1] / (m - 1)  # resampled paths are uniform
    w = int(min(m - 1, np.ceil(idm.lookahead_m / max(float(spacing.min(initial=1.0)), 1e-3)) + 2))
    k0 = np.clip(np.floor(state.s / spacing).astype(np.int64) - 1, 0, m - 1 - w)  # [N]
    # coarse filter on every 4th window vertex: a pair survives if some coarse vertex is within
    # the lateral threshold plus the coarse spacing
    coarse = followers.paths[fi[:, None], k0[fi, None] + np.arange(0, w + 1, 4)[None]]  # [P, W/4, 2]
    cd2 = np.min(np.sum((positions[aj, None, :] - coarse) ** 2, -1), axis=1)
    keep = cd2 <= (idm.lateral_threshold_m + 4.0 * spacing[fi]) ** 2
    fi, aj = fi[keep], aj[keep]
    if len(fi) == 0:
        return gap_out, speed_out
    idx = k0[fi, None] + np.arange(w + 1)[None]  # [P, W+1]
    win = followers.paths[fi[:, None], idx]  # [P, W+1, 2]
    win_s = followers.arc[fi[:, None], idx]
    a, b = win[:, :-1], win[:, 1:]  # [P, W, 2]
    ab = b - a
    seg2 = np.maximum(np.sum(ab * ab, -1), 1e-12)  # [P, W]
    rel = positions[aj, None, :] - a  # [P, W, 2]
    tt = np.clip(np.sum(rel * ab, -1) / seg2, 0.0, 1.0)
    d2 = np.sum((rel - tt[..., None] * ab) ** 2, -1)
    k = np.argmin(d2, axis=-1)  # [P]
    pr = np.arange(len(fi))
    s_proj = win_s[pr, k] + tt[pr, k] * np.sqrt(seg2[pr, k])
    tangent = ab[pr, k] / np.sqrt(seg2[pr, k])[:, None]
    on_path = (d2[pr, k] <= idm.lateral_threshold_m**2) & (s_proj > state.s[fi]) & (s_proj < win_s[:, -1] - 1e-6)
    gap = np.where(on_path, s_proj - state.s[fi] - followers.half_length[fi] - half_lengths[aj], np.inf)
    # nearest leader per follower: sort pairs by (follower, gap) and take the first of each follower
    order = np.lexsort((gap, fi))
    first = np.concatenate([[True], fi[order][1:] != fi[order][:-1]])
    best = order[first]
    gap_out[fi[best]] = gap[best]
    speed_out[fi[best]] = np.sum(velocities[aj[best]] * tangent[best], -1)
    return gap_out, speed_out


def _ego_conflict_gap(
    followers: Followers,
    state: FollowerState,
    positions: np.ndarray,
    velocities: np.ndarray,
    valid: np.ndarray,
    half_lengths: np.ndarray,
    ego_index: int,
    ignores_ego: np.ndarray,
    idm: IDMConfig,
) -> np.ndarray:
    """Gap ``[N]`` (m) to the stop point of every follower that yields to the ego at its conflict
    point this step (``inf`` for the others; gap acceptance, module docstring)."""
    n = followers.num
    out = np.full(n, np.inf)
    has = np.isfinite(followers.conflict_s) & ~ignores_ego & state.active & ~state.done
    if not has.any() or not valid[ego_index] or followers.ego_route is None:
        return out
    s_e, _ = followers.ego_route.project(positions[ego_index])
    v_e = float(np.linalg.norm(velocities[ego_index]))
    half_e = float(half_lengths[ego_index])
    d_e = followers.ego_conflict_s - float(s_e) - half_e  # ego front to the conflict point
    d_f = followers.conflict_s - state.s - followers.half_length  # follower front to it
    ego_through = d_e < -(2.0 * half_e + idm.conflict_radius_m)
    t_e = np.maximum(d_e, 0.0) / max(v_e, 0.1)
    t_f = np.maximum(d_f, 0.0) / np.maximum(state.v, 0.1)
    stop_gap = d_f - idm.stop_margin_m
    can_stop = state.v * state.v <= 2.0 * idm.commit_decel_mps2 * np.maximum(stop_gap, 0.0)
    ego_coming = (d_e <= idm.yield_range_m) & ~ego_through & (v_e > 0.1)
    yields = has & can_stop & ego_coming & (t_e < t_f + idm.critical_gap_s)
    out[yields] = np.maximum(stop_gap[yields], 0.0)
    return out


def follower_step(
    followers: Followers,
    state: FollowerState,
    step: int,
    positions: np.ndarray,
    velocities: np.ndarray,
    valid: np.ndarray,
    half_lengths: np.ndarray,
    ego_index: int,
    idm: IDMConfig,
    dt_s: float = DT_S,
) -> tuple[FollowerState, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Advance the followers from ``step`` to ``step + 1`` (IDM held over ``dt_s``).

    Args:
        followers: static data; state: their state at ``step``.
        positions ``[A, 2]``, velocities ``[A, 2]``, valid ``[A]``: all tracks at ``step`` (ego row = ego).
        half_lengths: ``[A]`` half box lengths.
    Returns:
        ``(state', xy [N, 2], heading [N], velocity [N, 2], valid [N])`` at ``step + 1``; rows of
        inactive followers are meaningless (the caller uses the log for them).
    """
    n = followers.num
    if n == 0:
        z = np.zeros((0, 2))
        return state, z, np.zeros(0), z, np.zeros(0, dtype=bool)
    phase = (step >= followers.trigger_step).astype(np.int64)  # 0 before, 1 after trigger
    rows = np.arange(n)
    v0 = followers.desired_speed[rows, phase]
    amax = followers.max_accel[rows, phase]
    exclude = np.zeros((n, len(valid)), dtype=bool)
    exclude[rows, followers.track_index] = True
    exclude[:, ego_index] |= followers.ignore_ego[rows, phase]
    exclude |= followers.ignore_all[rows, phase][:, None]
    gap, v_lead = _leaders(followers, state, positions, velocities, valid, half_lengths, exclude, idm)
    stop_gap = _ego_conflict_gap(followers, state, positions, velocities, valid, half_lengths, ego_index,
                                 followers.ignore_ego[rows, phase], idm)
    v_lead = np.where(stop_gap < gap, 0.0, v_lead)
    gap = np.minimum(gap, stop_gap)
    v = state.v
    dv = v - v_lead
    s_star = idm.min_gap_m + np.maximum(0.0, v * followers.time_headway + v * dv / (2 * np.sqrt(amax * followers.comfort_decel)))
    interact = np.where(np.isfinite(gap), (s_star / np.maximum(gap, 0.1)) ** 2, 0.0)
    acc = amax * (1.0 - (v / v0) ** idm.exponent - interact)
    acc = np.clip(acc, -idm.max_decel_mps2, amax)
    # pure scripted acceleration: amax until the target speed, reached exactly
    pure = followers.ignore_all[rows, phase]
    acc = np.where(pure, np.clip((v0 - v) / dt_s, -amax, amax), acc)
    v_new = v + acc * dt_s
    stop = v_new < 0
    ds = np.where(stop, v * v / (2 * np.maximum(-acc, 1e-9)), (v + np.maximum(v_new, 0.0)) * 0.5 * dt_s)
    v_new = np.maximum(v_new, 0.0)
    act = state.active
    s_new = np.where(act, state.s + ds, state.s)
    v_new = np.where(act, v_new, state.v)
    newly = (followers.activation_step == step + 1) & ~act
    s_new = np.where(newly, followers.init_s, s_new)
    v_new = np.where(newly, followers.init_v, v_new)
    active = act | newly
    done = state.done | (active & (s_new >= followers.arc[:, -1] - 1e-6))
    xy, heading = interpolate_polyline(followers.paths, followers.arc, s_new)
    vel = v_new[:, None] * np.stack([np.cos(heading), np.sin(heading)], axis=-1)
    return FollowerState(s=s_new, v=v_new, active=active, done=done), xy, heading, vel, active & ~done
