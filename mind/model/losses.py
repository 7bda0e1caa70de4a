"""Training losses and quick validation metrics of the scene predictor (DESIGN §4).

Shapes: ``B`` scenes, ``K`` modes, ``A`` agents, ``F`` future steps. All positions are in the
agents' local frames (metres), as produced by :class:`~mind.model.network.ScenePredictor`
and stored in ``SceneInputs.fut_pos``. An (agent, step) entry takes part when
``agent_mask & fut_valid``.

Two assignments:

- ``joint`` (the paper's scene-level winner-takes-all): per scene, the winner ``k*`` is the
  mode with the lowest joint displacement error = mean over every valid (agent, step) of the
  L2 error of the means. Regression (GMM NLL, optional smooth-L1) uses mode ``k*`` for every
  agent; classification pushes the scene logit of ``k*`` above the others.
- ``marginal`` (Table I baseline, same network): each agent's winner is its own min-ADE
  mode and its regression uses that mode. A per-agent score does not exist (logits are per
  scene), so classification targets the mode that is the winner of the most agents in the
  scene (ties: lower joint error). This is the simplest honest marginal counterpart.

Classification is the max-margin loss of LaneGCN applied to the raw logits ``s``:
``sum_{k != k*} max(0, margin + s_k - s_k*) / (K - 1)``. Logit differences equal
log-probability differences, so ``margin`` is the required log-odds lead of the winner.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
import torch.nn.functional as F

from mind.data.batch import SceneInputs
from mind.model.outputs import JointPrediction
from mind.utils.validate import check_numeric_fields

_ASSIGNMENTS = ("joint", "marginal")
_LOG_2PI = math.log(2.0 * math.pi)


@dataclass(frozen=True)
class LossConfig:
    """Weights and options of :func:`prediction_loss`.

    Attributes:
        assignment: ``"joint"`` (scene-level WTA) or ``"marginal"`` (per-agent WTA).
        nll_weight: weight of the winner's GMM negative log-likelihood.
        reg_weight: weight of smooth-L1 on the winner's means (0 disables).
        cls_weight: weight of the max-margin classification loss.
        margin: max-margin on logits (log-odds).
        smooth_l1_beta_m: smooth-L1 transition point (m).
    """

    assignment: str = "joint"
    nll_weight: float = 1.0
    reg_weight: float = 0.0
    cls_weight: float = 1.0
    margin: float = 1.0
    smooth_l1_beta_m: float = 1.0

    def __post_init__(self) -> None:
        check_numeric_fields(self, "model.loss")  # types before the range checks below
        if self.assignment not in _ASSIGNMENTS:
            raise ValueError(f"loss config key 'assignment' must be one of {_ASSIGNMENTS}, got {self.assignment!r}")
        for name in ("nll_weight", "reg_weight", "cls_weight", "margin"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"loss config key {name!r} must be >= 0, got {getattr(self, name)}")
        if not self.smooth_l1_beta_m > 0:
            raise ValueError(f"loss config key 'smooth_l1_beta_m' must be > 0, got {self.smooth_l1_beta_m}")
        if self.nll_weight == 0 and self.reg_weight == 0:
            raise ValueError("loss config: 'nll_weight' and 'reg_weight' are both 0, nothing is regressed")


@dataclass(frozen=True)
class LossTerms:
    """Loss terms of one batch (scalars are 0-dim tensors; ``total`` carries gradients).

    Attributes:
        total: weighted sum.
        nll: mean GMM NLL of the assigned modes over valid (agent, step) entries (nats).
        reg: mean smooth-L1 of the assigned means (m); computed even when its weight is 0.
        cls: mean max-margin loss over scenes with at least one valid entry.
        scene_winner: int64 ``[B]`` mode that the classification loss targets.
        agent_winner: int64 ``[B, A]`` mode each agent regresses to (= scene winner for joint).
    """

    total: torch.Tensor
    nll: torch.Tensor
    reg: torch.Tensor
    cls: torch.Tensor
    scene_winner: torch.Tensor
    agent_winner: torch.Tensor


def gaussian_nll(means: torch.Tensor, covs: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Bivariate Gaussian negative log-likelihood, closed form.

    Args:
        means: ``[..., 2]`` (m).
        covs: ``[..., 2, 2]`` SPD (m^2).
        target: ``[..., 2]`` (m).
    Returns:
        ``[...]`` NLL in nats, ``0.5 d^T S^-1 d + 0.5 log det S + log(2 pi)``.
    """
    a, b, c = covs[..., 0, 0], covs[..., 0, 1], covs[..., 1, 1]
    # SPD by construction; the clamp keeps float rounding of a very elongated Gaussian finite
    det = (a * c - b * b).clamp(min=torch.finfo(covs.dtype).tiny)
    dx, dy = (target - means).unbind(-1)
    maha = (c * dx * dx - 2.0 * b * dx * dy + a * dy * dy) / det
    return 0.5 * maha + 0.5 * torch.log(det) + _LOG_2PI


def entry_mask(inputs: SceneInputs) -> torch.Tensor:
    """bool ``[B, A, F]``: (agent, step) entries with a ground-truth target."""
    return inputs.fut_valid & inputs.agent_mask[..., None]


def displacement_errors(pred: JointPrediction, target: torch.Tensor) -> torch.Tensor:
    """L2 error of every mode's means, ``[B, K, A, F]`` (m). ``target``: ``[B, A, F, 2]``."""
    return torch.linalg.vector_norm(pred.means - target[:, None], dim=-1)


def joint_mode_errors(errors: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Joint displacement error per scene and mode, ``[B, K]`` (m).

    Args:
        errors: ``[B, K, A, F]``.
        mask: bool ``[B, A, F]``.
    Returns:
        mean of ``errors`` over all masked (agent, step) entries of the scene (0 where none).
    """
    m = mask[:, None].to(errors.dtype)
    return (errors * m).sum((-1, -2)) / m.sum((-1, -2)).clamp_min(1.0)


def agent_mode_errors(errors: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Per-agent ADE of every mode, ``[B, K, A]`` (m); ``errors [B, K, A, F]``, ``mask [B, A, F]``."""
    m = mask[:, None].to(errors.dtype)
    return (errors * m).sum(-1) / m.sum(-1).clamp_min(1.0)


def max_margin_loss(logits: torch.Tensor, winner: torch.Tensor, margin: float) -> torch.Tensor:
    """Max-margin classification per scene.

    Args:
        logits: ``[B, K]``.
        winner: int64 ``[B]``.
        margin: required lead of the winner's logit.
    Returns:
        ``[B]``: ``sum_{k != k*} max(0, margin + s_k - s_k*) / (K - 1)`` (0 when ``K == 1``).
    """
    k = logits.shape[-1]
    if k == 1:
        return logits.new_zeros(logits.shape[0])
    s_win = logits.gather(-1, winner[:, None])
    hinge = F.relu(margin + logits - s_win)
    others = F.one_hot(winner, k).logical_not().to(logits.dtype)
    return (hinge * others).sum(-1) / (k - 1)


def _gather_mode(x: torch.Tensor, winner: torch.Tensor) -> torch.Tensor:
    """Select per agent the mode ``winner [B, A]`` from ``x [B, K, A, ...]`` -> ``[B, A, ...]``."""
    idx = winner[:, None].reshape(winner.shape[0], 1, winner.shape[1], *([1] * (x.dim() - 3)))
    idx = idx.expand(-1, 1, -1, *x.shape[3:])
    return x.gather(1, idx).squeeze(1)


def prediction_loss(pred: JointPrediction, inputs: SceneInputs, config: LossConfig) -> LossTerms:
    """Winner-takes-all regression + max-margin classification.

    Args:
        pred: means ``[B, K, A, F, 2]``, covs ``[B, K, A, F, 2, 2]``, logits ``[B, K]``, local frames.
        inputs: the batch (``fut_pos [B, A, F, 2]``, ``fut_valid``, ``agent_mask``).
        config: weights and assignment.
    Returns:
        :class:`LossTerms`; every mean is over valid entries only (a batch without any valid
        entry gives zero terms, never NaN).
    """
    if pred.means.shape[2:4] != inputs.fut_pos.shape[1:3] or pred.means.shape[0] != inputs.batch_size:
        raise ValueError(
            f"prediction means {tuple(pred.means.shape)} [B, K, A, F, 2] do not match SceneInputs.fut_pos "
            f"{tuple(inputs.fut_pos.shape)} [B, A, F, 2] (check model num_future_steps vs data future_steps)"
        )
    mask = entry_mask(inputs)  # [B, A, F]
    target = inputs.fut_pos
    with torch.no_grad():
        errors = displacement_errors(pred, target)
        joint_err = joint_mode_errors(errors, mask)  # [B, K]
        agent_valid = mask.any(-1)  # [B, A]
        if config.assignment == "joint":
            scene_winner = joint_err.argmin(-1)
            agent_winner = scene_winner[:, None].expand_as(agent_valid).contiguous()
        else:
            agent_winner = agent_mode_errors(errors, mask).argmin(1)  # [B, A]
            k = pred.num_modes
            votes = (F.one_hot(agent_winner, k) * agent_valid[..., None]).sum(1).to(joint_err.dtype)  # [B, K]
            # lexicographic: most votes first, then lowest joint error (errors scaled below 1 vote)
            tie = joint_err / (joint_err.max(-1, keepdim=True).values + 1.0)
            scene_winner = (votes - tie).argmax(-1)
    means = _gather_mode(pred.means, agent_winner)  # [B, A, F, 2]
    covs = _gather_mode(pred.covs, agent_winner)  # [B, A, F, 2, 2]
    m = mask.to(means.dtype)
    count = m.sum().clamp_min(1.0)
    nll = (gaussian_nll(means, covs, target) * m).sum() / count
    reg = (F.smooth_l1_loss(means, target, reduction="none", beta=config.smooth_l1_beta_m).sum(-1) * m).sum() / count
    scene_valid = mask.flatten(1).any(-1).to(means.dtype)  # [B]
    cls = (max_margin_loss(pred.logits, scene_winner, config.margin) * scene_valid).sum() / scene_valid.sum().clamp_min(1.0)
    total = config.nll_weight * nll + config.reg_weight * reg + config.cls_weight * cls
    return LossTerms(
        total=total, nll=nll, reg=reg, cls=cls, scene_winner=scene_winner, agent_winner=agent_winner
    )


@dataclass(frozen=True)
class ForecastMetrics:
    """Quick per-scene metrics for logging (official AV2 metrics live in the evaluation code).

    Attributes:
        min_ade: ``[B]`` joint minADE_K over scored agents (m).
        min_fde: ``[B]`` joint minFDE_K over scored agents (m).
        marginal_min_ade: ``[B]`` mean over scored agents of each agent's own min ADE (m).
        valid: bool ``[B]`` scenes with at least one scored agent with a final-step target.
    """

    min_ade: torch.Tensor
    min_fde: torch.Tensor
    marginal_min_ade: torch.Tensor
    valid: torch.Tensor


def forecast_metrics(pred: JointPrediction, inputs: SceneInputs) -> ForecastMetrics:
    """Joint minADE/minFDE over scored agents (AV2 multi-world style: one mode for all agents).

    An agent counts when ``scored_mask & agent_mask`` and its final step is valid (as in AV2,
    scored agents are fully observed over the horizon); ADE averages its valid steps.
    """
    with torch.no_grad():
        errors = displacement_errors(pred, inputs.fut_pos)  # [B, K, A, F]
        agents = inputs.scored_mask & inputs.agent_mask & inputs.fut_valid[..., -1]  # [B, A]
        mask = inputs.fut_valid & agents[..., None]
        ade = agent_mode_errors(errors, mask)  # [B, K, A]
        fde = errors[..., -1]  # [B, K, A]
        w = agents[:, None].to(errors.dtype)
        n = w.sum(-1).clamp_min(1.0)
        scene_ade = (ade * w).sum(-1) / n  # [B, K]
        scene_fde = (fde * w).sum(-1) / n
        marginal = (ade.min(1).values * agents).sum(-1) / agents.sum(-1).clamp_min(1)
        return ForecastMetrics(
            min_ade=scene_ade.min(-1).values,
            min_fde=scene_fde.min(-1).values,
            marginal_min_ade=marginal,
            valid=agents.any(-1),
        )
