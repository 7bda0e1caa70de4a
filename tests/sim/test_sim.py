"""Closed-loop simulator: replay exactness, determinism, ego kinematics, reactive and scripted agents."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate

from mind.core.interfaces import Observation, Planner, PlanOutput
from mind.core.state import S
from mind.sim import AgentsConfig, AgentSpec, IDMConfig, SimConfig, SimEnv, run_episode
from mind.tasks.suite import SimSuite
from tests.sim.conftest import make_scenario

CONF_DIR = Path(__file__).resolve().parents[2] / "conf"
DEMO_SPEEDS = {
    "24520ce8-038f-4e5e-a455-8c06877504ab": 4.0,
    "f4eaa49a-74a1-4829-81b2-052a650878c3": 8.0,
    "08a8b0c9-f93f-4ade-bcaa-e5348aeca381": 8.0,
    "624a047f-598b-4d2f-ba4b-27e6699896dc": 8.0,
}


class ConstantControl:
    """Applies one fixed control every cycle (satisfies the Planner protocol)."""

    def __init__(self, jerk: float = 0.0, steer_rate: float = 0.0) -> None:
        self.control = np.array([jerk, steer_rate])
        self.seen: list[Observation] = []

    def plan(self, obs: Observation) -> PlanOutput:
        self.seen.append(obs)
        return PlanOutput(control=self.control.copy(), trajectory=np.repeat(obs.ego_state[None], 5, 0))


class Brake:
    """Drives the acceleration state to -k * v (a smooth stop)."""

    def plan(self, obs: Observation) -> PlanOutput:
        x = obs.ego_state
        return PlanOutput(control=np.array([-4.0 * (x[S.ACC] + 1.5 * x[S.V]), 0.0]))


def _load(av2_samples_dir: Path, sid: str):
    from mind.data.av2 import load_scenario

    return load_scenario(av2_samples_dir / sid)


def _assert_replay_exact(scenario, episode) -> None:
    others = np.arange(scenario.tracks.num_agents) != scenario.ego_index
    steps = episode.steps
    log_valid = scenario.tracks.valid[:, steps]
    np.testing.assert_array_equal(episode.agent_valid[others], log_valid[others])
    m = log_valid[others]
    np.testing.assert_array_equal(episode.agent_positions[others][m], scenario.tracks.positions[:, steps][others][m])
    np.testing.assert_array_equal(episode.agent_headings[others][m], scenario.tracks.headings[:, steps][others][m])
    np.testing.assert_array_equal(episode.agent_velocities[others][m], scenario.tracks.velocities[:, steps][others][m])


def test_planner_protocol() -> None:
    assert isinstance(ConstantControl(), Planner)


def test_replay_reproduces_log_handmade(handmade) -> None:
    ep = run_episode(handmade, ConstantControl(), SimConfig(), AgentsConfig())
    assert ep.steps[0] == 40 and ep.steps[-1] == 100
    _assert_replay_exact(handmade, ep)
    # the crossing car is invalid where its log is (steps >= 90)
    row = int(np.flatnonzero(handmade.tracks.track_ids == "cross")[0])
    assert not ep.agent_valid[row, ep.steps >= 90].any() and ep.agent_valid[row, ep.steps < 90].all()


def test_replay_reproduces_log_av2(av2_samples_dir) -> None:
    sc = _load(av2_samples_dir, "f4eaa49a-74a1-4829-81b2-052a650878c3")
    ep = run_episode(sc, ConstantControl(jerk=0.2), SimConfig(), AgentsConfig())
    _assert_replay_exact(sc, ep)


def test_constant_control_kinematics_handmade(handmade) -> None:
    """Zero jerk and steer rate from the logged state: a straight line at the logged speed."""
    ep = run_episode(handmade, ConstantControl(), SimConfig(target_speed_mps=6.0), AgentsConfig())
    log = handmade.tracks
    x0 = ep.ego_states[0]
    np.testing.assert_allclose(x0[[S.X, S.Y]], log.positions[0, 40])
    assert x0[S.V] == pytest.approx(6.0) and x0[S.YAW] == pytest.approx(0.0)
    t = ep.time_s - ep.time_s[0]
    np.testing.assert_allclose(ep.ego_states[:, S.X], 6.0 * t + log.positions[0, 40, 0], atol=1e-9)
    np.testing.assert_allclose(ep.ego_states[:, S.Y], 0.0, atol=1e-12)
    assert np.isfinite(ep.ego_states).all() and ep.controls.shape == (60, 2)
    # the ego row of the agents mirrors the ego state
    np.testing.assert_allclose(ep.agent_positions[0], ep.ego_states[:, :2])


def test_constant_jerk_matches_euler_substeps(handmade) -> None:
    """Constant jerk j (no bound reached): with 0.02 s Euler sub-steps a_k = j*k*h and v follows the discrete sum."""
    cfg = SimConfig()
    ep = run_episode(handmade, ConstantControl(jerk=0.5), cfg, AgentsConfig())
    h = cfg.substep_s
    k = np.arange(0, 61) * cfg.substeps
    np.testing.assert_allclose(ep.ego_states[:, S.ACC], 0.5 * h * k, atol=1e-9)
    v_expected = 6.0 + 0.5 * h * h * k * (k - 1) / 2.0  # v_k = v0 + h * sum_{i<k} a_i
    np.testing.assert_allclose(ep.ego_states[:, S.V], v_expected, atol=1e-9)


def test_ego_speed_never_negative(handmade) -> None:
    ep = run_episode(handmade, ConstantControl(jerk=-6.0), SimConfig(), AgentsConfig())
    v = ep.ego_states[:, S.V]
    assert v.min() == 0.0 and np.isfinite(ep.ego_states).all()
    stopped = v == 0.0
    assert np.all(ep.ego_states[stopped, S.ACC] >= 0.0)  # realised accel at standstill


def test_constant_control_av2(av2_samples_dir) -> None:
    sid = "08a8b0c9-f93f-4ade-bcaa-e5348aeca381"
    sc = _load(av2_samples_dir, sid)
    planner = ConstantControl(jerk=-0.5, steer_rate=0.01)
    ep = run_episode(sc, planner, SimConfig(), AgentsConfig())
    e, log = sc.ego_index, sc.tracks
    np.testing.assert_allclose(ep.ego_states[0, [S.X, S.Y]], log.positions[e, 40])
    assert ep.ego_states[0, S.YAW] == pytest.approx(log.headings[e, 40])
    assert ep.ego_states[0, S.V] == pytest.approx(np.linalg.norm(log.velocities[e, 40]))
    assert np.isfinite(ep.ego_states).all() and len(ep.plans) == 60
    # observations: 50-step history windows, current step last, ego past = log before handover
    obs = planner.seen[0]
    hist = obs.scenario.validate()
    assert hist.tracks.num_steps == 50 and hist.current_step == 49
    np.testing.assert_array_equal(hist.tracks.positions[e, -41:], log.positions[e, :41])
    assert not hist.tracks.valid[:, :9].any()  # steps before the log starts
    later = planner.seen[10].scenario
    np.testing.assert_allclose(later.tracks.positions[e, -1], ep.ego_states[10, :2])
    np.testing.assert_allclose(later.tracks.positions[e, -11:], ep.ego_states[:11, :2])


def test_route_follows_logged_future(av2_samples_dir) -> None:
    for sid in DEMO_SPEEDS:
        sc = _load(av2_samples_dir, sid)
        env = SimEnv(sc, SimConfig(), AgentsConfig())
        e = sc.ego_index
        steps = np.flatnonzero(sc.tracks.valid[e])[40:]
        s, lat = env.route.project(sc.tracks.positions[e, steps])
        assert np.median(np.abs(lat)) < 1.5, sid
        assert np.all(np.diff(s) > -0.5), sid  # progress along the route is monotone
        assert env.route.length_m > 100.0 and len(env.route.lane_indices) >= 1


def test_deterministic_for_a_seed(handmade) -> None:
    agents = AgentsConfig(default_behavior="reactive", idm=IDMConfig(param_jitter=0.2))
    cfg = SimConfig(observation_noise_m=0.3)
    runs = [run_episode(handmade, Brake(), cfg, agents, seed=s) for s in (3, 3, 4)]
    for a, b in [(runs[0], runs[1])]:
        np.testing.assert_array_equal(a.ego_states, b.ego_states)
        np.testing.assert_array_equal(a.agent_positions, b.agent_positions)
        np.testing.assert_array_equal(a.agent_valid, b.agent_valid)
    assert not np.array_equal(runs[0].agent_positions, runs[2].agent_positions)


def test_reactive_follower_stops_behind_the_ego() -> None:
    """A car approaching a braking ego from behind on its lane yields: no contact, it stops."""
    from mind.core.geometry import box_distance

    sc = make_scenario(follower_gap=30.0, follower_speed=9.0)
    ep = run_episode(sc, Brake(), SimConfig(ego_box_offset_m=0.0), AgentsConfig(default_behavior="reactive"))
    row = int(np.flatnonzero(sc.tracks.track_ids == "follow")[0])
    d = box_distance(ep.ego_states[:, :2], ep.ego_states[:, S.YAW], [4.6, 1.9], ep.agent_positions[row],
                     ep.agent_headings[row], [4.6, 1.9])
    assert d.min() > 1.0
    assert ep.ego_states[-1, S.V] < 0.05
    assert np.linalg.norm(ep.agent_velocities[row, -1]) < 0.3
    # the replayed pedestrian is untouched
    ped = int(np.flatnonzero(sc.tracks.track_ids == "ped")[0])
    np.testing.assert_array_equal(ep.agent_positions[ped], sc.tracks.positions[ped, ep.steps])


def test_reactive_leader_keeps_its_path(handmade) -> None:
    """A reactive agent with a free road follows its logged path at (up to) its logged speed."""
    ep = run_episode(handmade, Brake(), SimConfig(), AgentsConfig(default_behavior="reactive"))
    row = int(np.flatnonzero(handmade.tracks.track_ids == "lead")[0])
    np.testing.assert_allclose(ep.agent_positions[row, :, 1], 0.0, atol=1e-9)
    np.testing.assert_allclose(ep.agent_positions[row, :, 0], handmade.tracks.positions[row, ep.steps, 0], atol=1e-6)


def test_sudden_acceleration_script(handmade) -> None:
    spec = AgentSpec(track_id="lead", behavior="adversarial", script="sudden_accel", trigger_time_s=6.0,
                     accel_mps2=3.0, target_speed_mps=10.0)
    ep = run_episode(handmade, Brake(), SimConfig(), AgentsConfig(agents=(spec,)))
    row = int(np.flatnonzero(handmade.tracks.track_ids == "lead")[0])
    speed = np.linalg.norm(ep.agent_velocities[row], axis=-1)
    before = ep.steps <= 60
    np.testing.assert_allclose(speed[before], 4.0, atol=1e-6)
    # after the trigger (step 60): +0.3 m/s per step up to exactly the target speed
    after = (ep.steps > 60) & (ep.steps <= 80)
    np.testing.assert_allclose(speed[after], 4.0 + 0.3 * (ep.steps[after] - 60), atol=1e-9)
    np.testing.assert_allclose(speed[ep.steps >= 80], 10.0, atol=1e-9)
    # the other agents still replay
    _assert_replay_exact(handmade.replace(tracks=handmade.tracks.select(np.array([0, 2, 3]))),
                         replace(ep, agent_positions=ep.agent_positions[[0, 2, 3]],
                                 agent_headings=ep.agent_headings[[0, 2, 3]],
                                 agent_velocities=ep.agent_velocities[[0, 2, 3]],
                                 agent_valid=ep.agent_valid[[0, 2, 3]]))


def test_adversarial_scripts_on_av2(av2_samples_dir) -> None:
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        suite = instantiate(compose(config_name=None, overrides=["+sim=av2_adversarial"]).sim)
    sid = "24520ce8-038f-4e5e-a455-8c06877504ab"
    sc = _load(av2_samples_dir, sid)
    cfg, agents = suite.for_scenario(sid)
    ep = run_episode(sc, Brake(), cfg, agents)
    row = int(np.flatnonzero(sc.tracks.track_ids == "71849")[0])
    # logged: a left turn (heading changes by ~1.3 rad); scripted: goes straight
    log_turn = np.angle(np.exp(1j * (sc.tracks.headings[row, 100] - sc.tracks.headings[row, 40])))
    sim_turn = np.angle(np.exp(1j * (ep.agent_headings[row, -1] - ep.agent_headings[row, 0])))
    assert abs(log_turn) > 1.0 and abs(sim_turn) < 0.3
    assert np.linalg.norm(ep.agent_velocities[row], axis=-1).max() > 6.0


def test_sim_configs_compose() -> None:
    names = sorted(p.stem for p in (CONF_DIR / "sim").glob("*.yaml"))
    assert {"av2", "av2_demos", "av2_reactive", "av2_adversarial", "synthetic"} <= set(names)
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        suites = {n: instantiate(compose(config_name=None, overrides=[f"+sim={n}"]).sim) for n in names}
    assert all(isinstance(s, SimSuite) for s in suites.values())
    assert suites["av2"].config.handover_step == 40 and suites["av2"].config.final_step == 100
    demos = suites["av2_demos"]
    assert {s.scenario_id: s.target_speed_mps for s in demos.scenarios} == DEMO_SPEEDS
    cfg, _ = demos.for_scenario("24520ce8-038f-4e5e-a455-8c06877504ab")
    assert cfg.target_speed_mps == 4.0
    assert suites["av2_reactive"].agents.default_behavior.value == "reactive"


@pytest.mark.parametrize(
    ("make", "key"),
    [
        (lambda: SimConfig(substep_s=0.03), "substep_s"),
        (lambda: SimConfig(plan_rate_hz=3.0), "plan_rate_hz"),
        (lambda: SimConfig(handover_time_s=12.0), "handover_time_s"),
        (lambda: IDMConfig(time_headway_s=-1.0), "time_headway_s"),
        (lambda: AgentSpec(track_id="7", behavior="adversarial", script="teleport"), "script"),
        (lambda: AgentSpec(track_id="7", behavior="adversarial"), "adversarial"),
        (lambda: AgentsConfig(default_behavior="adversarial"), "default_behavior"),
    ],
    ids=["substep", "plan_rate", "handover", "idm", "script", "script_missing", "default"],
)
def test_bad_settings_raise_naming_the_key(make, key) -> None:
    with pytest.raises(ValueError, match=key):
        make()


def test_bad_planner_output_raises(handmade) -> None:
    class NaNPlanner:
        def plan(self, obs):
            return PlanOutput(control=np.array([np.nan, 0.0]))

    with pytest.raises(ValueError, match="NaNPlanner"):
        run_episode(handmade, NaNPlanner(), SimConfig(), AgentsConfig())
    with pytest.raises(ValueError, match="not in scenario"):
        run_episode(handmade, Brake(), SimConfig(), AgentsConfig(agents=(AgentSpec(track_id="nope"),)))


def test_reactive_crossing_car_yields_to_an_earlier_ego() -> None:
    """A car crossing the ego's route that would meet it there stops before the conflict point,
    waits until the ego is through, then goes on; without gap acceptance they collide."""
    from mind.core.geometry import box_distance

    sc = make_scenario(ego_speed=7.5, leader_gap=200.0)  # both would reach (60, 0) at t = 8 s
    row = int(np.flatnonzero(sc.tracks.track_ids == "cross")[0])
    cfg = SimConfig(ego_box_offset_m=0.0)
    dists = {}
    for yield_to_ego in (True, False):
        agents = AgentsConfig(default_behavior="reactive", idm=IDMConfig(yield_to_ego=yield_to_ego))
        ep = run_episode(sc, ConstantControl(), cfg, agents)
        valid = ep.agent_valid[row]
        dists[yield_to_ego] = box_distance(ep.ego_states[valid, :2], ep.ego_states[valid, S.YAW], [4.6, 1.9],
                                           ep.agent_positions[row, valid], ep.agent_headings[row, valid], [4.6, 1.9])
        if yield_to_ego:
            y = ep.agent_positions[row, :, 1]
            speed = np.linalg.norm(ep.agent_velocities[row], axis=-1)
            ego_in_lane = ep.ego_states[:, S.X] - 2.3 < 60.0 + 1.0  # the ego's rear not yet past x = 61
            assert (y[valid & ego_in_lane] + 2.3 < -2.0).all()  # it stays out of the ego's lane meanwhile
            assert speed[valid].min() < 1.0  # it braked from 5 m/s towards its stop point
            after = valid & ~ego_in_lane
            assert speed[after][-1] > speed[valid].min() + 1.0  # and went on after the ego passed
    assert dists[True].min() > 1.0
    assert dists[False].min() == 0.0  # the same car without gap acceptance drives into the ego
