"""JointPrediction.validate: predictor outputs pass; a malformed field is named with its expected shape."""

from __future__ import annotations

import pytest
import torch

from mind.model.outputs import JointPrediction

B, K, A, F = 2, 3, 4, 5


def _pred(**changes: torch.Tensor) -> JointPrediction:
    fields = {
        "means": torch.zeros(B, K, A, F, 2),
        "covs": torch.eye(2).expand(B, K, A, F, 2, 2).clone(),
        "logits": torch.zeros(B, K),
    }
    return JointPrediction(**{**fields, **changes})


def test_a_well_formed_prediction_passes() -> None:
    pred = _pred()
    assert pred.validate() is pred


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"means": torch.zeros(B, K, A, F, 3)}, r"JointPrediction\.means: shape \(2, 3, 4, 5, 3\), expected \[B, K, A, F, 2\]"),
        ({"means": torch.zeros(K, A, F, 2)}, r"JointPrediction\.means: shape .*expected \[B, K, A, F, 2\]"),
        ({"covs": torch.zeros(B, K, A, F, 2)}, r"JointPrediction\.covs: shape .*expected \[B, K, A, F, 2, 2\] = \(2, 3, 4, 5, 2, 2\)"),
        ({"covs": torch.zeros(B, K, A, F - 1, 2, 2)}, r"JointPrediction\.covs: shape"),
        ({"logits": torch.zeros(B, K + 1)}, r"JointPrediction\.logits: shape \(2, 4\), expected \[B, K\] = \(2, 3\)"),
        ({"logits": torch.zeros(B, K, dtype=torch.int64)}, r"JointPrediction\.logits: dtype torch\.int64, expected a floating dtype"),
        ({"means": [[0.0]]}, r"JointPrediction\.means: expected a torch\.Tensor, got list"),
    ],
    ids=["coord-dim", "rank", "covs-rank", "covs-steps", "logits-modes", "logits-dtype", "not-tensor"],
)
def test_malformed_fields_are_named(changes, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        _pred(**changes).validate()


def test_predictor_outputs_are_validated(monkeypatch) -> None:
    from mind.data.features import FeatureConfig, build_scene_inputs
    from mind.data.synthetic import generate_scenario
    from mind.model.baselines import ConstantVelocityPredictor

    inputs = build_scene_inputs([generate_scenario("street", 3)], FeatureConfig(max_agents=5, max_lanes=8))
    checked = []
    original = JointPrediction.validate
    monkeypatch.setattr(JointPrediction, "validate", lambda self: checked.append(self) or original(self))
    pred = ConstantVelocityPredictor()(inputs)
    assert checked == [pred] and pred.means.shape[:3] == (1, pred.num_modes, inputs.num_agents)
