"""Constant-velocity baseline (Table I), producing the same :class:`JointPrediction` as the network."""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from mind.data.batch import SceneInputs
from mind.model.outputs import JointPrediction
from mind.types import DT_S, NUM_FUTURE_STEPS
from mind.utils.validate import check_numeric_fields

_VX, _VY, _VALID = 4, 5, 6  # agent_hist feature indices (local frame)


@dataclass(frozen=True)
class ConstantVelocityConfig:
    """Settings of :class:`ConstantVelocityPredictor`.

    Attributes:
        speed_factors: one mode per factor, scaling the current velocity (``(1.0,)`` = one world).
        num_future_steps: predicted steps ``F``.
        dt_s: step length (s).
        sigma0_m: standard deviation at the first step (m).
        sigma_growth_mps: standard deviation growth per second (m/s), isotropic.
    """

    speed_factors: tuple[float, ...] = (1.0,)
    num_future_steps: int = NUM_FUTURE_STEPS
    dt_s: float = DT_S
    sigma0_m: float = 0.2
    sigma_growth_mps: float = 0.5

    def __post_init__(self) -> None:
        check_numeric_fields(self, "predictor.config")  # types before the range checks below
        object.__setattr__(self, "speed_factors", tuple(float(f) for f in self.speed_factors))
        if not self.speed_factors or min(self.speed_factors) < 0:
            raise ValueError(f"baseline config key 'speed_factors' must be non-empty and >= 0, got {self.speed_factors}")
        if self.num_future_steps < 1:
            raise ValueError(f"baseline config key 'num_future_steps' must be >= 1, got {self.num_future_steps}")
        for name in ("dt_s", "sigma0_m"):
            if not getattr(self, name) > 0:
                raise ValueError(f"baseline config key {name!r} must be > 0, got {getattr(self, name)}")
        if self.sigma_growth_mps < 0:
            raise ValueError(f"baseline config key 'sigma_growth_mps' must be >= 0, got {self.sigma_growth_mps}")


class ConstantVelocityPredictor(nn.Module):
    """Every agent keeps its current local-frame velocity; isotropic, linearly growing sigma.

    The velocity is the last valid history step's ``(vx, vy)``; an agent without a valid last
    step stands still. Modes (``speed_factors``) scale that velocity jointly for all agents;
    their logits are equal. ``forward`` has the network's signature (``use_route`` ignored).
    """

    def __init__(self, config: ConstantVelocityConfig | None = None) -> None:
        super().__init__()
        self.config = config or ConstantVelocityConfig()

    def forward(self, inputs: SceneInputs, use_route: bool = True, num_steps: int | None = None) -> JointPrediction:
        """Means ``[B, K, A, F, 2]`` (m), covs ``[B, K, A, F, 2, 2]`` (m^2), logits ``[B, K]`` (zeros);
        ``F`` = ``num_steps`` (``None``: the config's ``num_future_steps``)."""
        cfg = self.config
        f = cfg.num_future_steps if num_steps is None else min(int(num_steps), cfg.num_future_steps)
        last = inputs.agent_hist[:, :, -1]  # [B, A, C]
        vel = last[..., _VX:_VY + 1] * (last[..., _VALID:_VALID + 1] > 0.5)  # [B, A, 2]
        t = torch.arange(1, f + 1, dtype=vel.dtype, device=vel.device) * cfg.dt_s  # [F]
        factors = torch.tensor(cfg.speed_factors, dtype=vel.dtype, device=vel.device)  # [K]
        means = factors[None, :, None, None, None] * vel[:, None, :, None, :] * t[None, None, None, :, None]
        sigma = cfg.sigma0_m + cfg.sigma_growth_mps * t  # [F]
        eye = torch.eye(2, dtype=vel.dtype, device=vel.device)
        b, a = vel.shape[:2]
        k = len(cfg.speed_factors)
        covs = (sigma**2)[:, None, None] * eye  # [F, 2, 2]
        covs = covs.expand(b, k, a, f, 2, 2).clone()
        logits = torch.zeros(b, k, dtype=vel.dtype, device=vel.device)
        return JointPrediction(means=means, covs=covs, logits=logits).validate()
