"""The contingency planner of every planner: one planning cycle from an observation to a control.

:class:`ContingencyTreePlanner` asks its tree source for the scenario tree, turns it into one batch
of trajectory trees (:mod:`~mind.planning.planners.bridge`), solves them together and selects a
policy by reward (:class:`~mind.planning.reward.ContingencyPlanner`), warm-started from the
previous cycle through an explicit :class:`~mind.planning.planners.source.PlannerMemory`
(:mod:`mind.planning.planners` describes the cycle).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, replace

import numpy as np
import torch

from mind.core.geometry import from_frame, rotate_covs, state_from_frame, state_to_frame, to_frame
from mind.core.interfaces import Observation, PlanOutput, PlanOverlay, StageTiming
from mind.core.state import S
from mind.planning.ilqr import WarmStart
from mind.planning.planners.bridge import (
    BridgeConfig,
    PolicyProblems,
    leaf_step_paths,
    most_probable_path,
    plan_ratio,
    route_window,
    tree_to_problem,
)
from mind.planning.planners.source import PlanContext, PlannerMemory, TreeSource
from mind.planning.reward import ContingencyPlanner, ContingencyPlannerConfig, PolicySelection
from mind.planning.sanitize import agents_in_contact, clip_control, sanitize_observation
from mind.planning.trajectory_tree import TrajectoryTreeProblem
from mind.tree.scenario_tree import ScenarioTree
from mind.types import DT_S, box_sizes

logger = logging.getLogger(__name__)

#: Stage names of :attr:`PlanOutput.timings` (benchmarks and metrics read them).
STAGE_TREE = "tree_building"
STAGE_OPTIM = "trajectory_tree_optimisation"
STAGE_SELECT = "selection"
STAGES = (STAGE_TREE, STAGE_OPTIM, STAGE_SELECT)


def tree_is_finite(tree: ScenarioTree) -> bool:
    """Whether every real agent's predicted Gaussian on every real step, and every node
    probability, is finite (padding entries are not looked at)."""
    if not np.all(np.isfinite(tree.prob)):
        return False
    if np.isfinite(tree.means).all() and np.isfinite(tree.covs).all():  # the usual case: no mask needed
        return True
    real = tree.span_mask[:, None, :] & tree.agent_mask[None, :, None]  # [N, A, S]
    return bool(np.isfinite(tree.means[real]).all() and np.isfinite(tree.covs[real]).all())


@dataclass(frozen=True)
class PlanDiagnostics:
    """The last cycle in full (for tests, benchmarks and rendering).

    Attributes:
        tree: the scenario tree (horizon-cut); policies: :class:`PolicyProblems`;
        selection: :class:`PolicySelection`; origin: root scene frame in the map frame.
    """

    tree: ScenarioTree
    policies: PolicyProblems
    selection: PolicySelection
    origin: np.ndarray


class ContingencyTreePlanner:
    """Scenario-tree source + batched contingency planning + reward selection (:mod:`mind.planning.planners`).

    Args:
        source: a :class:`TreeSource`.
        optim: :class:`~mind.planning.reward.ContingencyPlannerConfig`.
        bridge: :class:`BridgeConfig`.
        name: label in records and logs.
    """

    def __init__(self, source: TreeSource, optim: ContingencyPlannerConfig, bridge: BridgeConfig | None = None,
                 name: str | None = None) -> None:
        if not isinstance(optim, ContingencyPlannerConfig):
            raise TypeError(f"planner optim must be a ContingencyPlannerConfig node, got {type(optim).__name__}")
        self.source = source
        self.optim = optim
        self.bridge = bridge if bridge is not None else BridgeConfig()
        if not isinstance(self.bridge, BridgeConfig):
            raise TypeError(f"planner bridge must be a BridgeConfig node, got {type(self.bridge).__name__}")
        self.name = name or source.name
        self.contingency = ContingencyPlanner(optim)
        self.plan_dt_s = float(optim.ilqr.dynamics.dt_s)
        self.dtype = optim.ilqr.solver.torch_dtype
        self.memory = PlannerMemory()
        self.last: PlanDiagnostics | None = None

    def reset(self) -> None:
        """Forget everything carried between cycles (a new episode)."""
        self.memory = PlannerMemory()
        self.last = None

    # -- warm start --------------------------------------------------------------------------
    def _warm_start(self, time_s: float) -> WarmStart | None:
        mem = self.memory
        if not self.bridge.warm_start or mem.warm_controls is None or not math.isfinite(mem.warm_time_s):
            return None
        shift = (time_s - mem.warm_time_s) / self.plan_dt_s
        ctrl = mem.warm_controls
        if shift < 0 or shift >= len(ctrl):
            return None
        grid = np.arange(len(ctrl), dtype=np.float64)
        q = np.minimum(grid + shift, len(ctrl) - 1)
        shifted = np.stack([np.interp(q, grid, ctrl[:, k]) for k in range(ctrl.shape[1])], -1)
        return WarmStart(controls=torch.as_tensor(shifted[None], dtype=self.dtype))

    # -- one cycle ---------------------------------------------------------------------------
    def plan(self, obs: Observation) -> PlanOutput:
        """One planning cycle (:mod:`mind.planning.planners`). Deterministic for a deterministic source.

        Agents with non-finite states are masked or dropped before the source sees them, and a tree
        with non-finite predictions gives the braking fallback (:mod:`mind.planning.sanitize`); both,
        and an agent box already touching the ego, are reported in :attr:`PlanOutput.warnings`. The
        control is clipped to the actuation bounds (``bridge.max_jerk_mps3`` / ``max_steer_rate_radps``).
        """
        t0 = time.perf_counter()
        ego = np.asarray(obs.ego_state, dtype=np.float64)
        if ego.shape != (len(S),) or not np.all(np.isfinite(ego)):
            raise ValueError(f"{self.name}: observation ego_state must be 6 finite numbers, got {obs.ego_state!r}")
        obs, report = sanitize_observation(obs)
        warnings = list(report.messages())
        costs = self.optim.ilqr.costs
        contact = agents_in_contact(obs, costs.ego_length_m, costs.ego_width_m, costs.ego_offset_m)
        if len(contact):
            ids = ", ".join(str(i) for i in obs.scenario.tracks.track_ids[contact[:5]])
            warnings.append(f"{len(contact)} agent box(es) overlap the ego box now ({ids})")
        route_xy = route_window(obs.route, ego[[S.X, S.Y]], self.bridge.route_behind_m, self.bridge.route_ahead_m,
                                self.bridge.route_points)
        ctx = PlanContext(route_xy=route_xy, horizon_steps=self.bridge.horizon_steps, memory=self.memory)
        tree, memory = self.source(obs, ctx)
        t1 = time.perf_counter()
        if not tree_is_finite(tree):
            return self._braking(ego, memory, (*warnings, "non-finite scenario tree: braking fallback"), t0, t1)
        origin = np.asarray(tree.origin, dtype=np.float64)
        x0 = state_to_frame(ego, origin)
        tracks = obs.scenario.tracks
        cols_track = tree.agent_track_index
        sizes = box_sizes(tracks.object_types[np.maximum(cols_track, 0)])
        policies, tree = tree_to_problem(
            tree, x0, to_frame(route_xy, origin), obs.target_speed_mps, sizes, self.plan_dt_s, self.bridge, self.dtype
        )
        warm = self._warm_start(obs.time_s)
        sel = self.contingency.plan(policies.problem, warm_start=warm, policy_prob=tree.prob[policies.policy_nodes])
        t2 = time.perf_counter()
        problem, result = policies.problem, sel.result
        best = sel.best_tree
        path = most_probable_path(problem, best)
        states = result.states.detach().cpu().numpy()
        controls = result.controls.detach().cpu().numpy()
        traj_root = np.concatenate([x0[None], states[path]], axis=0)
        trajectory = state_from_frame(traj_root, origin)
        control = sel.first_control.detach().cpu().numpy().astype(np.float64)
        fallback = bool(result.fallback[best])
        if not np.all(np.isfinite(control)):  # the solver guarantees finite plans; keep the contract anyway
            control, fallback = np.zeros(2), True
            warnings.append("non-finite control replaced by zeros")
        # the actuation bounds are the vehicle's (the simulator applies the same): not a degraded plan
        control, _ = clip_control(control, self.bridge.max_jerk_mps3, self.bridge.max_steer_rate_radps)
        overlay = self._overlay(tree, policies, states, origin, best) if self.bridge.overlay else None
        self.memory = replace(
            memory,
            warm_controls=controls[path].astype(np.float64),
            warm_time_s=float(obs.time_s),
            cycles=memory.cycles + 1,
        )
        self.last = PlanDiagnostics(tree=tree, policies=policies, selection=sel, origin=origin)
        t3 = time.perf_counter()
        return PlanOutput(
            control=control,
            trajectory=trajectory,
            fallback=fallback,
            timings=(StageTiming(STAGE_TREE, t1 - t0), StageTiming(STAGE_OPTIM, t2 - t1), StageTiming(STAGE_SELECT, t3 - t2)),
            overlay=overlay,
            warnings=tuple(warnings),
        )

    def _braking(self, ego: np.ndarray, memory: PlannerMemory, warnings: tuple[str, ...], t0: float,
                 t1: float) -> PlanOutput:
        """The solver's braking fallback (:meth:`TreeILQR.braking_plan`) over the plan horizon from
        ``ego`` (map frame), flagged; the warm start is dropped."""
        n_steps = max(self.bridge.horizon_steps // plan_ratio(self.plan_dt_s, DT_S), 1)
        origin = ego[[S.X, S.Y, S.YAW]]
        x0 = state_to_frame(ego, origin)
        problem = TrajectoryTreeProblem.from_segments(
            x0=x0[None], parent=[-1], num_steps=[n_steps], prob=[1.0], ego_mean=np.zeros((n_steps, 2)),
            ego_cov=np.tile(np.eye(2), (n_steps, 1, 1)), route=np.array([[0.0, 0.0], [1.0, 0.0]]),
            target_speed=0.0, dt_s=self.plan_dt_s, dtype=self.dtype, device=self.bridge.device,
        )
        states, controls = self.contingency.solver.braking_plan(problem)
        order = torch.argsort(problem.step_time).cpu().numpy()
        states = states.detach().cpu().numpy()[order]
        trajectory = state_from_frame(np.concatenate([x0[None], states], axis=0), origin)
        control, _ = clip_control(controls[order[0]].detach().cpu().numpy(), self.bridge.max_jerk_mps3,
                                  self.bridge.max_steer_rate_radps)
        self.memory = replace(memory, warm_controls=None, warm_time_s=math.nan, cycles=memory.cycles + 1)
        self.last = None
        logger.warning("%s: %s", self.name, "; ".join(warnings))
        t2 = time.perf_counter()
        return PlanOutput(
            control=control,
            trajectory=trajectory,
            fallback=True,
            timings=(StageTiming(STAGE_TREE, t1 - t0), StageTiming(STAGE_OPTIM, t2 - t1), StageTiming(STAGE_SELECT, 0.0)),
            warnings=warnings,
        )

    # -- drawing -----------------------------------------------------------------------------
    def _overlay(self, tree: ScenarioTree, policies: PolicyProblems, states: np.ndarray, origin: np.ndarray,
                 best: int) -> PlanOverlay:
        """Trajectory trees of every policy, the chosen policy's predicted agent means per leaf and
        2-sigma ellipses (ego decision + agents) of its most probable scenario. Map frame."""
        problem = policies.problem
        paths, leaf_tree, weight = leaf_step_paths(problem)
        xy = from_frame(states[:, [S.X, S.Y]], origin)
        x0 = from_frame(problem.x0[0, [S.X, S.Y]].cpu().numpy(), origin)
        lines: list[np.ndarray] = []
        weights: list[float] = []
        for k in range(len(paths)):  # drawing only: one polyline per leaf
            p = paths[k][paths[k] >= 0]
            lines.append(np.concatenate([x0[None], xy[p]], 0))
            weights.append(float(weight[k]) * (1.0 if leaf_tree[k] == best else 0.3))
        cols = policies.agent_columns
        node = int(policies.policy_nodes[best])
        sub = tree.ancestors()
        mine = np.flatnonzero((sub == node).any(axis=1))
        leaves = np.intersect1d(mine, tree.leaves())
        centres = np.zeros((0, 2))
        covs = np.zeros((0, 2, 2))
        if len(leaves):
            tr = tree.trajectories(leaves)
            steps = tr.valid.sum(axis=1)
            show = np.concatenate([[0], cols]).astype(np.int64)
            for k in range(len(leaves)):  # drawing only
                for a in cols:
                    lines.append(from_frame(tr.means[k, a, : steps[k]], origin))
                    weights.append(float(tree.prob[leaves[k]]))
            top = int(np.argmax(tree.prob[leaves]))
            every = self.bridge.overlay_ellipse_every_steps * policies.plan_ratio
            ts = np.arange(every - 1, steps[top], every)
            centres = from_frame(tr.means[top][show][:, ts].reshape(-1, 2), origin)
            covs = rotate_covs(tr.covs[top][show][:, ts].reshape(-1, 2, 2).astype(np.float64), float(origin[2]))
        return PlanOverlay(
            polylines=tuple(lines),
            polyline_weights=np.clip(np.asarray(weights, dtype=np.float64), 0.0, 1.0),
            ellipse_centres=centres,
            ellipse_covs=covs,
        )
