"""Run one closed-loop episode: the planner drives the ego from the handover step to the end.

``run_episode`` is deterministic for a seed (the world is; a planner must be deterministic itself).
Configuration comes from ``conf/sim/*.yaml`` through :class:`mind.tasks.suite.SimSuite` (built
with ``hydra.utils.instantiate``), which adds per-scenario target speeds, agent scripts and the
driving-metric settings.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np
from tqdm.auto import tqdm

from mind.core.geometry import Route
from mind.core.interfaces import Planner, PlanOutput, PlanOverlay
from mind.core.state import S
from mind.data.scenario import Scenario
from mind.sim.agent_config import AgentsConfig
from mind.sim.env import SimConfig, SimEnv
from mind.types import DT_S

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class PlanRecord:
    """One planning cycle, kept light.

    Attributes:
        step: scenario step; control: ``[2]``; fallback; latency_s: wall time of ``plan``;
        trajectory: ``[T, 6]`` or None; overlay: :class:`PlanOverlay` or None;
        emergency_brake: the planner's emergency guard braked in this cycle.
        warnings: the plan's :attr:`~mind.sim.env.PlanOutput.warnings` (empty: a normal plan).
    """

    step: int
    control: np.ndarray
    fallback: bool
    latency_s: float
    trajectory: np.ndarray | None = None
    overlay: PlanOverlay | None = None
    emergency_brake: bool = False
    warnings: tuple[str, ...] = ()

    @property
    def flagged(self) -> bool:
        """The cycle's plan was not a normal one (as :attr:`~mind.core.interfaces.PlanOutput.flagged`)."""
        return self.fallback or self.emergency_brake or bool(self.warnings)


@dataclass(frozen=True)
class Episode:
    """A simulated episode from the handover step (``T`` recorded steps, ``A`` tracks).

    Attributes:
        scenario_id: source scenario.
        steps: int64 ``[T]`` scenario steps; dt_s: their spacing (s).
        ego_states: float64 ``[T, 6]``; controls: float64 ``[T - 1, 2]`` applied per step.
        track_ids: str ``[A]``; object_types: int64 ``[A]``; box_sizes: float64 ``[A, 2]``;
        ego_index: ego row; ego_box_offset_m: ego box centre ahead of its state's ``(x, y)``.
        agent_positions ``[A, T, 2]``, agent_headings ``[A, T]``, agent_velocities ``[A, T, 2]``,
        agent_valid bool ``[A, T]``: every track as simulated (ego row = ego).
        route: ego route; target_speed_mps.
        plans: per-cycle :class:`PlanRecord`; plan_latency_s: ``[C]``; num_fallbacks;
        num_emergency_brakes: cycles in which an emergency guard braked.
        seed: the seed used.
        num_flagged: cycles whose plan was flagged (:attr:`~mind.sim.env.PlanOutput.flagged`).
    """

    scenario_id: str
    steps: np.ndarray
    dt_s: float
    ego_states: np.ndarray
    controls: np.ndarray
    track_ids: np.ndarray
    object_types: np.ndarray
    box_sizes: np.ndarray
    ego_index: int
    ego_box_offset_m: float
    agent_positions: np.ndarray
    agent_headings: np.ndarray
    agent_velocities: np.ndarray
    agent_valid: np.ndarray
    route: Route
    target_speed_mps: float
    plans: tuple[PlanRecord, ...]
    plan_latency_s: np.ndarray
    num_fallbacks: int
    seed: int
    num_emergency_brakes: int = 0
    num_flagged: int = 0

    @property
    def time_s(self) -> np.ndarray:
        return self.steps * self.dt_s


def run_episode(
    scenario: Scenario,
    planner: Planner,
    sim_cfg: SimConfig,
    agents_cfg: AgentsConfig,
    seed: int = 0,
    route: Route | None = None,
    target_speed_mps: float | None = None,
    progress: bool = False,
    keep_overlays: bool = True,
) -> Episode:
    """Simulate one episode.

    Args:
        scenario: the scenario.
        planner: object with ``plan(Observation) -> PlanOutput``.
        sim_cfg, agents_cfg: settings.
        seed: world seed (IDM jitter, observation noise).
        route: ego route (default: matched from the logged ego future).
        target_speed_mps: default ``sim_cfg.target_speed_mps``.
        progress: show a tqdm bar.
        keep_overlays: keep planned trajectories and overlays in the plan records.
    Returns:
        :class:`Episode`.
    Raises:
        ValueError: a planner returns a malformed or non-finite control.
    """
    env = SimEnv(scenario, sim_cfg, agents_cfg, route=route, target_speed_mps=target_speed_mps, seed=seed)
    state = env.reset()
    n_steps = sim_cfg.final_step - state.step
    a = scenario.tracks.num_agents
    pos = np.zeros((a, n_steps + 1, 2))
    head = np.zeros((a, n_steps + 1))
    vel = np.zeros((a, n_steps + 1, 2))
    valid = np.zeros((a, n_steps + 1), dtype=bool)
    ego = np.zeros((n_steps + 1, len(S)))
    controls = np.zeros((n_steps, 2))

    def record(k: int) -> None:
        pos[:, k], head[:, k], vel[:, k], valid[:, k] = state.positions, state.headings, state.velocities, state.valid
        ego[k] = state.ego

    record(0)
    plans: list[PlanRecord] = []
    control = np.zeros(2)
    bar = tqdm(total=n_steps, desc=f"sim {scenario.scenario_id[:8]}", disable=not progress, leave=False)
    for k in range(n_steps):  # closed loop: each step depends on the previous one
        if k % sim_cfg.plan_every_steps == 0:
            obs = env.observe(state)
            t0 = time.perf_counter()
            out = planner.plan(obs)
            latency = time.perf_counter() - t0
            if not isinstance(out, PlanOutput):
                raise ValueError(f"step {state.step}: {type(planner).__name__}.plan returned {type(out).__name__}, not PlanOutput")
            control = np.asarray(out.control, dtype=np.float64)
            if control.shape != (2,) or not np.all(np.isfinite(control)):
                raise ValueError(
                    f"step {state.step}: {type(planner).__name__}.plan returned control {out.control!r}; "
                    "expected 2 finite numbers [jerk, steer_rate]"
                )
            plans.append(
                PlanRecord(
                    step=state.step,
                    control=control.copy(),
                    fallback=bool(out.fallback),
                    latency_s=latency,
                    trajectory=None if not keep_overlays or out.trajectory is None else np.asarray(out.trajectory),
                    overlay=out.overlay if keep_overlays else None,
                    emergency_brake=bool(out.emergency_brake),
                    warnings=tuple(getattr(out, "warnings", ())),
                )
            )
            if plans[-1].warnings:
                logger.debug("step %d: %s", state.step, "; ".join(plans[-1].warnings))
        controls[k] = control
        state = env.step(state, control)
        record(k + 1)
        bar.update(1)
    bar.close()
    lat = np.array([p.latency_s for p in plans], dtype=np.float64)
    fallbacks = int(sum(p.fallback for p in plans))
    flagged = int(sum(p.flagged for p in plans))
    logger.info(
        "episode %s: %d steps, %d cycles, %d fallbacks, %d flagged, median plan %.1f ms",
        scenario.scenario_id, n_steps, len(plans), fallbacks, flagged,
        1e3 * float(np.median(lat)) if len(lat) else float("nan"),
    )
    return Episode(
        scenario_id=scenario.scenario_id,
        steps=np.arange(sim_cfg.handover_step, sim_cfg.final_step + 1, dtype=np.int64),
        dt_s=DT_S,
        ego_states=ego,
        controls=controls,
        track_ids=np.asarray(scenario.tracks.track_ids),
        object_types=np.asarray(scenario.tracks.object_types),
        box_sizes=env.box_sizes,
        ego_index=scenario.ego_index,
        ego_box_offset_m=sim_cfg.ego_box_offset_m,
        agent_positions=pos,
        agent_headings=head,
        agent_velocities=vel,
        agent_valid=valid,
        route=env.route,
        target_speed_mps=env.target_speed_mps,
        plans=tuple(plans),
        plan_latency_s=lat,
        num_fallbacks=fallbacks,
        seed=int(seed),
        num_emergency_brakes=int(sum(p.emergency_brake for p in plans)),
        num_flagged=flagged,
    )
