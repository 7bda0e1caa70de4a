"""Scene-level multi-agent predictor (paper §VI-A, DESIGN §4).

``SceneInputs -> JointPrediction``:

1. Encoders: agent histories (1-D conv + feature pyramid, :class:`AgentHistoryEncoder`) plus
   an object-type embedding; lanes (PointNet over points, + lane attributes); RPE -> edge
   features by an MLP. All inputs are in token-local frames, so the network is invariant to
   a rigid motion of the scene by construction.
2. Fusion: SIMPL's symmetric fusion transformer over the ``A + L`` tokens, masked by
   ``agent_mask`` / ``lane_mask``; with ``num_neighbors > 0`` each token attends to its
   nearest real tokens only (RPE distance), the CPU budget option (``conf/model/cpu.yaml``).
3. Decoder: ``K`` learned scene-level mode queries. Fused agent features replicated ``K``
   times and queries replicated ``A`` times give ``[B, K, A, D]``, aggregated by an MLP on
   their concatenation. The ego route command (``route_points``, gated by ``route_mask``,
   the config's ``use_route`` and the ``use_route`` argument) is encoded by a small PointNet
   and added to the ego's (agent 0) decoder features only — it never enters the fusion.
   Residual MLP blocks then decode every (mode, agent).

Trajectory parameterisation (``trajectory``, DESIGN §4 leaves the choice open):

- ``"kinematic"`` (the default): every agent and mode follows a unicycle driven by two smooth,
  bounded controls, longitudinal acceleration ``a_t`` and path curvature ``kappa_t``. The head
  outputs ``control_degree + 1`` Bernstein control points per channel; the per-step profiles are
  the Bernstein blend at the step midpoints (smooth in time), then ``a_t = a_max tanh(.)`` and
  ``kappa_t = kappa_max tanh(.)``, where ``kappa_max`` is the agent type's tightest turn or
  ``max_lat_accel / s^2`` at speed ``s``, whichever is tighter. From the agent's current speed
  ``|v_now|`` and direction of travel (its velocity's, or its heading below
  :data:`~mind.types.STATIONARY_MPS`), the speed at the middle of step ``t`` is
  ``s_t = max(0, |v_now| + dt (sum_{j<t} a_j + a_t / 2))``, the heading turns by
  ``kappa_t`` times the arc between consecutive midpoints, and the mean moves ``s_t dt`` along it.
  Every step then keeps the per-step plausibility limits of
  :func:`mind.metrics.prediction.plausible_steps` with margin: the change of speed per step is at
  most ``a_max dt`` and the turn per metre at most ``kappa_max`` of the agent's type (checked
  against the config in :class:`NetworkConfig`). The total turn is not bounded, so a path can
  still loop (the metric's third check); zero controls are constant-velocity motion, so an
  untrained network already extrapolates. The positional Gaussian is the same propagation as
  below, with each step's action covariance (along-track ``sigma_x``, cross-track ``sigma_y``, at
  most ``max_step_sigma_m``, correlation ``rho``, Bernstein-blended too) rotated into the step's
  heading. The decoder runs in float32 under autocast.
- ``"actions"`` (the paper's "single-integrator action Gaussians", the decoder of checkpoints
  written before ``trajectory`` existed): for every agent, mode and step ``t`` the head outputs an
  action Gaussian over the displacement ``u_t ~ N(mu_t, S_t)``; positions follow
  ``x_t = x_{t-1} + u_t`` from the agent's current position (the local-frame origin). With
  ``cv_prior`` the action mean is a residual on constant-velocity motion,
  ``mu_t = v_now dt + head_t`` (``v_now`` = the last history step's local-frame velocity, zero if
  unobserved).

In both, ``S_t`` is built from ``sigma_x = softplus(.)``, ``sigma_y = softplus(.)``,
``rho = rho_max * tanh(.)``, and

    mean_t = sum_{s<=t} mu_s,      cov_t = sigma_min^2 I + sum_{s<=t} S_s.

Each ``S_s`` is positive semi-definite (``|rho| < 1``) and ``sigma_min > 0``, so ``cov_t`` is
SPD by construction and grows monotonically with time (what the AIME branching rule reads).

Scene scores: masked mean and max of the decoder features over valid agents -> MLP ->
``[B, K]`` logits.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import torch
import torch.nn.functional as F
from torch import nn

from mind.data.batch import (
    AGENT_FEAT_DIM,
    LANE_ATTR_DIM,
    LANE_POINT_FEAT_DIM,
    ROUTE_FEAT_DIM,
    RPE_DIM,
    SceneInputs,
)
from mind.model.layers import (
    MLP,
    AgentHistoryEncoder,
    FusionTransformer,
    PolylineEncoder,
    ResidualMLP,
    gather_pairs,
    nearest_neighbors,
)
from mind.model.outputs import JointPrediction
from mind.types import (
    DT_S,
    MAX_LON_ACCEL_MPS2,
    NUM_FUTURE_STEPS,
    STATIONARY_MPS,
    ObjectType,
    curvature_limits,
)
from mind.utils.chunks import batch_chunks
from mind.utils.rows import unique_rows
from mind.utils.validate import check_numeric_fields

ACTION_PARAMS = 5  # mu_x, mu_y, raw_sigma_x, raw_sigma_y, raw_rho  (kinematic: raw_a, raw_kappa, ...)
TRAJECTORIES = ("kinematic", "actions")
DECODE_CHUNK_VALUES = 1 << 16  # per-step values per chunk of the inference decode (ScenePredictor._decode_kinematic)


@dataclass(frozen=True)
class NetworkConfig:
    """Sizes of :class:`ScenePredictor`.

    Attributes:
        d_model: token size ``D``.
        d_edge: RPE edge feature size ``E``.
        num_heads: fusion attention heads.
        num_fusion_layers: SFT layers.
        d_ffn: fusion feed-forward width.
        dropout: dropout in fusion and decoder.
        num_neighbors: fusion keys per token (nearest real tokens by RPE distance); 0 = all (the
            paper's full attention, ``model=paper``); 32 keeps the CPU model fast.
        num_modes: scene modes ``K``.
        num_future_steps: predicted steps ``F`` (60 at 10 Hz).
        agent_channels: channels of the history-encoder pyramid scales.
        agent_blocks_per_scale: conv residual blocks per scale.
        history_steps: most recent history steps the agent encoder reads; 0 = all the inputs have.
            The encoder's cost grows linearly with it (``model=planner`` reads the last 2 s).
        lane_hidden: PointNet width of the lane and route encoders.
        num_decoder_blocks: residual MLP blocks after mode/agent aggregation.
        use_route: whether the route command is injected at all.
        sigma_min_m: floor standard deviation of every positional Gaussian (m).
        rho_max: bound on the per-step action correlation.
        pos_scale_m: positions (histories, lanes, route) are divided by this (m).
        vel_scale_mps: history velocities are divided by this (m/s).
        rpe_dist_scale_m: RPE distance is divided by this (m).
        cv_prior: ``"actions"`` only: action means are residuals on constant-velocity motion.
        dt_s: step length of the predicted trajectory (s).
        trajectory: ``"kinematic"`` (bounded acceleration and curvature, smooth controls) or
            ``"actions"`` (free per-step displacements); see the module docstring.
        control_degree: ``"kinematic"``: degree of the Bernstein control profiles over the horizon.
        max_accel_mps2: ``"kinematic"``: bound on the longitudinal acceleration (m/s^2); below the
            plausibility limit :data:`~mind.types.MAX_LON_ACCEL_MPS2` (8).
        max_lat_accel_mps2: ``"kinematic"``: bound on the lateral acceleration ``kappa s^2`` (m/s^2):
            at speed the curvature bound is ``max_lat_accel / s^2`` where that is tighter.
        curvature_fraction: ``"kinematic"``: the curvature bound as a fraction of the type's
            plausibility limit (:data:`~mind.types.MAX_CURVATURE_PER_M`).
        free_curvature_per_m: ``"kinematic"``: curvature bound of the types without a limit
            (pedestrians, static and unknown objects; 1/m).
        max_step_sigma_m: ``"kinematic"``: bound on the per-step action standard deviations (m),
            which keeps the rotated covariances well inside float32 (their floor survives).
    """

    d_model: int = 64
    d_edge: int = 32
    num_heads: int = 4
    num_fusion_layers: int = 2
    d_ffn: int = 128
    dropout: float = 0.0
    num_neighbors: int = 32
    num_modes: int = 6
    num_future_steps: int = NUM_FUTURE_STEPS
    agent_channels: tuple[int, ...] = (32, 64)
    agent_blocks_per_scale: int = 1
    history_steps: int = 0
    lane_hidden: int = 64
    num_decoder_blocks: int = 2
    use_route: bool = True
    sigma_min_m: float = 0.05
    rho_max: float = 0.95
    pos_scale_m: float = 20.0
    vel_scale_mps: float = 10.0
    rpe_dist_scale_m: float = 50.0
    cv_prior: bool = True
    dt_s: float = DT_S
    trajectory: str = "kinematic"
    control_degree: int = 7
    max_accel_mps2: float = 7.5
    max_lat_accel_mps2: float = 8.0
    curvature_fraction: float = 0.95
    free_curvature_per_m: float = 2.0
    max_step_sigma_m: float = 3.0

    def __post_init__(self) -> None:
        check_numeric_fields(self, "model.net.config")  # types before the range checks below
        object.__setattr__(self, "agent_channels", tuple(int(c) for c in self.agent_channels))
        positive_ints = ("d_model", "d_edge", "num_heads", "num_fusion_layers", "d_ffn", "num_modes",
                         "num_future_steps", "agent_blocks_per_scale", "lane_hidden")
        for name in positive_ints:
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ValueError(f"model config key {name!r} must be a positive integer, got {value!r}")
        for name in ("num_neighbors", "history_steps"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 0:
                raise ValueError(f"model config key {name!r} must be an integer >= 0, got {value!r}")
        if self.num_decoder_blocks < 0:
            raise ValueError(f"model config key 'num_decoder_blocks' must be >= 0, got {self.num_decoder_blocks}")
        if self.d_model % self.num_heads != 0:
            raise ValueError(
                f"model config key 'd_model' ({self.d_model}) must be divisible by 'num_heads' ({self.num_heads})"
            )
        if not self.agent_channels or min(self.agent_channels) < 1:
            raise ValueError(f"model config key 'agent_channels' must be positive ints, got {self.agent_channels}")
        if not 0.0 <= self.dropout < 1.0:
            raise ValueError(f"model config key 'dropout' must be in [0, 1), got {self.dropout}")
        if not 0.0 < self.rho_max < 1.0:
            raise ValueError(f"model config key 'rho_max' must be in (0, 1), got {self.rho_max}")
        for name in ("sigma_min_m", "pos_scale_m", "vel_scale_mps", "rpe_dist_scale_m", "dt_s", "max_accel_mps2",
                     "max_lat_accel_mps2", "free_curvature_per_m", "max_step_sigma_m"):
            if not getattr(self, name) > 0:
                raise ValueError(f"model config key {name!r} must be > 0, got {getattr(self, name)}")
        if self.trajectory not in TRAJECTORIES:
            raise ValueError(f"model config key 'trajectory' must be one of {TRAJECTORIES}, got {self.trajectory!r}")
        if not isinstance(self.control_degree, int) or isinstance(self.control_degree, bool) or not (
            1 <= self.control_degree < self.num_future_steps
        ):
            raise ValueError(f"model config key 'control_degree' must be an integer in [1, num_future_steps), "
                             f"got {self.control_degree!r}")
        if not 0.0 < self.curvature_fraction <= 1.0:
            raise ValueError(f"model config key 'curvature_fraction' must be in (0, 1], got {self.curvature_fraction}")
        if self.trajectory == "kinematic":
            # the metric differences positions: a step that turns by h reads (1 / cos(h / 2)) times the
            # speed change as longitudinal acceleration; the largest turn per step is dt sqrt(kappa a_lat)
            kappa = float(curvature_limits(self.free_curvature_per_m, self.curvature_fraction).max())
            turn = self.dt_s * math.sqrt(kappa * self.max_lat_accel_mps2)
            worst = self.max_accel_mps2 / math.cos(min(0.5 * turn, 1.5))
            if worst > MAX_LON_ACCEL_MPS2:
                raise ValueError(
                    f"model config keys 'max_accel_mps2' ({self.max_accel_mps2}), 'max_lat_accel_mps2' "
                    f"({self.max_lat_accel_mps2}) and the curvature bounds allow {worst:.2f} m/s^2 of longitudinal "
                    f"acceleration, above the plausibility limit {MAX_LON_ACCEL_MPS2}"
                )

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> NetworkConfig:
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known - {"_target_"})
        if unknown:
            raise ValueError(f"unknown model config keys {unknown}; known: {sorted(known)}")
        return cls(**{k: v for k, v in values.items() if k != "_target_"})


def _masked_mean_max(x: torch.Tensor, mask: torch.Tensor, dim: int) -> torch.Tensor:
    """Concatenate masked mean and max of ``x [..., N, D]`` over ``dim`` (mask ``[..., N]``)."""
    m = mask[..., None].to(x.dtype)
    mean = (x * m).sum(dim) / m.sum(dim).clamp_min(1.0)
    mx = x.masked_fill(~mask[..., None], -1e9).max(dim).values
    mx = torch.where(mask.any(dim)[..., None], mx, torch.zeros_like(mx))
    return torch.cat([mean, mx], dim=-1)


def bernstein_basis(degree: int, num_steps: int) -> torch.Tensor:
    """Bernstein polynomials of ``degree`` at the step midpoints ``(t + 1/2) / num_steps``,
    ``[num_steps, degree + 1]``; every row is non-negative and sums to one (a convex blend)."""
    tau = (torch.arange(num_steps, dtype=torch.float64) + 0.5) / num_steps
    i = torch.arange(degree + 1, dtype=torch.float64)
    binom = torch.exp(torch.lgamma(torch.tensor(degree + 1.0, dtype=torch.float64)) - torch.lgamma(i + 1)
                      - torch.lgamma(degree - i + 1))
    return (binom * tau[:, None] ** i * (1 - tau[:, None]) ** (degree - i)).float()


class ScenePredictor(nn.Module):
    """Encoder -> symmetric fusion -> K scene mode queries -> GMM decoder.

    Args:
        config: a :class:`NetworkConfig` (or a mapping of its keys).
    """

    def __init__(self, config: NetworkConfig | Mapping[str, Any]) -> None:
        super().__init__()
        if not isinstance(config, NetworkConfig):
            config = NetworkConfig.from_mapping(config)
        self.config = cfg = config
        d = cfg.d_model
        self.agent_encoder = AgentHistoryEncoder(
            AGENT_FEAT_DIM, cfg.agent_channels, d, blocks_per_scale=cfg.agent_blocks_per_scale
        )
        self.type_embedding = nn.Embedding(len(ObjectType), d)
        self.lane_encoder = PolylineEncoder(LANE_POINT_FEAT_DIM, d, cfg.lane_hidden, attr_dim=LANE_ATTR_DIM)
        self.lane_token = nn.Parameter(torch.zeros(d))
        self.rpe_encoder = MLP(RPE_DIM, cfg.d_edge, cfg.d_edge, num_layers=2)
        self.fusion = FusionTransformer(d, cfg.d_edge, cfg.num_heads, cfg.num_fusion_layers, cfg.d_ffn, cfg.dropout)
        self.mode_queries = nn.Parameter(torch.randn(cfg.num_modes, d) * 0.5)
        self.mode_agent_mix = MLP(2 * d, d, d, num_layers=2)
        self.route_encoder = PolylineEncoder(2 * ROUTE_FEAT_DIM, d, cfg.lane_hidden)
        self.route_inject = MLP(d, d, d, num_layers=2)
        self.decoder = nn.Sequential(*[ResidualMLP(d, 2 * d, cfg.dropout) for _ in range(cfg.num_decoder_blocks)])
        self.decoder_norm = nn.LayerNorm(d)
        head_steps = cfg.control_degree + 1 if cfg.trajectory == "kinematic" else cfg.num_future_steps
        self.traj_head = MLP(d, 2 * d, head_steps * ACTION_PARAMS, num_layers=2)
        self.score_head = MLP(2 * d, d, 1, num_layers=2)
        hist_scale = torch.tensor(
            [1 / cfg.pos_scale_m] * 2 + [1.0, 1.0] + [1 / cfg.vel_scale_mps] * 2 + [1.0], dtype=torch.float32
        )
        self.register_buffer("hist_scale", hist_scale, persistent=False)
        lane_scale = torch.tensor([1 / cfg.pos_scale_m] * 4, dtype=torch.float32)
        self.register_buffer("lane_scale", lane_scale, persistent=False)
        rpe_scale = torch.tensor([1.0] * (RPE_DIM - 1) + [1 / cfg.rpe_dist_scale_m], dtype=torch.float32)
        self.register_buffer("rpe_scale", rpe_scale, persistent=False)
        if cfg.trajectory == "kinematic":
            self.register_buffer("control_basis", bernstein_basis(cfg.control_degree, cfg.num_future_steps),
                                 persistent=False)
            limit = curvature_limits(cfg.free_curvature_per_m, cfg.curvature_fraction)
            self.register_buffer("curvature_limit", torch.as_tensor(limit, dtype=torch.float32), persistent=False)

    @property
    def history_read_steps(self) -> int | None:
        """The last steps of ``agent_hist`` the network reads (``config.history_steps``), ``None`` for all
        (the :class:`~mind.tree.builder.Predictor` contract: tree builders compute only those)."""
        return self.config.history_steps or None

    # ------------------------------------------------------------------------------------
    def encode(self, inputs: SceneInputs, lane_features: torch.Tensor | None = None) -> torch.Tensor:
        """Fused agent features ``[B, A, D]``.

        ``lane_features`` (``[B, L, D]``, optional) are :meth:`encode_lanes` of the inputs' map
        tokens computed earlier (:class:`mind.model.map_cache.CachedMapPredictor` keeps them
        across calls); ``None`` encodes them here.
        """
        hist = inputs.agent_hist
        if self.config.history_steps:
            hist = hist[:, :, -self.config.history_steps:]
        b, a, h, c = hist.shape
        lanes = inputs.num_lanes
        agent_feat = self.agent_encoder((hist * self.hist_scale).reshape(b * a, h, c)).view(b, a, -1)
        agent_feat = agent_feat + self.type_embedding(inputs.agent_type.clamp(0, len(ObjectType) - 1))
        if lane_features is None:
            lane_features = self.encode_lanes(inputs.lane_points, inputs.lane_attr)
        elif lane_features.shape[:2] != inputs.lane_mask.shape:
            raise ValueError(f"lane_features has shape {tuple(lane_features.shape)}, expected "
                             f"[{b}, {lanes}, {self.config.d_model}] for the inputs' map tokens")
        lane_feat = lane_features + self.lane_token
        tokens = torch.cat([agent_feat, lane_feat], dim=1)  # [B, N, D]
        key_mask = torch.cat([inputs.agent_mask, inputs.lane_mask], dim=1)
        n = a + lanes
        if inputs.rpe.shape[1:3] != (n, n):
            raise ValueError(
                f"SceneInputs.rpe has token dims {tuple(inputs.rpe.shape[1:3])}, expected ({n}, {n}) "
                f"for {a} agents + {lanes} lanes"
            )
        rpe = inputs.rpe
        neighbors = nearest_neighbors(rpe[..., -1], key_mask, self.config.num_neighbors)
        if neighbors is not None:
            rpe = gather_pairs(rpe, neighbors)  # [B, N, M, 5]
        edge = self.rpe_encoder(rpe * self.rpe_scale)
        return self.fusion(tokens, edge, key_mask, neighbors, num_outputs=a)

    def encode_lanes(self, lane_points: torch.Tensor, lane_attr: torch.Tensor) -> torch.Tensor:
        """Map-token features ``[B, L, D]`` from ``lane_points [B, L, P, 4]`` and ``lane_attr [B, L, *]``.

        A lane token's points are in its own frame, so the scenes of a batch that share a map
        (AIME's pseudo-observations of one depth: the same tokens, ordered by distance to each
        pseudo-ego) carry the same tokens. When every scene holds the first scene's tokens in some
        order (a cheap per-token checksum says so), each distinct token is encoded once and shared
        (:func:`mind.utils.rows.unique_rows`: tokens compared bit for bit); the encoder works token by
        token, so this equals the per-scene encoding. Batches of different maps take the plain path
        without grouping their tokens.
        """
        b, n_lanes = lane_points.shape[:2]
        points = lane_points * self.lane_scale
        if b > 1 and n_lanes > 0 and points.dtype == torch.float32 and lane_attr.dtype == torch.float32:
            flat = torch.cat([points.reshape(b, n_lanes, -1), lane_attr.reshape(b, n_lanes, -1)], dim=-1)
            rows = flat.reshape(b * n_lanes, -1)
            signature = flat.sum(-1).sort(dim=1).values  # [B, L]: equal rows give equal sums
            grouped = unique_rows(rows) if bool((signature == signature[:1]).all()) else None
            if grouped is not None:
                first, inverse = grouped
                distinct = rows[first]
                p, c = points.shape[2], points.shape[3]
                feat = self.lane_encoder(distinct[:, : p * c].view(len(first), p, c), attrs=distinct[:, p * c:])
                return feat[inverse].view(b, n_lanes, -1)
        return self.lane_encoder(points, attrs=lane_attr)

    def encode_route(self, inputs: SceneInputs) -> torch.Tensor:
        """Route command feature ``[B, D]`` from ``route_points [B, R, 2]`` (ego local frame)."""
        pts = inputs.route_points / self.config.pos_scale_m
        diffs = torch.diff(pts, dim=1, prepend=pts[:, :1])
        return self.route_inject(self.route_encoder(torch.cat([pts, diffs], dim=-1)))

    def forward(
        self,
        inputs: SceneInputs,
        use_route: bool = True,
        lane_features: torch.Tensor | None = None,
        num_steps: int | None = None,
    ) -> JointPrediction:
        """Predict ``K`` joint scenes.

        Args:
            inputs: a batch of scenes.
            use_route: inject the ego route command where ``route_mask`` is set (also requires
                the config's ``use_route``); ``False`` gives the unconditioned prediction.
            lane_features: precomputed :meth:`encode_lanes` of the map tokens (see :meth:`encode`).
            num_steps: decode only the first ``F = num_steps`` future steps (``None``: all the config's
                ``num_future_steps``). Every step depends on the earlier ones only, so they equal the
                first steps of the whole horizon; a scenario tree asks for what its nodes still cover.
        Returns:
            :class:`JointPrediction` with means ``[B, K, A, F, 2]`` and covs ``[B, K, A, F, 2, 2]``
            in each agent's local frame (metres, m^2) and logits ``[B, K]``.
        """
        cfg = self.config
        steps = cfg.num_future_steps if num_steps is None else int(num_steps)
        if not 1 <= steps <= cfg.num_future_steps:
            raise ValueError(f"num_steps={num_steps}: the network predicts 1 to {cfg.num_future_steps} steps")
        agent_feat = self.encode(inputs, lane_features)  # [B, A, D]
        b, a, d = agent_feat.shape
        k = cfg.num_modes
        mixed = torch.cat(
            [agent_feat[:, None].expand(b, k, a, d), self.mode_queries[None, :, None].expand(b, k, a, d)], dim=-1
        )
        feat = self.mode_agent_mix(mixed)  # [B, K, A, D]
        if cfg.use_route and use_route and inputs.route_points.shape[1] > 0:
            gate = inputs.route_mask.to(feat.dtype)  # [B]
            ego = torch.zeros(a, dtype=feat.dtype, device=feat.device)
            ego[0] = 1.0
            route = self.encode_route(inputs)  # [B, D]
            feat = feat + route[:, None, None, :] * gate[:, None, None, None] * ego[None, None, :, None]
        feat = self.decoder_norm(self.decoder(feat))
        last = inputs.agent_hist[:, :, -1]  # [B, A, C]
        v_now = last[..., 4:6] * (last[..., 6:7] > 0.5)  # local-frame velocity (m/s), zero if unobserved
        if cfg.trajectory == "kinematic":
            ctrl = self.traj_head(feat).view(b, k, a, cfg.control_degree + 1, ACTION_PARAMS).float()
            means, covs = self._decode_kinematic(ctrl, v_now, last[..., 2:4], inputs.agent_type, steps)
        else:
            raw = self.traj_head(feat).view(b, k, a, cfg.num_future_steps, -1)[..., :steps, :].float()
            if cfg.cv_prior:
                raw = torch.cat([raw[..., :2] + (v_now * cfg.dt_s)[:, None, :, None, :], raw[..., 2:]], dim=-1)
            means, covs = self._decode_trajectories(raw)
        valid = inputs.agent_mask[:, None].expand(b, k, a)
        logits = self.score_head(_masked_mean_max(feat, valid, dim=2)).squeeze(-1).float()  # [B, K]
        return JointPrediction(means=means, covs=covs, logits=logits).validate()

    def _decode_trajectories(self, raw: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Action Gaussians ``raw [..., F, 5]`` -> position means ``[..., F, 2]``, covs ``[..., F, 2, 2]``."""
        raw = raw.float()  # the Gaussian algebra stays in float32 under mixed precision
        raw_cov = raw[..., 2:].movedim(-1, 0).contiguous()  # [3, ..., F]
        return torch.cumsum(raw[..., :2], dim=-2), self._propagate_covs(self._action_cov_terms(raw_cov))

    def _action_cov_terms(
        self, raw_cov: torch.Tensor, cos_sin: tuple[torch.Tensor, torch.Tensor] | None = None
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Per-step action covariances as ``(xx, yy, xy)`` terms, ``[..., F]`` each, from channel-major
        ``raw_cov [3, ..., F]``.

        With ``cos_sin`` (of the step headings, ``[..., F]`` each) ``sigma_x`` is along the heading
        and ``sigma_y`` across: the terms of ``R S R^T``, written out (2x2 matrix products are slow
        as batched ``matmul``)."""
        sx = F.softplus(raw_cov[0])
        sy = F.softplus(raw_cov[1])
        rho = self.config.rho_max * torch.tanh(raw_cov[2])
        if cos_sin is None:
            return sx * sx, sy * sy, rho * sx * sy
        cap = self.config.max_step_sigma_m
        sx, sy = sx.clamp(max=cap), sy.clamp(max=cap)
        vx, vy, cxy = sx * sx, sy * sy, rho * sx * sy
        c, s = cos_sin
        cc, ss, cs = c * c, s * s, c * s
        return vx * cc - 2 * cxy * cs + vy * ss, vx * ss + 2 * cxy * cs + vy * cc, (vx - vy) * cs + cxy * (cc - ss)

    def _propagate_covs(
        self, terms: tuple[torch.Tensor, torch.Tensor, torch.Tensor], out: torch.Tensor | None = None
    ) -> torch.Tensor:
        """``cov_t = sigma_min^2 I + sum_{s<=t} S_s`` ``[..., F, 2, 2]`` from the per-step ``(xx, yy, xy)``
        terms ``[..., F]``; with ``out`` (that shape) each entry is written into it (no stacked copy)."""
        floor = self.config.sigma_min_m**2
        xx, yy, xy = (torch.cumsum(t, dim=-1) for t in terms)
        if out is None:
            return torch.stack([xx + floor, xy, xy, yy + floor], dim=-1).unflatten(-1, (2, 2))
        out[..., 0, 0], out[..., 0, 1], out[..., 1, 0], out[..., 1, 1] = xx.add_(floor), xy, xy, yy.add_(floor)
        return out

    def _decode_kinematic(
        self,
        ctrl: torch.Tensor,
        v_now: torch.Tensor,
        heading_now: torch.Tensor,
        agent_type: torch.Tensor,
        num_steps: int | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Bounded smooth controls -> position means ``[B, K, A, F, 2]``, covs ``[B, K, A, F, 2, 2]``.

        Args:
            ctrl: ``[B, K, A, control_degree + 1, 5]`` Bernstein control points of (raw
                acceleration, raw curvature, raw sigma_x, raw sigma_y, raw rho).
            v_now: ``[B, A, 2]`` current local-frame velocities (m/s).
            heading_now: ``[B, A, 2]`` current local-frame heading (cos, sin) from the history.
            agent_type: ``[B, A]`` :class:`~mind.types.ObjectType` codes.
            num_steps: ``F``, the first steps of the horizon to decode (``None``: all).

        Without autograd the scenes are decoded a few at a time (:data:`DECODE_CHUNK_VALUES` per-step
        values per chunk), so that the twenty-odd per-step temporaries stay in cache: every scene is
        decoded on its own, so the result is one pass's over the batch (to float rounding).
        """
        b, k, a = ctrl.shape[:3]
        f = self.config.num_future_steps if num_steps is None else num_steps
        chunks = batch_chunks(b, k * a * f, DECODE_CHUNK_VALUES)
        if len(chunks) <= 1 or (torch.is_grad_enabled() and ctrl.requires_grad):
            return self._decode_kinematic_block(ctrl, v_now, heading_now, agent_type, f)
        means = torch.empty(b, k, a, f, 2, dtype=torch.float32, device=ctrl.device)
        covs = torch.empty(b, k, a, f, 2, 2, dtype=torch.float32, device=ctrl.device)
        for part in chunks:
            self._decode_kinematic_block(ctrl[part], v_now[part], heading_now[part], agent_type[part], f,
                                         out=(means[part], covs[part]))
        return means, covs

    def _decode_kinematic_block(
        self, ctrl: torch.Tensor, v_now: torch.Tensor, heading_now: torch.Tensor, agent_type: torch.Tensor,
        num_steps: int, out: tuple[torch.Tensor, torch.Tensor] | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """:meth:`_decode_kinematic` of a batch in one pass, ``num_steps`` steps; with ``out`` (means,
        covs of the result's shapes, float32) every entry is written into them (no stacked copies)."""
        cfg = self.config
        dt = cfg.dt_s
        ctrl, v_now, heading_now = ctrl.float(), v_now.float(), heading_now.float()
        with torch.autocast(ctrl.device.type, enabled=False):  # kinematics and Gaussians in float32
            # channel-major per-step profiles [5, B, K, A, F]: every channel a contiguous block (strided
            # slices make the elementwise ops below several times slower on CPU)
            steps = (ctrl.movedim(-1, 0) @ self.control_basis[:num_steps].to(ctrl.dtype).T).contiguous()
            acc = cfg.max_accel_mps2 * torch.tanh(steps[0])
            codes = agent_type.long().clamp(0, len(ObjectType) - 1)
            type_limit = self.curvature_limit.to(ctrl.dtype)[codes][:, None, :, None]
            speed_now = torch.linalg.norm(v_now, dim=-1)  # [B, A]
            moving = speed_now > STATIONARY_MPS
            along_heading = (v_now * heading_now).sum(-1).clamp(min=0.0)
            s0 = torch.where(moving, speed_now, along_heading)[:, None, :, None]
            theta0 = torch.where(moving, torch.atan2(v_now[..., 1], v_now[..., 0]),
                                 torch.atan2(heading_now[..., 1], heading_now[..., 0]))[:, None, :, None]
            # speed at the middle of each step: trapezoid on the acceleration, never below zero. A step
            # held at zero passes no gradient; a straight-through clamp was tried and trained worse (its
            # gradient pushes a stopped mode to brake harder for nothing: checkpoints/README.md)
            speed = (s0 + dt * (torch.cumsum(acc, dim=-1) - 0.5 * acc)).clamp(min=0.0)  # [B, K, A, F]
            # speed over the arc between consecutive step midpoints (the first arc: now -> mid-step 0, half
            # a step at the first step's speed)
            arc_speed = torch.cat([speed[..., :1], 0.5 * (speed[..., 1:] + speed[..., :-1])], dim=-1)
            arc_len = torch.cat([0.5 * speed[..., :1], arc_speed[..., 1:]], dim=-1) * dt
            # the type's tightest turn, and no more lateral acceleration than the friction bound at speed
            limit = torch.minimum(type_limit, cfg.max_lat_accel_mps2 / arc_speed.square().clamp(min=1e-6))
            kappa = limit * torch.tanh(steps[1])
            heading = theta0 + torch.cumsum(kappa * arc_len, dim=-1)
            cos, sin = torch.cos(heading), torch.sin(heading)
            step_len = speed * dt
            east, north = torch.cumsum(step_len * cos, dim=-1), torch.cumsum(step_len * sin, dim=-1)
            terms = self._action_cov_terms(steps[2:], (cos, sin))
            if out is None:
                return torch.stack([east, north], dim=-1), self._propagate_covs(terms)
            out[0][..., 0], out[0][..., 1] = east, north
            return out[0], self._propagate_covs(terms, out=out[1])
