"""Fuzz of the closed-loop planners: damaged observations give bounded controls and flagged plans.

Every planner (as the closed-loop task builds it: tree source + contingency planner + emergency
guard) plans on 200 seeded observations made from synthetic scenes and damaged in one of several
ways: non-finite agent states (current or history), an agent box on the ego, extreme speeds, an
empty scene, degenerate routes, far-away agents. Each answer must be a finite control within the
simulator's actuation bounds, and every plan made from damaged agent data must say so
(:attr:`mind.sim.env.PlanOutput.warnings`).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch

from mind.core.geometry import Route, boxes_overlap
from mind.core.interfaces import Observation
from mind.core.state import S, U
from mind.data.scenario import Tracks
from mind.data.synthetic import generate_scenario
from mind.model.network import ScenePredictor
from mind.model.outputs import JointPrediction
from mind.planning.reward import load_planner_config
from mind.planning.safety import EmergencyBrakeConfig, EmergencyBrakeGuard
from mind.sim.agent_config import AgentsConfig
from mind.sim.env import SimConfig, SimEnv
from mind.types import box_sizes
from tests.planning.test_planners import make_planner

SIM = SimConfig(handover_time_s=4.9, episode_length_s=10.9, ego_box_offset_m=0.0)
NUM_OBSERVATIONS = 200
DAMAGE = ("nan_current", "inf_history", "nan_many", "on_ego", "extreme_speed", "empty", "route", "far_agent")
NON_FINITE = {"nan_current", "inf_history", "nan_many"}


@pytest.fixture(scope="module")
def fast_optim():
    return load_planner_config(overrides=["ilqr.solver.max_iterations=3"])


@pytest.fixture(scope="module")
def base_observations() -> list[Observation]:
    out = []
    for k, kind in enumerate(("intersection", "street", "highway")):
        env = SimEnv(generate_scenario(kind, 31 + k), SIM, AgentsConfig())
        out.append(env.observe(env.reset()))
    return out


def _with_tracks(obs: Observation, **fields) -> Observation:
    return replace(obs, scenario=obs.scenario.replace(tracks=replace(obs.scenario.tracks, **fields)))


def damage(obs: Observation, kind: str, rng: np.random.Generator) -> Observation:
    """``obs`` damaged one way (module docstring); seeded by ``rng``."""
    sc = obs.scenario
    t = sc.tracks
    cur, e = sc.current_step, sc.ego_index
    others = np.flatnonzero(t.valid[:, cur] & (np.arange(t.num_agents) != e))
    bad_value = rng.choice([np.nan, np.inf, -np.inf])
    if kind in NON_FINITE:
        fields = {"positions": t.positions.copy(), "headings": t.headings.copy(), "velocities": t.velocities.copy()}
        n_bad = 1 if kind != "nan_many" else int(rng.integers(2, max(3, len(others))))
        for a in rng.choice(others, size=min(n_bad, len(others)), replace=False):
            name = str(rng.choice(list(fields)))
            seen = np.flatnonzero(t.valid[a])  # a logged step (an invalid one carries no data)
            step = cur if kind == "nan_current" else int(rng.choice(seen))
            if kind == "inf_history":
                step = int(rng.choice(seen[seen < cur])) if (seen < cur).any() else cur
            fields[name][a, step] = bad_value if kind == "inf_history" else np.nan
        return _with_tracks(obs, **fields)
    if kind == "on_ego":
        d = np.linalg.norm(t.positions[others, cur] - obs.ego_state[[S.X, S.Y]], axis=-1)
        a = others[np.argmin(d)]
        pos, head = t.positions.copy(), t.headings.copy()
        pos[a, cur] = obs.ego_state[[S.X, S.Y]] + rng.normal(0.0, 0.3, 2) * (rng.random() < 0.5)
        head[a, cur] = obs.ego_state[S.YAW] + rng.uniform(-np.pi, np.pi) * (rng.random() < 0.5)
        return _with_tracks(obs, positions=pos, headings=head)
    if kind == "extreme_speed":
        vel = t.velocities.copy()
        a = rng.choice(others, size=min(3, len(others)), replace=False)
        vel[a, cur] = rng.uniform(-300.0, 300.0, (len(a), 2))
        ego = obs.ego_state.copy()
        ego[S.V] = rng.choice([0.0, SIM.max_speed_mps])
        return replace(_with_tracks(obs, velocities=vel), ego_state=ego)
    if kind == "empty":
        keep = np.array([e])
        tr = Tracks(track_ids=t.track_ids[keep], object_types=t.object_types[keep], categories=t.categories[keep],
                    positions=t.positions[keep], headings=t.headings[keep], velocities=t.velocities[keep],
                    valid=t.valid[keep])
        return replace(obs, scenario=sc.replace(tracks=tr, ego_index=0, focal_index=0))
    if kind == "route":
        xy, yaw = obs.ego_state[[S.X, S.Y]], obs.ego_state[S.YAW]
        ahead = np.array([np.cos(yaw), np.sin(yaw)])
        choice = int(rng.integers(0, 4))
        if choice == 0:  # a 2-point route of 5 cm under the ego
            pts = np.stack([xy, xy + 0.05 * ahead])
        elif choice == 1:  # a route 1 km away
            pts = np.stack([xy + 1000.0, xy + 1000.0 + 50.0 * ahead])
        elif choice == 2:  # a route pointing backwards
            pts = np.stack([xy, xy - 80.0 * ahead])
        else:  # a hairpin
            side = np.array([-ahead[1], ahead[0]])
            pts = np.stack([xy, xy + 20.0 * ahead, xy + 20.0 * ahead + 3.0 * side, xy + 3.0 * side])
        return replace(obs, route=Route.from_points(pts))
    # far_agent: one agent 10 km away
    pos = t.positions.copy()
    pos[rng.choice(others), cur] += 1e4
    return _with_tracks(obs, positions=pos)


def touches_ego(obs: Observation) -> bool:
    """Whether a valid agent's box overlaps the ego's 4.6 x 1.9 m box (centred on its state) now."""
    t, cur, e = obs.scenario.tracks, obs.scenario.current_step, obs.scenario.ego_index
    rows = np.flatnonzero(t.valid[:, cur] & (np.arange(t.num_agents) != e))
    ego = obs.ego_state
    return bool(boxes_overlap(ego[None, [S.X, S.Y]], ego[None, S.YAW], np.array([[4.6, 1.9]]), t.positions[rows, cur],
                              t.headings[rows, cur], box_sizes(t.object_types[rows])).any())


@pytest.mark.parametrize("name", ["aime", "nn_cp", "mb_cp", "bf_srch"])
def test_planners_survive_damaged_observations(name, tiny_net, fast_optim, base_observations):
    planner = EmergencyBrakeGuard(make_planner(name, tiny_net, fast_optim), EmergencyBrakeConfig())
    rng = np.random.default_rng(17)
    kinds = []
    for i in range(NUM_OBSERVATIONS):
        kind = DAMAGE[i % len(DAMAGE)]
        obs = damage(base_observations[i % len(base_observations)], kind, rng)
        planner.reset()
        out = planner.plan(obs)
        u = np.asarray(out.control)
        assert u.shape == (2,) and np.all(np.isfinite(u)), (i, kind, u)
        assert abs(u[U.JERK]) <= SIM.max_jerk_mps3 + 1e-9, (i, kind, u)
        assert abs(u[U.STEER_RATE]) <= SIM.max_steer_rate_radps + 1e-9, (i, kind, u)
        assert out.trajectory is None or np.all(np.isfinite(out.trajectory)), (i, kind)
        if kind in NON_FINITE:  # damaged agent data: the plan says what it masked or dropped
            assert any("non-finite" in w for w in out.warnings), (i, kind, out.warnings)
        if kind == "on_ego" and touches_ego(obs):
            assert any("overlap the ego" in w for w in out.warnings), (i, kind, out.warnings)
        if out.fallback:
            assert out.flagged
        kinds.append(kind)
    assert len(kinds) == NUM_OBSERVATIONS and set(kinds) == set(DAMAGE)


def _nearest_others(obs: Observation) -> np.ndarray:
    t, cur, e = obs.scenario.tracks, obs.scenario.current_step, obs.scenario.ego_index
    others = np.flatnonzero(t.valid[:, cur] & (np.arange(t.num_agents) != e))
    d = np.linalg.norm(t.positions[others, cur] - obs.ego_state[[S.X, S.Y]], axis=-1)
    return others[np.argsort(d)]


@pytest.mark.parametrize("name", ["aime", "nn_cp", "mb_cp"])
@pytest.mark.parametrize("where", ["current", "history"])
def test_one_non_finite_agent_leaves_the_others_in_the_plan(name, where, tiny_net, fast_optim, base_observations):
    """One agent with a ``nan`` state: the plan is the one made without that agent's bad data, with
    every other agent still in the iLQR problem (never a plan that ignores the road)."""
    obs = base_observations[0]
    t, cur = obs.scenario.tracks, obs.scenario.current_step
    a = int(_nearest_others(obs)[0])
    pos = t.positions.copy()
    valid = t.valid.copy()
    if where == "current":
        pos[a, cur] = np.nan
        valid[a] = False  # the reference: the agent is not there at all
    else:
        step = int(np.flatnonzero(t.valid[a, :cur])[-1])
        pos[a, step] = np.nan
        valid[a, step] = False  # the reference: that one step is missing
    damaged = _with_tracks(obs, positions=pos)
    reference = _with_tracks(obs, valid=valid)
    planner = make_planner(name, tiny_net, fast_optim)
    planner.reset()
    ref = planner.plan(reference)
    n_ref = planner.last.policies.problem.agent_mean.shape[1]
    planner.reset()
    out = planner.plan(damaged)
    assert not out.fallback and any("non-finite" in w for w in out.warnings)
    assert planner.last.policies.problem.agent_mean.shape[1] == n_ref > 0
    np.testing.assert_allclose(out.control, ref.control, rtol=1e-9, atol=1e-9)


class _NaNPredictor(torch.nn.Module):
    """The tiny network with every predicted mean replaced by ``nan`` (a broken predictor)."""

    def __init__(self, net: ScenePredictor) -> None:
        super().__init__()
        self.net = net

    def forward(self, inputs, use_route: bool = True, num_steps: int | None = None) -> JointPrediction:
        p = self.net(inputs, use_route, num_steps=num_steps)
        return JointPrediction(means=torch.full_like(p.means, float("nan")), covs=p.covs, logits=p.logits)


@pytest.mark.parametrize("name", ["aime", "nn_cp"])
def test_non_finite_tree_gives_the_flagged_braking_fallback(name, tiny_net, fast_optim, base_observations):
    obs = base_observations[0]
    planner = make_planner(name, _NaNPredictor(tiny_net).eval(), fast_optim)
    out = planner.plan(obs)
    assert out.fallback and out.flagged and any("non-finite scenario tree" in w for w in out.warnings)
    traj = out.trajectory
    assert np.all(np.isfinite(traj)) and np.all(np.isfinite(out.control))
    # braking along the current heading: speed falls monotonically to a stop, no steering away
    assert np.all(np.diff(traj[:, S.V]) <= 1e-9) and traj[-1, S.V] < traj[0, S.V]
    np.testing.assert_allclose(traj[1:, S.YAW], obs.ego_state[S.YAW], atol=1e-9)
    assert planner.memory.warm_controls is None


@pytest.mark.parametrize("name", ["aime", "nn_cp", "mb_cp"])
def test_agent_on_the_ego_gives_a_bounded_flagged_control(name, tiny_net, fast_optim, base_observations):
    for obs in base_observations:
        t, cur = obs.scenario.tracks, obs.scenario.current_step
        a = int(_nearest_others(obs)[0])
        pos, head = t.positions.copy(), t.headings.copy()
        pos[a, cur] = obs.ego_state[[S.X, S.Y]]
        head[a, cur] = obs.ego_state[S.YAW]
        planner = make_planner(name, tiny_net, fast_optim)
        out = planner.plan(_with_tracks(obs, positions=pos, headings=head))
        assert abs(out.control[U.JERK]) <= SIM.max_jerk_mps3 and abs(out.control[U.STEER_RATE]) <= SIM.max_steer_rate_radps
        assert out.flagged and any("overlap the ego" in w for w in out.warnings)
