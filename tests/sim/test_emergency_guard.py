"""Emergency braking guard (mind/planning/safety.py): contact times, braking along a path, closed loop."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hydra.utils import instantiate

from mind.core.interfaces import Observation, PlanOutput
from mind.core.state import S
from mind.metrics.driving import episode_metrics
from mind.planning.safety import EmergencyBrakeConfig, EmergencyBrakeGuard, braked_along, first_contact_time
from mind.sim import SimConfig, run_episode
from mind.sim.agent_config import AgentsConfig
from tests.sim.conftest import make_scenario

CAR = np.array([4.6, 1.9])


class Cruise:
    """Holds its speed and heading; its plan is the straight constant-speed line (5 s, 0.2 s steps)."""

    def __init__(self) -> None:
        self.resets = 0

    def reset(self) -> None:
        self.resets += 1

    def plan(self, obs: Observation) -> PlanOutput:
        x = obs.ego_state
        t = np.arange(26) * 0.2
        traj = np.repeat(x[None], len(t), 0)
        u = np.array([math.cos(x[S.YAW]), math.sin(x[S.YAW])])
        traj[:, [S.X, S.Y]] = x[[S.X, S.Y]] + (x[S.V] * t)[:, None] * u
        traj[:, S.ACC] = 0.0
        return PlanOutput(control=np.array([-x[S.ACC] / 0.1, 0.0]), trajectory=traj)


def test_first_contact_time_head_on_and_parallel() -> None:
    t = np.round(np.arange(1, 31) * 0.1, 10)
    ego = np.zeros((len(t), 2))  # standing still at the origin, facing east
    head_on = first_contact_time(ego, np.zeros(len(t)), t, CAR, np.array([[20.0, 0.0]]), np.array([[-10.0, 0.0]]),
                                 np.array([math.pi]), CAR[None])
    # boxes touch when the centres are 4.6 m apart: (20 - 4.6) / 10 = 1.54 s -> first sample 1.6 s
    assert head_on == pytest.approx(1.6)
    beside = first_contact_time(ego, np.zeros(len(t)), t, CAR, np.array([[20.0, 3.5]]), np.array([[-10.0, 0.0]]),
                                np.array([math.pi]), CAR[None])
    assert beside == math.inf  # passes in the next lane
    assert first_contact_time(ego, np.zeros(len(t)), t, CAR, np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0),
                              np.zeros((0, 2))) == math.inf


def test_braked_along_straight_and_curved_paths() -> None:
    times = np.array([0.0, 0.5, 1.0, 2.0])
    line = np.stack([np.linspace(0, 10, 11), np.zeros(11)], -1)
    xy, yaw = braked_along(line, np.zeros(11), 6.0, 6.0, times)
    np.testing.assert_allclose(xy[:, 0], [0.0, 6 * 0.5 - 3 * 0.25, 3.0, 3.0])  # stops after v^2 / 2a = 3 m
    np.testing.assert_allclose(xy[:, 1], 0.0)
    # a quarter circle of radius 10: the poses lie on it at the travelled arc length, tangent to it
    phi = np.linspace(0, math.pi / 2, 200)
    arc = np.stack([10 * np.sin(phi), 10 - 10 * np.cos(phi)], -1)
    xy, yaw = braked_along(arc, phi, 8.0, 2.0, np.array([1.0, 2.0]))
    s = np.array([8 - 1.0, 16 - 4.0])
    np.testing.assert_allclose(np.linalg.norm(xy - [0.0, 10.0], axis=-1), 10.0, atol=2e-3)
    np.testing.assert_allclose(yaw, s / 10.0, atol=2e-3)


def _episode(planner, **scenario):
    sc = make_scenario(**scenario)
    return run_episode(sc, planner, SimConfig(handover_time_s=1.0, episode_length_s=6.0, ego_box_offset_m=0.0),
                       AgentsConfig())


def test_guard_stops_the_ego_before_a_stopped_car() -> None:
    bare = _episode(Cruise(), ego_speed=8.0, leader_gap=45.0, leader_speed=0.0)
    m_bare = episode_metrics(bare)
    assert m_bare.collision  # cruising at 8 m/s into the stopped car
    guard = EmergencyBrakeGuard(Cruise(), EmergencyBrakeConfig())
    safe = _episode(guard, ego_speed=8.0, leader_gap=45.0, leader_speed=0.0)
    m = episode_metrics(safe)
    assert not m.collision and m.min_distance_m > 0.5
    # the guard intervenes only while contact is imminent: the cruise planner then creeps on slowly
    assert safe.ego_states[-1, S.V] < 2.0
    assert m.num_emergency_brakes > 0 and m.num_emergency_brakes == sum(p.emergency_brake for p in safe.plans)
    # it braked only once contact was within the horizon: the first trigger comes after 1 s of cruising
    first = next(k for k, p in enumerate(safe.plans) if p.emergency_brake)
    np.testing.assert_array_equal(safe.ego_states[: first + 1], bare.ego_states[: first + 1])
    assert first > 5
    assert m.max_abs_acc_mps2 <= 6.0 + 1e-9


def test_guard_leaves_a_free_road_alone() -> None:
    bare = _episode(Cruise(), ego_speed=4.0, leader_gap=80.0, leader_speed=4.0)
    safe = _episode(EmergencyBrakeGuard(Cruise(), EmergencyBrakeConfig()), ego_speed=4.0, leader_gap=80.0, leader_speed=4.0)
    assert episode_metrics(safe).num_emergency_brakes == 0
    np.testing.assert_array_equal(safe.ego_states, bare.ego_states)


def test_guard_does_not_brake_when_braking_does_not_help() -> None:
    """A car closing in from behind on a standing ego: braking changes nothing, the plan is kept."""
    guard = EmergencyBrakeGuard(Cruise(), EmergencyBrakeConfig())
    ep = _episode(guard, ego_speed=0.0, leader_gap=80.0, follower_gap=12.0, follower_speed=10.0)
    assert episode_metrics(ep).num_emergency_brakes == 0


def test_guard_config_validation_and_planner_factory() -> None:
    from mind.tasks.closed_loop import compose_closed_loop, planner_factory

    for key, value in (("horizon_s", 0.0), ("decel_mps2", -1.0), ("margin_m", -0.1), ("enabled", 1)):
        with pytest.raises(ValueError, match=f"guard.{key}"):
            EmergencyBrakeConfig(**{key: value})
    cfg = compose_closed_loop(["planner=mb_cp_guard", "data=synthetic", "scenario=3"])
    guard_cfg = instantiate(cfg.planner.guard)
    assert guard_cfg.trajectory_dt_s == cfg.planner.optim.ilqr.dynamics.dt_s  # interpolated from the optimiser
    suite = instantiate(cfg.sim["av2"])
    planner = planner_factory(cfg, lambda: None, suite.config.ego_box_offset_m)()
    assert isinstance(planner, EmergencyBrakeGuard) and planner.config.ego_offset_m == suite.config.ego_box_offset_m
    assert planner.contingency.config.ilqr.costs.ego_offset_m == suite.config.ego_box_offset_m  # inner planner reached
    for off in (compose_closed_loop(["planner=mb_cp_guard", "data=synthetic", "scenario=3", "planner.guard.enabled=false"]),
                compose_closed_loop(["planner=mb_cp", "data=synthetic", "scenario=3"])):  # the paper's: no guard
        bare = planner_factory(off, lambda: None, suite.config.ego_box_offset_m)()
        assert not isinstance(bare, EmergencyBrakeGuard) and type(bare).__name__ == "ModelBasedPlanner"
