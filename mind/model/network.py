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

Trajectory parameterisation (the paper's "single-integrator action Gaussians"): for every
agent, mode and step ``t`` the head outputs an action Gaussian over the displacement
``u_t ~ N(mu_t, S_t)`` with ``S_t`` built from ``sigma_x = softplus(.)``, ``sigma_y =
softplus(.)``, ``rho = rho_max * tanh(.)``. Positions follow ``x_t = x_{t-1} + u_t`` from
the agent's current position (the local-frame origin). With ``cv_prior`` the action mean is a
residual on constant-velocity motion, ``mu_t = v_now dt + head_t`` (``v_now`` = the last
history step's local-frame velocity, zero if unobserved), so an untrained network already
extrapolates and training learns deviations from it. Then

    mean_t = sum_{s<=t} mu_s,      cov_t = sigma_min^2 I + sum_{s<=t} S_s.

Each ``S_s`` is positive semi-definite (``|rho| < 1``) and ``sigma_min > 0``, so ``cov_t`` is
SPD by construction and grows monotonically with time (what the AIME branching rule reads).

Scene scores: masked mean and max of the decoder features over valid agents -> MLP ->
``[B, K]`` logits.
"""

from __future__ import annotations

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
    nearest_neighbors,
)
from mind.model.outputs import JointPrediction
from mind.types import DT_S, NUM_FUTURE_STEPS, ObjectType
from mind.utils.validate import check_numeric_fields

_ACTION_PARAMS = 5  # mu_x, mu_y, raw_sigma_x, raw_sigma_y, raw_rho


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
        lane_hidden: PointNet width of the lane and route encoders.
        num_decoder_blocks: residual MLP blocks after mode/agent aggregation.
        use_route: whether the route command is injected at all.
        sigma_min_m: floor standard deviation of every positional Gaussian (m).
        rho_max: bound on the per-step action correlation.
        pos_scale_m: positions (histories, lanes, route) are divided by this (m).
        vel_scale_mps: history velocities are divided by this (m/s).
        rpe_dist_scale_m: RPE distance is divided by this (m).
        cv_prior: action means are residuals on constant-velocity motion.
        dt_s: step length of the predicted trajectory (s).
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

    def __post_init__(self) -> None:
        check_numeric_fields(self, "model.net.config")  # types before the range checks below
        object.__setattr__(self, "agent_channels", tuple(int(c) for c in self.agent_channels))
        positive_ints = ("d_model", "d_edge", "num_heads", "num_fusion_layers", "d_ffn", "num_modes",
                         "num_future_steps", "agent_blocks_per_scale", "lane_hidden")
        for name in positive_ints:
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ValueError(f"model config key {name!r} must be a positive integer, got {value!r}")
        if not isinstance(self.num_neighbors, int) or self.num_neighbors < 0:
            raise ValueError(f"model config key 'num_neighbors' must be an integer >= 0, got {self.num_neighbors!r}")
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
        for name in ("sigma_min_m", "pos_scale_m", "vel_scale_mps", "rpe_dist_scale_m", "dt_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"model config key {name!r} must be > 0, got {getattr(self, name)}")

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
        self.traj_head = MLP(d, 2 * d, cfg.num_future_steps * _ACTION_PARAMS, num_layers=2)
        self.score_head = MLP(2 * d, d, 1, num_layers=2)
        hist_scale = torch.tensor(
            [1 / cfg.pos_scale_m] * 2 + [1.0, 1.0] + [1 / cfg.vel_scale_mps] * 2 + [1.0], dtype=torch.float32
        )
        self.register_buffer("hist_scale", hist_scale, persistent=False)
        lane_scale = torch.tensor([1 / cfg.pos_scale_m] * 4, dtype=torch.float32)
        self.register_buffer("lane_scale", lane_scale, persistent=False)
        rpe_scale = torch.tensor([1.0] * (RPE_DIM - 1) + [1 / cfg.rpe_dist_scale_m], dtype=torch.float32)
        self.register_buffer("rpe_scale", rpe_scale, persistent=False)

    # ------------------------------------------------------------------------------------
    def encode(self, inputs: SceneInputs) -> torch.Tensor:
        """Fused agent features ``[B, A, D]``."""
        b, a, h, c = inputs.agent_hist.shape
        lanes = inputs.num_lanes
        agent_feat = self.agent_encoder((inputs.agent_hist * self.hist_scale).reshape(b * a, h, c)).view(b, a, -1)
        agent_feat = agent_feat + self.type_embedding(inputs.agent_type.clamp(0, len(ObjectType) - 1))
        lane_feat = self.encode_lanes(inputs.lane_points, inputs.lane_attr) + self.lane_token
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
            rpe = rpe.gather(2, neighbors[..., None].expand(-1, -1, -1, rpe.shape[-1]))  # [B, N, M, 5]
        edge = self.rpe_encoder(rpe * self.rpe_scale)
        fused = self.fusion(tokens, edge, key_mask, neighbors)
        return fused[:, :a]

    def encode_lanes(self, lane_points: torch.Tensor, lane_attr: torch.Tensor) -> torch.Tensor:
        """Map-token features ``[B, L, D]`` from ``lane_points [B, L, P, 4]`` and ``lane_attr [B, L, *]``.

        A lane token's points are in its own frame, so the scenes of a batch that share a map
        (AIME's pseudo-observations of one depth: the same tokens, ordered by distance to each
        pseudo-ego) carry the same tokens. When every scene holds the first scene's tokens in some
        order (a cheap per-token checksum says so), each distinct token is encoded once and shared;
        the encoder works token by token, so this equals the per-scene encoding. Batches of
        different maps take the plain path without sorting their tokens.
        """
        b, n_lanes = lane_points.shape[:2]
        points = lane_points * self.lane_scale
        if b > 1 and n_lanes > 0:
            flat = torch.cat([points.reshape(b, n_lanes, -1), lane_attr.reshape(b, n_lanes, -1)], dim=-1)
            signature = flat.sum(-1).sort(dim=1).values  # [B, L]: equal rows give equal sums
            if bool((signature == signature[:1]).all()):
                unique, inverse = torch.unique(flat.reshape(b * n_lanes, -1), dim=0, return_inverse=True)
                p, c = points.shape[2], points.shape[3]
                feat = self.lane_encoder(unique[:, : p * c].view(len(unique), p, c), attrs=unique[:, p * c:])
                return feat[inverse].view(b, n_lanes, -1)
        return self.lane_encoder(points, attrs=lane_attr)

    def encode_route(self, inputs: SceneInputs) -> torch.Tensor:
        """Route command feature ``[B, D]`` from ``route_points [B, R, 2]`` (ego local frame)."""
        pts = inputs.route_points / self.config.pos_scale_m
        diffs = torch.diff(pts, dim=1, prepend=pts[:, :1])
        return self.route_inject(self.route_encoder(torch.cat([pts, diffs], dim=-1)))

    def forward(self, inputs: SceneInputs, use_route: bool = True) -> JointPrediction:
        """Predict ``K`` joint scenes.

        Args:
            inputs: a batch of scenes.
            use_route: inject the ego route command where ``route_mask`` is set (also requires
                the config's ``use_route``); ``False`` gives the unconditioned prediction.
        Returns:
            :class:`JointPrediction` with means ``[B, K, A, F, 2]`` and covs ``[B, K, A, F, 2, 2]``
            in each agent's local frame (metres, m^2) and logits ``[B, K]``.
        """
        cfg = self.config
        agent_feat = self.encode(inputs)  # [B, A, D]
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
        raw = self.traj_head(feat).view(b, k, a, cfg.num_future_steps, -1).float()
        if cfg.cv_prior:
            last = inputs.agent_hist[:, :, -1]  # [B, A, C]
            v_now = last[..., 4:6] * (last[..., 6:7] > 0.5)  # local-frame velocity (m/s)
            raw = torch.cat([raw[..., :2] + (v_now * cfg.dt_s)[:, None, :, None, :], raw[..., 2:]], dim=-1)
        means, covs = self._decode_trajectories(raw)
        valid = inputs.agent_mask[:, None].expand(b, k, a)
        logits = self.score_head(_masked_mean_max(feat, valid, dim=2)).squeeze(-1).float()  # [B, K]
        return JointPrediction(means=means, covs=covs, logits=logits).validate()

    def _decode_trajectories(self, raw: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Action Gaussians ``raw [..., F, 5]`` -> position means ``[..., F, 2]``, covs ``[..., F, 2, 2]``."""
        cfg = self.config
        raw = raw.float()  # the Gaussian algebra stays in float32 under mixed precision
        means = torch.cumsum(raw[..., :2], dim=-2)
        sx = F.softplus(raw[..., 2])
        sy = F.softplus(raw[..., 3])
        rho = cfg.rho_max * torch.tanh(raw[..., 4])
        sxy = rho * sx * sy
        action_cov = torch.stack([torch.stack([sx * sx, sxy], -1), torch.stack([sxy, sy * sy], -1)], -2)
        eye = torch.eye(2, dtype=raw.dtype, device=raw.device)
        covs = torch.cumsum(action_cov, dim=-3) + (cfg.sigma_min_m**2) * eye
        return means, covs
