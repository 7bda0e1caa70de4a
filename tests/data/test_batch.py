"""SceneInputs.validate: a well-formed batch passes; a malformed field is named with its expected shape."""

from __future__ import annotations

import numpy as np
import pytest

from mind.data.batch import SceneInputs
from mind.data.features import FeatureConfig, build_scene_inputs, collate_scene_inputs
from mind.data.synthetic import generate_scenario


@pytest.fixture(scope="module")
def inputs() -> SceneInputs:
    cfg = FeatureConfig(max_agents=6, max_lanes=12, lane_points=5, route_points=4)
    return build_scene_inputs([generate_scenario("street", 3), generate_scenario("highway", 8)], cfg)


def test_built_and_collated_batches_are_valid(inputs: SceneInputs) -> None:
    assert inputs.validate() is inputs
    both = collate_scene_inputs([inputs.index(slice(0, 1)), inputs.index(slice(1, 2))])
    assert both.validate() is both


def _bad(inputs: SceneInputs, name: str, value: object) -> SceneInputs:
    return inputs.replace(**{name: value})


@pytest.mark.parametrize(
    ("name", "change", "message"),
    [
        ("agent_hist", lambda x: x[..., :5], r"SceneInputs\.agent_hist: shape .*expected \[B, A, H, AGENT_FEAT_DIM\]"),
        ("agent_mask", lambda x: x[:, :-1], r"SceneInputs\.agent_mask: shape .*expected \[B, A\] = "),
        ("lane_attr", lambda x: x[:, :-1], r"SceneInputs\.lane_attr: shape .*expected \[B, L, LANE_ATTR_DIM\]"),
        ("rpe", lambda x: x[:, 1:, 1:], r"SceneInputs\.rpe: shape .*expected \[B, N, N, RPE_DIM\]"),
        ("route_points", lambda x: x[0], r"SceneInputs\.route_points: shape .*expected \[B, R, ROUTE_FEAT_DIM\]"),
        ("fut_valid", lambda x: x[:, :, :-1], r"SceneInputs\.fut_valid: shape .*expected \[B, A, F\]"),
        ("origin", lambda x: x[:1], r"SceneInputs\.origin: shape .*expected \[B, 3\]"),
        ("lane_mask", lambda x: x.float(), r"SceneInputs\.lane_mask: dtype torch\.float32, expected torch\.bool"),
        ("kind", lambda x: x.float(), r"SceneInputs\.kind: dtype torch\.float32, expected an integer dtype"),
        ("scored_mask", lambda x: x.numpy(), r"SceneInputs\.scored_mask: expected a torch\.Tensor, got ndarray"),
    ],
    ids=["feature-dim", "agents", "lanes", "tokens", "rank", "future", "batch", "mask-dtype", "index-dtype", "not-tensor"],
)
def test_malformed_fields_are_named(inputs: SceneInputs, name: str, change, message: str) -> None:
    bad = _bad(inputs, name, change(getattr(inputs, name)))
    with pytest.raises(ValueError, match=message):
        bad.validate()


def test_collation_refuses_a_malformed_item(inputs: SceneInputs) -> None:
    item = inputs.index(slice(0, 1))
    broken = item.replace(route_mask=item.route_mask.long())
    with pytest.raises(ValueError, match=r"SceneInputs\.route_mask: dtype torch\.int64"):
        collate_scene_inputs([item, broken])


def test_config_strings_name_the_key() -> None:
    with pytest.raises(ValueError, match=r"^FeatureConfig\.max_agents: must be an integer, got 'abc'"):
        FeatureConfig(max_agents="abc")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"^FeatureConfig\.lane_radius_m: must be a number, got 'far'"):
        FeatureConfig(lane_radius_m="far")  # type: ignore[arg-type]
    assert type(FeatureConfig(max_agents=np.int64(3)).max_agents) is int
