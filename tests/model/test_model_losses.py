"""Losses and quick metrics of the scene predictor: constructed cases and reference comparisons."""

from __future__ import annotations

import math

import pytest
import torch
from scene_factory import make_scene_inputs

from mind.model.losses import (
    LossConfig,
    forecast_metrics,
    gaussian_nll,
    max_margin_loss,
    prediction_loss,
)
from mind.model.outputs import JointPrediction

F_STEPS = 4


def _inputs_with_targets(target: torch.Tensor):
    """Scene batch whose 2 agents have future ``target [B, 2, F, 2]``, all valid."""
    b = target.shape[0]
    base = make_scene_inputs(batch=b, agents=2, lanes=2, fut_steps=F_STEPS, padding=False)
    return base.replace(fut_pos=target, fut_valid=torch.ones(b, 2, F_STEPS, dtype=torch.bool),
                        scored_mask=torch.ones(b, 2, dtype=torch.bool))


def _pred(means: torch.Tensor, logits: torch.Tensor) -> JointPrediction:
    covs = torch.eye(2).expand(*means.shape[:-1], 2, 2).clone()
    return JointPrediction(means=means, covs=covs, logits=logits)


def _offsets(per_mode_agent: list[list[float]]) -> torch.Tensor:
    """Means ``[1, K, 2, F, 2]`` = target (zeros) shifted in x by a constant per (mode, agent)."""
    off = torch.tensor(per_mode_agent)  # [K, A]
    means = torch.zeros(1, off.shape[0], off.shape[1], F_STEPS, 2)
    means[..., 0] = off[None, :, :, None]
    return means


def test_joint_wta_picks_best_joint_mode_not_best_single_agent() -> None:
    # mode 0 is perfect for agent 0 but bad for agent 1 (joint 2.5);
    # mode 1 is decent for both (joint 1.0); mode 2 is poor (joint 3.0).
    means = _offsets([[0.0, 5.0], [1.0, 1.0], [3.0, 3.0]])
    inputs = _inputs_with_targets(torch.zeros(1, 2, F_STEPS, 2))
    terms = prediction_loss(_pred(means, torch.zeros(1, 3)), inputs, LossConfig())
    assert terms.scene_winner.tolist() == [1]
    assert terms.agent_winner.tolist() == [[1, 1]]
    # the winner's regression: every error is 1 m in x with unit covariance
    assert terms.nll.item() == pytest.approx(0.5 * 1.0 + math.log(2 * math.pi), abs=1e-5)


def test_marginal_assignment_uses_each_agents_own_best_and_majority_score() -> None:
    means = _offsets([[0.0, 5.0], [1.0, 1.0], [3.0, 0.5]])
    inputs = _inputs_with_targets(torch.zeros(1, 2, F_STEPS, 2))
    terms = prediction_loss(_pred(means, torch.zeros(1, 3)), inputs, LossConfig(assignment="marginal"))
    assert terms.agent_winner.tolist() == [[0, 2]]
    # one vote each for modes 0 and 2; the tie goes to the lower joint error (2.5 vs 1.75)
    assert terms.scene_winner.tolist() == [2]
    assert terms.nll.item() == pytest.approx(0.5 * (0.0 + 0.25) / 2 + math.log(2 * math.pi), abs=1e-5)


def test_wta_ignores_invalid_entries() -> None:
    means = _offsets([[0.0, 5.0], [1.0, 1.0]])
    inputs = _inputs_with_targets(torch.zeros(1, 2, F_STEPS, 2))
    inputs = inputs.replace(fut_valid=torch.tensor([[[True] * F_STEPS, [False] * F_STEPS]]))
    terms = prediction_loss(_pred(means, torch.zeros(1, 2)), inputs, LossConfig())
    assert terms.scene_winner.tolist() == [0]  # agent 1 has no target, mode 0 is exact for agent 0
    assert terms.reg.item() == pytest.approx(0.0, abs=1e-7)


@pytest.mark.parametrize(
    ("logits", "winner", "expected"),
    [
        pytest.param([3.0, 2.0, 1.9], 0, 0.0, id="leads-by-margin"),
        pytest.param([3.0, 2.5, 1.0], 0, (0.5 + 0.0) / 2, id="one-inside-margin"),
        pytest.param([1.0, 2.0, 1.0], 0, (2.0 + 1.0) / 2, id="winner-behind"),
        pytest.param([0.0, 0.0, 0.0], 2, 1.0, id="all-equal"),
    ],
)
def test_max_margin(logits: list[float], winner: int, expected: float) -> None:
    loss = max_margin_loss(torch.tensor([logits]), torch.tensor([winner]), margin=1.0)
    assert loss.item() == pytest.approx(expected, abs=1e-6)


def test_max_margin_zero_once_winner_leads_by_margin_positive_otherwise() -> None:
    gen = torch.Generator().manual_seed(0)
    logits = torch.randn(64, 6, generator=gen)
    winner = torch.randint(0, 6, (64,), generator=gen)
    others = logits.masked_fill(torch.nn.functional.one_hot(winner, 6).bool(), -1e9).max(-1).values
    lead = logits.gather(1, winner[:, None]).squeeze(1) - others
    loss = max_margin_loss(logits, winner, margin=0.5)
    assert torch.all(loss[lead >= 0.5] == 0)
    assert torch.all(loss[lead < 0.5] > 0)


def test_gaussian_nll_matches_torch_multivariate_normal() -> None:
    gen = torch.Generator().manual_seed(1)
    n = 512
    mean = torch.randn(n, 2, generator=gen, dtype=torch.float64) * 3
    target = torch.randn(n, 2, generator=gen, dtype=torch.float64) * 3
    sx = torch.rand(n, generator=gen, dtype=torch.float64) * 4 + 0.05
    sy = torch.rand(n, generator=gen, dtype=torch.float64) * 4 + 0.05
    rho = (torch.rand(n, generator=gen, dtype=torch.float64) * 2 - 1) * 0.95
    cov = torch.stack([torch.stack([sx * sx, rho * sx * sy], -1), torch.stack([rho * sx * sy, sy * sy], -1)], -2)
    ref = -torch.distributions.MultivariateNormal(mean, covariance_matrix=cov).log_prob(target)
    torch.testing.assert_close(gaussian_nll(mean, cov, target), ref, atol=1e-5, rtol=0)
    ours32 = gaussian_nll(mean.float(), cov.float(), target.float()).double()
    torch.testing.assert_close(ours32, ref, atol=1e-3, rtol=1e-5)


def test_forecast_metrics_joint_vs_marginal() -> None:
    means = _offsets([[0.0, 4.0], [2.0, 2.0]])
    inputs = _inputs_with_targets(torch.zeros(1, 2, F_STEPS, 2))
    m = forecast_metrics(_pred(means, torch.zeros(1, 2)), inputs)
    assert m.min_ade.item() == pytest.approx(2.0)  # joint: mode 0 -> 2.0, mode 1 -> 2.0
    assert m.min_fde.item() == pytest.approx(2.0)
    assert m.marginal_min_ade.item() == pytest.approx(1.0)  # agent 0: 0, agent 1: 2
    assert m.valid.tolist() == [True]


def test_loss_rejects_horizon_mismatch() -> None:
    inputs = _inputs_with_targets(torch.zeros(1, 2, F_STEPS, 2))
    pred = _pred(torch.zeros(1, 2, 2, F_STEPS + 1, 2), torch.zeros(1, 2))
    with pytest.raises(ValueError, match="num_future_steps"):
        prediction_loss(pred, inputs, LossConfig())


def test_loss_config_rejects_bad_values() -> None:
    with pytest.raises(ValueError, match="assignment"):
        LossConfig(assignment="per-agent")
    with pytest.raises(ValueError, match="margin"):
        LossConfig(margin=-1.0)
