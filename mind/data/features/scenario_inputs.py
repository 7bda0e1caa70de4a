"""Scene tensors of whole scenarios: agent selection, history/future windows, padding to the batch.

Agents: the ego is always index 0; the others are the tracks observed at the current step,
within ``agent_radius_m`` of the ego, ordered by distance to the ego (ties by track index) and
capped at ``max_agents``. Scored tracks (FOCAL/SCORED categories) observed at the current step are
always kept, regardless of radius and cap (the cap then drops the farthest unscored agents).
``scored_mask`` is exactly the FOCAL/SCORED categories. The ego ("AV") is an UNSCORED track in
AV2 and so is not scored unless its category says otherwise.

The route command of a scene is derived from the ego's ground-truth future
(:func:`~mind.data.features.route_command.scenario_route_polyline`) unless an override is given.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Final

import numpy as np

from mind.data.batch import LANE_ATTR_DIM, LANE_POINT_FEAT_DIM, ROUTE_FEAT_DIM, SceneInputs
from mind.data.features.assembly import assemble, finite_difference_velocity
from mind.data.features.config import KIND_INDEX, ORDER_DECIMALS, PAD_AGENT_TYPE, FeatureConfig
from mind.data.features.map_tokens import MapTokens, build_map_tokens, select_map_tokens
from mind.data.features.route_command import route_points_from_polyline, scenario_route_polyline
from mind.data.scenario import Scenario, ScenarioError
from mind.types import ScenarioKind, TrackCategory

_SCORED_CATEGORIES: Final[tuple[int, ...]] = (int(TrackCategory.SCORED_TRACK), int(TrackCategory.FOCAL_TRACK))


@dataclass(frozen=True)
class _SceneArrays:
    """Selected, windowed arrays of one scene before padding (``A`` agents, ``L`` tokens)."""

    pos: np.ndarray  # [A, H, 2]
    head: np.ndarray  # [A, H]
    vel: np.ndarray  # [A, H, 2]
    valid: np.ndarray  # [A, H]
    agent_type: np.ndarray  # [A]
    track_index: np.ndarray  # [A]
    scored: np.ndarray  # [A]
    fut_pos: np.ndarray  # [A, F, 2]
    fut_valid: np.ndarray  # [A, F]
    lane_points: np.ndarray  # [L, P, 4]
    lane_attr: np.ndarray  # [L, D]
    lane_pose: np.ndarray  # [L, 3]
    route_points: np.ndarray  # [R, 2]
    route_ok: bool
    kind: int


def _is_scored(categories: np.ndarray) -> np.ndarray:
    c = np.asarray(categories)
    return (c == _SCORED_CATEGORIES[0]) | (c == _SCORED_CATEGORIES[1])


def select_agents(scenario: Scenario, cfg: FeatureConfig) -> np.ndarray:
    """Track indices of the scene's agents: ego first, then by distance (see module docstring).

    Returns int64 ``[A]`` with ``A <= max_agents``.
    Raises:
        ScenarioError: the ego is not observed at the current step.
    """
    t = scenario.tracks
    cur = scenario.current_step
    ego = scenario.ego_index
    if not t.valid[ego, cur]:
        raise ScenarioError(f"{scenario.scenario_id}: ego track not observed at the current step {cur}")
    obs = t.valid[:, cur]
    dist = np.linalg.norm(t.positions[:, cur] - t.positions[ego, cur], axis=-1)
    key = np.round(np.where(obs, dist, np.inf), ORDER_DECIMALS)
    scored = _is_scored(t.categories)
    cand = obs & ((dist <= cfg.agent_radius_m) | scored)
    cand[ego] = False
    idx = np.flatnonzero(cand)
    if len(idx) > cfg.max_agents - 1:  # keep scored agents first, then the nearest others
        pri = np.lexsort((idx, key[idx], ~scored[idx]))
        idx = np.sort(idx[pri[: cfg.max_agents - 1]])
    idx = idx[np.lexsort((idx, key[idx]))]
    return np.r_[ego, idx].astype(np.int64)


def _scene_arrays(
    scenario: Scenario, cfg: FeatureConfig, tokens: MapTokens, route: np.ndarray | None
) -> _SceneArrays:
    t = scenario.tracks
    cur = scenario.current_step
    sel = select_agents(scenario, cfg)
    h, f = cfg.history_steps, cfg.future_steps
    steps = np.arange(cur - h + 1, cur + 1)
    inside = steps >= 0
    steps_c = np.maximum(steps, 0)
    valid = t.valid[sel][:, steps_c] & inside[None]
    pos = t.positions[sel][:, steps_c]
    head = t.headings[sel][:, steps_c]
    if cfg.velocity_from_positions:
        vel = finite_difference_velocity(pos, valid, cfg.dt_s)
    else:
        vel = t.velocities[sel][:, steps_c]
    fsteps = np.arange(cur + 1, cur + f + 1)
    finside = fsteps < t.num_steps
    fsteps_c = np.minimum(fsteps, t.num_steps - 1)
    fut_valid = t.valid[sel][:, fsteps_c] & finside[None]
    fut_pos = t.positions[sel][:, fsteps_c]
    ego_pose = np.array([[*t.positions[scenario.ego_index, cur], t.headings[scenario.ego_index, cur]]])
    idx, lmask = select_map_tokens(tokens, ego_pose[:, :2], cfg)
    idx = idx[0][lmask[0]]
    if route is None:
        route = scenario_route_polyline(scenario, tokens, cfg)
    if route is None:
        route_pts, route_ok = np.zeros((cfg.route_points, ROUTE_FEAT_DIM)), False
    else:
        pts, ok = route_points_from_polyline(route, ego_pose, cfg)
        route_pts, route_ok = pts[0], bool(ok[0])
    return _SceneArrays(
        pos=pos, head=head, vel=vel, valid=valid,
        agent_type=np.asarray(t.object_types, dtype=np.int64)[sel],
        track_index=sel,
        scored=_is_scored(t.categories[sel]),
        fut_pos=fut_pos, fut_valid=fut_valid,
        lane_points=tokens.points[idx], lane_attr=tokens.attr[idx], lane_pose=tokens.pose[idx],
        route_points=route_pts, route_ok=route_ok,
        kind=KIND_INDEX[ScenarioKind.parse(scenario.kind)],
    )  # fmt: skip


def _pad_stack(arrays: Sequence[np.ndarray], length: int, fill) -> np.ndarray:
    """Stack ``[n_i, ...]`` arrays into ``[B, length, ...]`` padded with ``fill``."""
    first = arrays[0]
    out = np.full((len(arrays), length, *first.shape[1:]), fill, dtype=first.dtype)
    for i, arr in enumerate(arrays):  # loop over scenes of the batch only
        out[i, : len(arr)] = arr
    return out


def build_scene_inputs(
    scenarios: Sequence[Scenario],
    cfg: FeatureConfig,
    route_override: Sequence[np.ndarray | None] | None = None,
    map_tokens: Sequence[MapTokens] | None = None,
) -> SceneInputs:
    """Scene tensors of a batch of scenarios (padded to the batch's most agents / map tokens).

    Args:
        scenarios: ``B`` scenarios; each uses its own ``current_step``.
        cfg: feature settings.
        route_override: per scenario, a route polyline ``[Q, 2]`` in the map frame (e.g. a
            turn-left / straight / turn-right candidate, or the planner's route) that replaces
            the route derived from the ground-truth future, or ``None`` to derive it.
        map_tokens: per scenario, precomputed :func:`build_map_tokens` (else computed here).
    Returns:
        :class:`SceneInputs` with batch ``B``.
    Raises:
        ScenarioError: a scenario's ego is unobserved at the current step.
        ValueError: ``route_override`` / ``map_tokens`` length differs from ``scenarios``.
    """
    b = len(scenarios)
    if b == 0:
        raise ValueError("build_scene_inputs: no scenarios given")
    routes = list(route_override) if route_override is not None else [None] * b
    toks = list(map_tokens) if map_tokens is not None else [build_map_tokens(s.map, cfg) for s in scenarios]
    if len(routes) != b or len(toks) != b:
        raise ValueError(
            f"build_scene_inputs: {b} scenarios but {len(routes)} route overrides and {len(toks)} map tokens"
        )
    per = [_scene_arrays(s, cfg, tk, r) for s, tk, r in zip(scenarios, toks, routes)]
    a = max(len(p.track_index) for p in per)
    lanes = max(len(p.lane_pose) for p in per)
    if lanes == 0:
        lane_points = np.zeros((b, 0, cfg.lane_points, LANE_POINT_FEAT_DIM))
        lane_attr = np.zeros((b, 0, LANE_ATTR_DIM))
        lane_pose = np.zeros((b, 0, 3))
    else:
        lane_points = _pad_stack([p.lane_points for p in per], lanes, 0.0)
        lane_attr = _pad_stack([p.lane_attr for p in per], lanes, 0.0)
        lane_pose = _pad_stack([p.lane_pose for p in per], lanes, 0.0)
    lane_mask = np.arange(lanes)[None] < np.array([len(p.lane_pose) for p in per])[:, None]
    return assemble(
        _pad_stack([p.pos for p in per], a, 0.0),
        _pad_stack([p.head for p in per], a, 0.0),
        _pad_stack([p.vel for p in per], a, 0.0),
        _pad_stack([p.valid for p in per], a, False),
        _pad_stack([p.agent_type for p in per], a, PAD_AGENT_TYPE),
        _pad_stack([p.track_index for p in per], a, -1),
        _pad_stack([p.scored for p in per], a, False),
        _pad_stack([p.fut_pos for p in per], a, 0.0),
        _pad_stack([p.fut_valid for p in per], a, False),
        lane_points, lane_attr, lane_pose, lane_mask,
        np.stack([p.route_points for p in per]),
        np.array([p.route_ok for p in per]),
        np.array([p.kind for p in per]),
    )  # fmt: skip
