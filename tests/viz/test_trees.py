"""Fig. 9 pieces: ellipse outlines, topology layout, the rendered PNG."""

from __future__ import annotations

from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pytest
import torch

from mind.data.features import FeatureConfig
from mind.data.synthetic import generate_scenario
from mind.model.network import NetworkConfig, ScenePredictor
from mind.tree import (
    ScenarioTree,
    build_tree,
    root_observation_from_scenario,
    tree_preset,
)
from mind.viz.trees import (
    TreeFigureStyle,
    drawn_leaves,
    ellipse_polygons,
    render_fig9,
    scenario_colours,
    tree_layout,
)


def test_two_sigma_ellipse_of_a_rotated_gaussian() -> None:
    theta = 0.7
    rot = np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])
    cov = rot @ np.diag([9.0, 1.0]) @ rot.T  # sigma 3 along theta, 1 across
    poly = ellipse_polygons(np.array([[10.0, -2.0]]), cov[None], scale=2.0, points=360)[0]
    local = (poly - [10.0, -2.0]) @ rot  # into the principal frame
    assert np.abs(local[:, 0]).max() == pytest.approx(6.0, rel=1e-3)
    assert np.abs(local[:, 1]).max() == pytest.approx(2.0, rel=1e-3)
    # every vertex lies on the 2-sigma contour: Mahalanobis distance 2
    d = np.einsum("pi,ij,pj->p", poly - [10.0, -2.0], np.linalg.inv(cov), poly - [10.0, -2.0])
    np.testing.assert_allclose(np.sqrt(d), 2.0, rtol=1e-9)


def _hand_tree() -> ScenarioTree:
    """root -> {1, 2}; 1 -> {3, 4}; 2 is a leaf (t_end 6 s); 3, 4 end at 6 s."""
    parent = np.array([-1, 0, 0, 1, 1])
    n, a, s = 5, 2, 4
    return ScenarioTree(
        parent=parent,
        depth=np.array([0, 1, 1, 2, 2]),
        t_start=np.array([0, 0, 0, 30, 30]),
        t_end=np.array([0, 30, 60, 60, 60]),
        prob=np.array([1.0, 0.7, 0.3, 0.4, 0.3]),
        means=np.zeros((n, a, s, 2), dtype=np.float32),
        covs=np.broadcast_to(np.eye(2, dtype=np.float32), (n, a, s, 2, 2)).copy(),
        mode=np.array([-1, 0, 1, 0, 1]),
        root_pose=np.zeros((a, 3)),
        agent_mask=np.ones(a, dtype=bool),
        agent_track_index=np.arange(a),
        origin=np.zeros(3),
    )


def test_tree_layout_depth_first_with_parents_at_their_leaves_mean() -> None:
    tree = _hand_tree()
    x, y = tree_layout(tree)
    np.testing.assert_allclose(x, [0.0, 3.0, 6.0, 6.0, 6.0])
    np.testing.assert_allclose(y[[3, 4, 2]], [0.0, 1.0, 2.0])  # leaves in depth-first order
    assert y[1] == pytest.approx(0.5) and y[0] == pytest.approx(1.0)  # root: mean over its 3 leaves
    np.testing.assert_array_equal(drawn_leaves(tree, 2), [3, 2])  # most probable leaves first
    colours = scenario_colours(6)
    assert colours.shape == (6, 4) and len({tuple(c) for c in np.round(colours, 3)}) == 6


@pytest.fixture(scope="module")
def trees():
    torch.manual_seed(0)
    net = ScenePredictor(NetworkConfig(d_model=16, d_edge=8, num_heads=2, num_fusion_layers=1, d_ffn=32,
                                       num_neighbors=0, num_modes=3, agent_channels=(8, 16),
                                       lane_hidden=16)).eval()
    scenario = generate_scenario("intersection", 2_000_000)
    root = root_observation_from_scenario(scenario, FeatureConfig(max_agents=16, max_lanes=64))
    cfgs = {
        "ss": tree_preset("ss", horizon_steps=30),
        "aime": tree_preset("aime", horizon_steps=30, beta=2.0, max_depth=2),
        "bf_srch": tree_preset("bf_srch", horizon_steps=30, max_depth=2),
    }
    return scenario, {name: build_tree(net, root, cfg).tree for name, cfg in cfgs.items()}


def test_render_fig9_writes_a_multicoloured_png(trees, tmp_path: Path) -> None:
    scenario, built = trees
    out = render_fig9(scenario, built, tmp_path / "fig" / "fig9.png", coverage={"ss": 0.5, "aime": 1.0, "bf_srch": 1.0},
                      max_scenarios=5, style=TreeFigureStyle(panel_in=3.0, dpi=70))
    assert out.is_file() and 5_000 < out.stat().st_size < 5_000_000
    img = mpimg.imread(out)[..., :3]
    colours = np.unique((img.reshape(-1, 3) * 31).round().astype(int), axis=0)
    assert len(colours) > 50  # map, histories, scenario colours, ellipses
    # scenario colours appear: strongly saturated pixels exist
    sat = img.max(axis=-1) - img.min(axis=-1)
    assert (sat > 0.5).mean() > 1e-4
    with pytest.raises(ValueError, match="no trees"):
        render_fig9(scenario, {}, tmp_path / "none.png")
