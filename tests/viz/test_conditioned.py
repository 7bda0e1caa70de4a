"""Fig. 8: the routes of a synthetic fork, the conditioned predictions, the PNG and the CLI."""

from __future__ import annotations

from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pytest
import torch
from hydra.utils import instantiate

from mind.data.features.command_routes import command_routes
from mind.types import wrap_angle
from mind.viz.conditioned import ConditionedStyle, find_fork_scenario, main, predict_conditioned, render_fig8


def test_routes_of_a_synthetic_intersection_turn_the_right_way() -> None:
    scenario = find_fork_scenario("intersection", 2_000_000)
    ego, cur = scenario.ego_index, scenario.current_step
    heading = scenario.tracks.headings[ego, cur]
    routes = command_routes(scenario)

    def final_turn(route: np.ndarray) -> float:
        d = route[-1] - route[-3]
        return float(wrap_angle(np.arctan2(d[1], d[0]) - heading))

    assert final_turn(routes["left"]) > 1.0
    assert abs(final_turn(routes["straight"])) < 0.5
    assert final_turn(routes["right"]) < -1.0


@pytest.fixture(scope="module")
def tiny_predictor():
    import sys

    from mind.report.records import REPO_ROOT

    sys.path.insert(0, str(REPO_ROOT / "tests" / "model"))
    from model_configs import tiny_net

    torch.manual_seed(0)
    cfg = tiny_net()
    return instantiate(cfg).eval(), cfg


def test_conditioned_predictions_differ_by_command_and_render(tiny_predictor, tmp_path: Path) -> None:
    net, _ = tiny_predictor
    scenario = find_fork_scenario("intersection", 2_000_000)
    routes = command_routes(scenario)
    pred = predict_conditioned(net, scenario, routes)
    assert pred.commands == ("left", "straight", "right")
    k = net.config.num_modes
    assert pred.means.shape[:2] == (3, k) and pred.probs.shape == (3, k)
    np.testing.assert_allclose(pred.probs.sum(-1), 1.0, rtol=1e-5)
    # the route enters the ego's decoder only: the ego's predictions change with the command
    assert np.abs(pred.means[0, :, 0] - pred.means[2, :, 0]).max() > 1e-4
    # current positions are in the map frame: the ego's first predicted step is near its position
    ego_now = scenario.tracks.positions[scenario.ego_index, scenario.current_step]
    assert np.linalg.norm(pred.means[0, :, 0, 0] - ego_now, axis=-1).max() < 10.0
    out = render_fig8(net, scenario, tmp_path / "fig8.png", style=ConditionedStyle(panel_in=3.0, dpi=70))
    img = mpimg.imread(out)[..., :3]
    assert out.stat().st_size > 5_000
    assert len(np.unique((img.reshape(-1, 3) * 31).round().astype(int), axis=0)) > 50


def test_cli_writes_the_figure(tiny_predictor, tmp_path: Path) -> None:
    net, cfg = tiny_predictor
    ckpt = tmp_path / "tiny.ckpt"
    torch.save({"state_dict": {f"net.{k}": v for k, v in net.state_dict().items()}, "hyper_parameters": {"net": cfg}}, ckpt)
    out = main([f"ckpt_path={ckpt}", f"out={tmp_path / 'cli' / 'fig8.png'}"])
    assert out.is_file() and out.stat().st_size > 10_000
    with pytest.raises(SystemExit, match="bad arguments"):
        main([f"out={tmp_path / 'x.png'}"])  # ckpt_path missing
