"""Closed-loop failure analysis (mind.tasks.collision_coverage): the contact, the coverage scores and a run."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from mind.sim.runner import Episode
from mind.tasks.collision_coverage import (
    Contact,
    TreeKeeper,
    episode_rows,
    first_contact,
    run,
    summarise,
    tree_coverage,
    write_analysis,
)
from mind.tree.scenario_tree import ScenarioTree

FAST = ["predictor=constant_velocity", "planner.optim.ilqr.solver.max_iterations=5", "task.num_threads=1"]


def _episode(agent_xy: list[tuple[float, float]], steps: int = 12, offset_m: float = 0.0) -> Episode:
    """Ego (row 0) driving along +x at 1 m per step from x = 0; each agent standing still."""
    n = 1 + len(agent_xy)
    ego = np.zeros((steps, 6))
    ego[:, 0] = np.arange(steps, dtype=np.float64)
    ego[:, 2] = 10.0
    pos = np.zeros((n, steps, 2))
    pos[0] = ego[:, :2]
    for i, xy in enumerate(agent_xy, start=1):
        pos[i] = xy
    return Episode(
        scenario_id="toy", steps=np.arange(steps), dt_s=0.1, ego_states=ego, controls=np.zeros((steps - 1, 2)),
        track_ids=np.array(["ego", *[f"a{i}" for i in range(1, n)]]), object_types=np.zeros(n, dtype=np.int64),
        box_sizes=np.tile([4.6, 1.9], (n, 1)), ego_index=0, ego_box_offset_m=offset_m, agent_positions=pos,
        agent_headings=np.zeros((n, steps)), agent_velocities=np.zeros((n, steps, 2)),
        agent_valid=np.ones((n, steps), dtype=bool), route=None, target_speed_mps=10.0, plans=(),
        plan_latency_s=np.zeros(0), num_fallbacks=0, seed=0,
    )


def test_first_contact_is_the_first_overlapping_box():
    # boxes of 4.6 m overlap when the centres are less than 4.6 m apart along x: the ego at x = 6 (4.5 m
    # from the car at 10.5) overlaps it, at x = 5 (5.5 m) it does not
    ep = _episode([(30.0, 0.0), (10.5, 0.0), (5.0, 10.0)])
    assert first_contact(ep) == Contact(track=2, step=6)
    # the ego box centred 1 m ahead of the state reaches it one step earlier
    assert first_contact(_episode([(10.5, 0.0)], offset_m=1.0)) == Contact(track=1, step=5)
    assert first_contact(_episode([(5.0, 10.0)])) is None


def _tree(origin: tuple[float, float, float]) -> ScenarioTree:
    """Root + two leaves of 10 steps; agent column 1 (track row 4) goes along +x at 1 m per step,
    on y = 0 in leaf 1 (p 0.7) and on y = 3 in leaf 2 (p 0.3), root scene frame."""
    steps, agents = 10, 2
    means = np.zeros((3, agents, steps, 2), dtype=np.float32)
    k = np.arange(1, steps + 1, dtype=np.float32)
    means[1, 1, :, 0] = k
    means[2, 1, :, 0] = k
    means[2, 1, :, 1] = 3.0
    return ScenarioTree(
        parent=np.array([-1, 0, 0]), depth=np.array([0, 1, 1]), t_start=np.zeros(3, dtype=np.int64),
        t_end=np.array([0, steps, steps]), prob=np.array([1.0, 0.7, 0.3]), means=means,
        covs=np.tile(np.eye(2, dtype=np.float32), (3, agents, steps, 1, 1)), mode=np.array([-1, 0, 1]),
        root_pose=np.zeros((agents, 3)), agent_mask=np.ones(agents, dtype=bool), agent_track_index=np.array([0, 4]),
        origin=np.asarray(origin, dtype=np.float64),
    )


def test_tree_coverage_scores_the_leaves_in_the_map_frame():
    origin = (10.0, 5.0, math.pi / 2)  # root frame (x, y) -> map (10 - y, 5 + x)
    path = np.stack([np.full(10, 10.0), 5.0 + np.arange(1, 11)], -1)  # leaf 1 exactly
    cov = tree_coverage(_tree(origin), track_row=4, path_xy=path, radius_m=2.0)
    assert cov.leaves == 2 and cov.min_ade_m == pytest.approx(0.0, abs=1e-5)
    assert cov.prob_ade_m == pytest.approx(0.3 * 3.0, abs=1e-5) and cov.prob_within == pytest.approx(0.7)
    # a path half-way between the leaves: 1.5 m from each, both within 2 m, neither within 1 m
    mid = path + np.array([-1.5, 0.0])
    assert tree_coverage(_tree(origin), 4, mid, 2.0).prob_within == pytest.approx(1.0)
    assert tree_coverage(_tree(origin), 4, mid, 1.0).prob_within == 0.0
    # a shorter path scores only its steps; an agent not in the tree is not scored
    assert tree_coverage(_tree(origin), 4, path[:3], 2.0).min_ade_m == pytest.approx(0.0, abs=1e-5)
    assert tree_coverage(_tree(origin), 7, path, 2.0) is None


def test_summarise_means_per_planner():
    rows = pd.DataFrame([
        {"planner": "aime", "min_ade_m": 1.0, "prob_ade_m": 2.0, "prob_within": 0.0, "leaves": 10},
        {"planner": "aime", "min_ade_m": 3.0, "prob_ade_m": 4.0, "prob_within": 1.0, "leaves": 20},
        {"planner": "nn_cp", "min_ade_m": 0.5, "prob_ade_m": 1.0, "prob_within": 0.5, "leaves": 6},
    ])
    out = summarise(rows).set_index("planner")
    assert out.loc["aime", "cycles"] == 2 and out.loc["aime", "min_ade_m"] == 2.0 and out.loc["aime", "leaves"] == 15
    assert out.loc["nn_cp", "prob_within"] == 0.5
    assert summarise(pd.DataFrame()).empty


def test_run_writes_the_analysis(tmp_path):
    out = tmp_path / "analysis"
    frame = run(["planner=nn_cp", "data=synthetic", "scenario=3", "sim.synthetic.config.episode_length_s=5.4", *FAST],
                reference="ss", seconds=3.0, every=5, radius_m=2.0, out_dir=out)
    episodes = pd.read_csv(out / "episodes.csv")
    assert list(episodes["seed"]) == [3]
    assert (out / "summary.md").read_text().startswith("# What the scenario trees knew")
    # cycles are scored only for an episode with a contact, for both planners
    assert bool(episodes["collision"].iloc[0]) == (len(frame) > 0)
    if len(frame):
        assert set(frame["planner"]) == {"nn_cp", "ss"}
        assert frame["executed_prob_within"].between(0.0, 1.0).all() and (frame["policies"] >= 1).all()


def test_write_analysis_tables_the_means(tmp_path):
    cycles = pd.DataFrame([
        {"planner": "aime", "min_ade_m": 1.0, "prob_ade_m": 2.0, "prob_within": 0.25, "leaves": 10},
        {"planner": "nn_cp", "min_ade_m": 0.5, "prob_ade_m": 1.0, "prob_within": 0.5, "leaves": 6},
    ])
    episodes = pd.DataFrame([{"seed": 1, "collision": True}, {"seed": 2, "collision": False}])
    write_analysis(tmp_path, cycles, episodes, "aime", "python -m mind.tasks.collision_coverage x", 3.0, 5, 2.0)
    text = (tmp_path / "summary.md").read_text()
    assert "episodes: 2, with a collision: 1" in text
    assert "| aime | 1 | 1.0 | 2.0 | 0.25 | 10.0 |" in text and "| nn_cp | 1 | 0.5 | 1.0 | 0.5 | 6.0 |" in text
    assert pd.read_csv(tmp_path / "collisions.csv").shape == (2, 5)


def test_episode_rows_score_the_executed_policy_on_its_own():
    # the ego reaches the standing car at step 6; policy 0 (p 0.7) has the car where it stands, policy 1 (p 0.3) 5 m aside
    ep = _episode([(10.5, 0.0)])
    tree = _tree((0.0, 0.0, 0.0))
    means = tree.means.copy()
    means[1, 1] = (10.5, 0.0)
    means[2, 1] = (10.5, 5.0)
    tree = ScenarioTree(**{**tree.__dict__, "means": means, "agent_track_index": np.array([0, 1])})
    for executed, expected in ((0, 1.0), (1, 0.0)):
        keeper = TreeKeeper(planner=None)
        keeper.trees = [(tree, executed)] * 12
        contact, rows = episode_rows(ep, keeper, ep.track_ids, seconds=3.0, every=5, radius_m=2.0, names=("aime", None))
        assert contact == Contact(track=1, step=6)
        assert [r["cycle"] for r in rows] == [0, 5] and {r["planner"] for r in rows} == {"aime"}
        assert all(r["prob_within"] == pytest.approx(0.7) and r["policies"] == 2 for r in rows)
        assert all(r["executed_prob_within"] == pytest.approx(expected) for r in rows)
