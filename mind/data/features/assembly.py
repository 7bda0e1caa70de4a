"""The last stage of every scene-tensor builder, and the state-level builder.

:func:`assemble` turns stacked, padded map-frame arrays into :class:`~mind.data.batch.SceneInputs`
(frame transforms and the RPE, vectorised over the batch, agents and map tokens);
:func:`build_from_states` feeds it the states of ``M`` pseudo-observations of one scene as given
(the tree builders' entry); :func:`mind.data.features.scenario_inputs.build_scene_inputs` feeds it
whole scenarios after selecting agents.

An agent's pose is its position/heading at the current (last history) step; its history
``[H, AGENT_FEAT_DIM]`` holds, per step, (x, y, cos dyaw, sin dyaw, vx, vy, valid) in that frame
(zeros where not observed). Velocities come from the tracks, or from finite differences of the
positions when ``velocity_from_positions`` is set (backward difference, forward at the first
observed step of a run, zero for isolated observations).
"""

from __future__ import annotations

import numpy as np
import torch

from mind.core.geometry import to_frame
from mind.data.batch import ROUTE_FEAT_DIM, SceneInputs
from mind.data.features.config import PAD_AGENT_TYPE, FeatureConfig, kind_index
from mind.data.features.map_tokens import MapTokens, select_map_tokens
from mind.data.features.route_command import route_points_from_polyline
from mind.data.features.rpe import relative_pose_encoding
from mind.types import ScenarioKind, wrap_angle


def rotate_into(vec: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """Vectors ``[..., K, 2]`` rotated by ``-yaw [...]``."""
    c = np.cos(yaw)[..., None]
    s = np.sin(yaw)[..., None]
    return np.stack([c * vec[..., 0] + s * vec[..., 1], -s * vec[..., 0] + c * vec[..., 1]], axis=-1)


def finite_difference_velocity(pos: np.ndarray, valid: np.ndarray, dt_s: float) -> np.ndarray:
    """Velocities ``[..., H, 2]`` from positions: backward difference, else forward, else 0."""
    step = np.diff(pos, axis=-2) / dt_s  # [..., H-1, 2]
    both = valid[..., 1:] & valid[..., :-1]  # [..., H-1]
    zero = np.zeros_like(pos[..., :1, :])
    fals = np.zeros_like(valid[..., :1])
    back = np.concatenate([zero, step], axis=-2)
    back_ok = np.concatenate([fals, both], axis=-1)
    fwd = np.concatenate([step, zero], axis=-2)
    fwd_ok = np.concatenate([both, fals], axis=-1)
    return np.where(back_ok[..., None], back, np.where(fwd_ok[..., None], fwd, 0.0))


def window(x: np.ndarray, length: int, axis: int, fill) -> np.ndarray:
    """The last ``length`` entries of ``x`` along ``axis`` (left-padded with ``fill``)."""
    n = x.shape[axis]
    if n >= length:
        return np.take(x, np.arange(n - length, n), axis=axis)
    pad_shape = list(x.shape)
    pad_shape[axis] = length - n
    return np.concatenate([np.full(pad_shape, fill, dtype=x.dtype), x], axis=axis)


def assemble(
    pos: np.ndarray,
    head: np.ndarray,
    vel: np.ndarray,
    valid: np.ndarray,
    agent_type: np.ndarray,
    track_index: np.ndarray,
    scored: np.ndarray,
    fut_pos: np.ndarray,
    fut_valid: np.ndarray,
    lane_points: np.ndarray,
    lane_attr: np.ndarray,
    lane_pose_map: np.ndarray,
    lane_mask: np.ndarray,
    route_points: np.ndarray,
    route_mask: np.ndarray,
    kind: np.ndarray,
) -> SceneInputs:
    """Frame transforms and RPE for stacked, padded arrays (map frame in, :class:`SceneInputs` out).

    Shapes: ``pos [B, A, H, 2]``, ``head/valid [B, A, H]``, ``vel [B, A, H, 2]``, ``agent_type /
    track_index / scored [B, A]``, ``fut_pos [B, A, F, 2]``, ``fut_valid [B, A, F]``, ``lane_points
    [B, L, P, 4]`` (token frame), ``lane_attr [B, L, D]``, ``lane_pose_map [B, L, 3]``, ``lane_mask
    [B, L]``, ``route_points [B, R, 2]`` (ego frame), ``route_mask [B]``, ``kind [B]``. Agent 0 must be
    valid at the last history step in every scene. The result is checked with
    :meth:`SceneInputs.validate` (shapes and dtypes only).
    """
    agent_mask = valid[..., -1]
    cur_pose = np.concatenate([pos[:, :, -1], head[:, :, -1:]], axis=-1)  # [B, A, 3]
    origin = cur_pose[:, 0]  # [B, 3]
    valid = valid & agent_mask[..., None]
    dyaw = head - cur_pose[..., 2:3]
    # written channel by channel into the float32 result (float64 math, one rounding as before)
    hist = np.empty(valid.shape + (7,), dtype=np.float32)
    hist[..., 0:2] = to_frame(pos, cur_pose[..., None, :])  # [B, A, H, 2]
    hist[..., 2] = np.cos(dyaw)
    hist[..., 3] = np.sin(dyaw)
    hist[..., 4:6] = rotate_into(vel, cur_pose[..., 2])
    hist[..., 6] = valid
    hist[~valid] = 0.0  # unobserved values are undefined (maybe NaN)
    fut_valid = fut_valid & agent_mask[..., None]
    if fut_valid.any():
        fut = np.where(fut_valid[..., None], to_frame(fut_pos, cur_pose[..., None, :]), 0.0)
    else:  # pseudo-observations and closed-loop scenes have no future
        fut = np.zeros(fut_valid.shape + (2,))

    def scene_pose(pose_map: np.ndarray, mask: np.ndarray) -> np.ndarray:
        xy = to_frame(pose_map[..., :2], origin[..., None, :])
        yaw = wrap_angle(pose_map[..., 2] - origin[:, None, 2])
        return np.where(mask[..., None], np.concatenate([xy, yaw[..., None]], axis=-1), 0.0)

    agent_pose = scene_pose(cur_pose, agent_mask)
    lane_pose = scene_pose(lane_pose_map, lane_mask)
    rpe = relative_pose_encoding(
        np.concatenate([agent_pose, lane_pose], axis=1), np.concatenate([agent_mask, lane_mask], axis=1)
    )

    f32 = torch.float32
    return SceneInputs(
        agent_hist=torch.from_numpy(hist),
        agent_type=torch.as_tensor(np.where(agent_mask, agent_type, PAD_AGENT_TYPE), dtype=torch.int64),
        agent_pose=torch.as_tensor(agent_pose, dtype=f32),
        agent_mask=torch.as_tensor(agent_mask),
        agent_track_index=torch.as_tensor(np.where(agent_mask, track_index, -1), dtype=torch.int64),
        lane_points=torch.as_tensor(lane_points * lane_mask[..., None, None], dtype=f32),
        lane_attr=torch.as_tensor(lane_attr * lane_mask[..., None], dtype=f32),
        lane_pose=torch.as_tensor(lane_pose, dtype=f32),
        lane_mask=torch.as_tensor(lane_mask),
        rpe=torch.from_numpy(rpe),
        route_points=torch.as_tensor(route_points * route_mask[:, None, None], dtype=f32),
        route_mask=torch.as_tensor(route_mask),
        fut_pos=torch.as_tensor(fut, dtype=f32),
        fut_valid=torch.as_tensor(fut_valid),
        scored_mask=torch.as_tensor(scored & agent_mask),
        origin=torch.as_tensor(origin, dtype=torch.float64),
        kind=torch.as_tensor(kind, dtype=torch.int64),
    ).validate()


def build_from_states(
    tokens: MapTokens,
    positions: np.ndarray,
    headings: np.ndarray,
    valid: np.ndarray,
    agent_types: np.ndarray,
    cfg: FeatureConfig,
    *,
    velocities: np.ndarray | None = None,
    track_index: np.ndarray | None = None,
    scored: np.ndarray | None = None,
    future_positions: np.ndarray | None = None,
    future_valid: np.ndarray | None = None,
    route: np.ndarray | None = None,
    kind: ScenarioKind | str | int = ScenarioKind.STREET,
) -> SceneInputs:
    """Scene tensors for ``M`` pseudo-observations of one scene, vectorised over ``M`` as well.

    The agents are taken as given (no selection, no reordering): slot ``a`` of the output is
    slot ``a`` of the input, agent 0 is the ego, and a slot is real (``agent_mask``) where the
    agent is valid at the last history step. This is the entry used by tree builders, which
    shift a root scene's history by ``t_b`` steps and append predicted means (``M`` = branches
    x modes), and it is what :func:`build_scene_inputs` runs after selecting agents.

    Args:
        tokens: :func:`build_map_tokens` of the shared map (reuse it across calls).
        positions: float ``[M, A, H', 2]`` map frame; the last step is "now". ``H' >= H`` keeps the
            last ``cfg.history_steps``; shorter histories are left-padded as unobserved.
        headings: float ``[M, A, H']`` radians.
        valid: bool ``[M, A, H']``.
        agent_types: int ``[A]`` (or ``[M, A]``) :class:`ObjectType` values.
        cfg: feature settings.
        velocities: float ``[M, A, H', 2]`` m/s, map frame; ``None`` (or
            ``cfg.velocity_from_positions``) derives them from the positions.
        track_index: int ``[A]`` (or ``[M, A]``) index into the source tracks; default ``arange(A)``.
        scored: bool ``[A]`` (or ``[M, A]``); default all False.
        future_positions: float ``[M, A, F', 2]`` ground truth after "now" (map frame); ``None``
            gives zeros with ``fut_valid`` False. Longer futures are cut, shorter padded.
        future_valid: bool ``[M, A, F']`` (required with ``future_positions``).
        route: float ``[Q, 2]`` route polyline in the map frame shared by all ``M`` (e.g. the
            planner's route), or ``None`` for no route command.
        kind: scenario kind (enum, name or index).
    Returns:
        :class:`SceneInputs` with batch ``M``, ``A`` agents and the most map tokens kept over ``M``.
    Raises:
        ValueError: inconsistent shapes, or the ego (agent 0) unobserved at the last step.
    """
    positions = np.asarray(positions, dtype=np.float64)
    headings = np.asarray(headings, dtype=np.float64)
    valid = np.asarray(valid, dtype=bool)
    if positions.ndim != 4 or positions.shape[-1] != 2:
        raise ValueError(f"build_from_states: positions must be [M, A, H, 2], got {positions.shape}")
    m, a, h_in = positions.shape[:3]
    if headings.shape != (m, a, h_in) or valid.shape != (m, a, h_in):
        raise ValueError(
            f"build_from_states: headings {headings.shape} and valid {valid.shape} must be {(m, a, h_in)}"
        )
    if a == 0 or not valid[:, 0, -1].all():
        bad = np.flatnonzero(~valid[:, 0, -1]) if a else np.arange(m)
        raise ValueError(f"build_from_states: ego (agent 0) not observed at the last step in rows {bad[:8].tolist()}")

    agent_types = _per_agent(agent_types, np.zeros(a), "agent_types", np.int64, m)
    track_index = _per_agent(track_index, np.arange(a), "track_index", np.int64, m)
    scored = _per_agent(scored, np.zeros(a, dtype=bool), "scored", bool, m)

    h = cfg.history_steps
    pos = window(positions, h, 2, 0.0)
    head = window(headings, h, 2, 0.0)
    val = window(valid, h, 2, False)
    if velocities is None or cfg.velocity_from_positions:
        vel = finite_difference_velocity(pos, val, cfg.dt_s)
    else:
        velocities = np.asarray(velocities, dtype=np.float64)
        if velocities.shape != positions.shape:
            raise ValueError(f"build_from_states: velocities {velocities.shape} must match positions {positions.shape}")
        vel = window(velocities, h, 2, 0.0)

    fut, fut_val = _future_window(future_positions, future_valid, m, a, cfg.future_steps)

    ego_pose = np.concatenate([pos[:, 0, -1], head[:, 0, -1:]], axis=-1)  # [M, 3]
    idx, lmask = select_map_tokens(tokens, ego_pose[:, :2], cfg)
    if route is not None:
        route_pts, route_ok = route_points_from_polyline(route, ego_pose, cfg)
    else:
        route_pts, route_ok = np.zeros((m, cfg.route_points, ROUTE_FEAT_DIM)), np.zeros(m, dtype=bool)
    return assemble(
        pos, head, vel, val,
        agent_types, track_index, scored,
        fut, fut_val,
        tokens.points[idx], tokens.attr[idx], tokens.pose[idx], lmask,
        route_pts, route_ok,
        np.full(m, kind_index(kind)),
    )  # fmt: skip


def _per_agent(x: np.ndarray | None, default: np.ndarray, name: str, dtype, m: int) -> np.ndarray:
    """``x`` (or ``default``) given per agent ``[A]`` or per row and agent ``[M, A]``, as ``[M, A]``."""
    a = len(default)
    arr = default if x is None else np.asarray(x, dtype=dtype)
    if arr.shape == (a,):
        arr = np.broadcast_to(arr, (m, a))
    if arr.shape != (m, a):
        raise ValueError(f"build_from_states: {name} must be [A] or [M, A] = {(m, a)}, got {arr.shape}")
    return arr


def _future_window(
    future_positions: np.ndarray | None, future_valid: np.ndarray | None, m: int, a: int, f: int
) -> tuple[np.ndarray, np.ndarray]:
    """Ground-truth future ``[M, A, F', 2]`` cut or zero-padded to ``F`` steps, with its mask ``[M, A, F]``
    (zeros and False without a future)."""
    if future_positions is None:
        return np.zeros((m, a, f, 2)), np.zeros((m, a, f), dtype=bool)
    fut_in = np.asarray(future_positions, dtype=np.float64)
    fv_in = np.asarray(future_valid, dtype=bool) if future_valid is not None else None
    if fut_in.ndim != 4 or fut_in.shape[:2] != (m, a) or fv_in is None or fv_in.shape != fut_in.shape[:3]:
        raise ValueError(
            f"build_from_states: future_positions must be [M, A, F, 2] with future_valid [M, A, F]; got "
            f"{fut_in.shape} and {None if fv_in is None else fv_in.shape}"
        )
    n = min(f, fut_in.shape[2])
    fut = np.zeros((m, a, f, 2))
    fut_val = np.zeros((m, a, f), dtype=bool)
    fut[:, :, :n] = fut_in[:, :, :n]
    fut_val[:, :, :n] = fv_in[:, :, :n]
    return fut, fut_val
