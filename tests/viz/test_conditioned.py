"""Fig. 8 pieces: current lane, left / straight / right routes from the lane graph, the PNG and the CLI."""

from __future__ import annotations

from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pytest
import torch
from hydra.utils import instantiate

from mind.data.scenario import LaneGraph, Polylines
from mind.data.synthetic import generate_scenario
from mind.types import wrap_angle
from mind.viz.conditioned import (
    ConditionedStyle,
    command_routes,
    current_lane,
    find_fork_scenario,
    lane_heading_change,
    main,
    predict_conditioned,
    render_fig8,
)


def _arc(start: np.ndarray, heading: float, turn: float, length: float, n: int = 12) -> np.ndarray:
    """Points of a constant-curvature arc turning by ``turn`` rad over ``length`` m."""
    s = np.linspace(0.0, length, n)
    h = heading + turn * s / length
    step = np.diff(s, prepend=0.0)
    return start + np.cumsum(np.stack([np.cos(h) * step, np.sin(h) * step], -1), axis=0)


def _junction(approach_only: bool = False) -> LaneGraph:
    """Lane 0 drives +x from (-40, 0) to (0, 0); successors 1 (left turn), 2 (straight), 3 (right turn)."""
    approach = np.stack([np.linspace(-40.0, 0.0, 9), np.zeros(9)], -1)
    left = _arc(np.zeros(2), 0.0, np.pi / 2, 20.0)
    straight = _arc(np.zeros(2), 0.0, 0.0, 20.0)
    right = _arc(np.zeros(2), 0.0, -np.pi / 2, 15.0)
    lines = [approach] if approach_only else [approach, left, straight, right]
    n = len(lines)
    edges = np.zeros((0, 2), dtype=np.int64) if approach_only else np.array([[0, 3], [0, 1], [0, 2]])
    return LaneGraph(
        lane_ids=np.arange(10, 10 + n, dtype=np.int64),
        centerlines=Polylines.from_list(lines),
        left_boundaries=Polylines.from_list(lines),
        right_boundaries=Polylines.from_list(lines),
        is_intersection=np.arange(n) > 0,
        lane_types=np.zeros(n, dtype=np.int64),
        successors=edges.astype(np.int64),  # not sorted by turn: the order must not matter
        predecessors=edges[:, ::-1].astype(np.int64),
        left_neighbors=np.full(n, -1),
        right_neighbors=np.full(n, -1),
        left_mark_types=np.array(["NONE"] * n),
        right_mark_types=np.array(["NONE"] * n),
    )


def test_heading_change_and_current_lane_on_a_constructed_junction() -> None:
    lanes = _junction()
    np.testing.assert_allclose(lane_heading_change(lanes), [0.0, np.pi / 2, 0.0, -np.pi / 2], atol=0.2)
    assert current_lane(lanes, np.array([-22.0, 0.5]), 0.0) == (0, 3)
    # near the end of the left turn, heading north: the left-turn lane, not the nearby straight one
    end_left = lanes.centerlines[1][-2]
    assert current_lane(lanes, end_left + [0.5, 0.0], np.pi / 2)[0] == 1
    # a lane running the other way never matches
    with pytest.raises(ValueError, match="direction"):
        current_lane(_junction(approach_only=True), np.array([-22.0, 0.5]), np.pi)


def test_routes_on_the_constructed_junction() -> None:
    base = generate_scenario("intersection", 2_000_001)
    t = base.tracks
    ego, cur = base.ego_index, base.current_step
    positions, headings = t.positions.copy(), t.headings.copy()
    positions[ego, cur], headings[ego, cur] = (-30.0, 0.2), 0.0
    scenario = base.replace(
        tracks=type(t)(t.track_ids, t.object_types, t.categories, positions, headings, t.velocities, t.valid),
        map=base.map.__class__(lanes=_junction(), crosswalks=base.map.crosswalks),
    )
    routes = command_routes(scenario)
    np.testing.assert_allclose(routes["left"][-1], _junction().centerlines[1][-1])
    np.testing.assert_allclose(routes["straight"][-1], _junction().centerlines[2][-1])
    np.testing.assert_allclose(routes["right"][-1], _junction().centerlines[3][-1])
    for route in routes.values():
        np.testing.assert_allclose(route[0], [-30.0, 0.2])  # starts at the ego
        assert np.all(np.linalg.norm(np.diff(route, axis=0), axis=-1) > 0)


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
