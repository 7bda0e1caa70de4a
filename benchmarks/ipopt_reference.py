"""Reference NLP (CasADi + IPOPT) for trajectory-tree problems, and its comparison with the tree iLQR.

The same problem the iLQR solves is stated as a nonlinear program with states and controls of
every step as variables (multiple shooting), the bicycle dynamics as equality constraints and the
identical MIND step cost (same per-step data, prepared by :class:`mind.planning.costs.MindCost`;
the collision term over the same ego footprint circles, ``MindCost.circle_offsets``).

Hard limits. With ``solver.hard_limits`` (the default) the iLQR's bicycle clamps every new state,
``v' = max(v + dt a, v_min)`` and ``steer' = clip(steer + dt steer_rate, ±steer_max)``
(``v_min = limits.speed_min_mps``, ``steer_max = limits.steer_max_rad``). The NLP keeps the smooth
dynamics as equalities and states the limits as bounds on the state variables of every step
(``|steer| <= steer_max``, ``v >= v_min``; the fixed start state is not a variable). The two
problems have the same optimum whenever the clamps are at most touched (pre-clamp value inside
the box or exactly on its boundary):

* every NLP-feasible ``(x, u)`` is a trajectory of the clamped map (the clamps act as the
  identity inside the closed box) with the same cost, so the clamped problem is never worse;
* an iLQR trajectory whose pre-clamp values all lie in the closed box satisfies the smooth
  dynamics and the bounds, so it is NLP-feasible with the same cost.

Limits of the argument. Steering: a strictly saturated step (``|steer + dt rate| > steer_max``)
gives the same states as the rate that lands exactly on the bound, at a strictly higher
``steer_rate`` cost, so no minimiser of the clamped problem saturates strictly and the argument
holds. Speed: the floor clamps ``v`` but leaves the acceleration state as it is, so the clamped
system may sit on the floor with ``a < 0`` (and ramp ``a`` back later with less jerk), which the
NLP forbids (it needs ``a >= (v_min - v) / dt``); where the iLQR uses this the clamped problem is a
relaxation and its cost may be below IPOPT's (negative gap). Both solvers are local, so a gap of
either sign may also be a different local optimum. :attr:`Comparison.ilqr_clamped_steps` counts the
iLQR steps with a strictly active clamp, :attr:`Comparison.ipopt_active_bounds` the state bounds
IPOPT's optimum touches (within 1e-6).
IPOPT starts from the same initial guess as the iLQR (the rollout of its default start: zero jerk and
the tiny symmetry-breaking steer rate ``solver.seed_steer_rate``). The reference
problem starts 0.6 m off the route centre with a 0.04 rad heading error, so the lateral (nonlinear)
part of the dynamics matters.

``python -m benchmarks.ipopt_reference`` solves the reference problem (a trunk of 5 steps and 3
branches of 20 steps, 25 steps at 0.2 s, 2 agents) with both solvers and writes
``results/benchmarks/ipopt_reference.{md,json}``.
"""

from __future__ import annotations

import json
import logging
import math
import statistics
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import casadi as ca
import numpy as np
import torch

from mind.core.state import S, U
from mind.planning.costs import MindCost
from mind.planning.dynamics import KinematicBicycle
from mind.planning.examples import ScenarioSegment, build_problem
from mind.planning.ilqr import ILQRConfig, TreeILQR
from mind.planning.reward import load_planner_config
from mind.planning.trajectory_tree import TrajectoryTreeProblem

log = logging.getLogger(__name__)
RESULTS = Path(__file__).resolve().parents[1] / "results" / "benchmarks"


@dataclass(frozen=True)
class IpoptSolution:
    """IPOPT's optimum: ``states [S, 6]``, ``controls [S, 2]``, total and per-tree cost, wall times.

    ``active_bounds``: state bounds (hard limits) the optimum touches within 1e-6.
    """

    states: np.ndarray
    controls: np.ndarray
    cost: float
    tree_cost: np.ndarray
    solve_ms: float
    solve_cpu_ms: float
    build_ms: float
    iterations: int
    status: str
    active_bounds: int


def _hard_limits(solver: TreeILQR) -> tuple[float, float]:
    """``(steer_limit_rad, speed_floor_mps)`` of the solver's bicycle (``inf``/``-inf``: none)."""
    dyn = solver.dynamics
    if not isinstance(dyn, KinematicBicycle):
        return math.inf, -math.inf
    return dyn.steer_limit_rad, dyn.speed_floor_mps


def _state_bounds(n_steps: int, steer_limit: float, speed_floor: float) -> tuple[np.ndarray, np.ndarray]:
    """Bounds ``[6 S]`` on the state variables (column-major vec of ``[6, S]``): the hard limits."""
    lower = np.full((n_steps, 6), -np.inf)
    upper = np.full((n_steps, 6), np.inf)
    lower[:, S.V] = speed_floor
    lower[:, S.STEER], upper[:, S.STEER] = -steer_limit, steer_limit
    return lower.reshape(-1), upper.reshape(-1)


def clamped_steps(problem: TrajectoryTreeProblem, solver: TreeILQR, states: np.ndarray,
                  controls: np.ndarray, tol: float = 1e-9) -> int:
    """Number of steps of ``states [S, 6]``/``controls [S, 2]`` whose clamp is strictly active.

    A step counts when its pre-clamp speed is below the floor or its pre-clamp steering angle
    outside ``±steer_limit`` by more than ``tol``.
    """
    steer_limit, speed_floor = _hard_limits(solver)
    full = np.concatenate((problem.x0.detach().cpu().numpy(), states), 0)
    parent = full[problem.parent_aug.cpu().numpy()]
    dt = solver.dynamics.dt_s
    v_pre = parent[:, S.V] + dt * parent[:, S.ACC]
    steer_pre = parent[:, S.STEER] + dt * controls[:, U.STEER_RATE]
    return int(((v_pre < speed_floor - tol) | (np.abs(steer_pre) > steer_limit + tol)).sum())


def reference_problem(small: bool = False, dtype: torch.dtype = torch.float64) -> TrajectoryTreeProblem:
    """Trunk + 3 branches (25 steps, 2 agents); ``small``: trunk 3 + 2 branches of 7 steps."""
    if small:
        segs = [
            ScenarioSegment(-1, 3, 1.0),
            ScenarioSegment(0, 7, 0.6, cut_in=True, ego_speed_mps=4.0),
            ScenarioSegment(0, 7, 0.4, cut_in=False, ego_speed_mps=6.5),
        ]
    else:
        segs = [
            ScenarioSegment(-1, 5, 1.0),
            ScenarioSegment(0, 20, 0.4, cut_in=True, lead_speed_mps=6.5, ego_speed_mps=3.5),
            ScenarioSegment(0, 20, 0.35, cut_in=False, lead_speed_mps=7.0, ego_speed_mps=6.5),
            ScenarioSegment(0, 20, 0.25, cut_in=True, lead_speed_mps=5.0, ego_speed_mps=3.0),
        ]
    # target speed 6 m/s (the start speed): at 7 m/s the box footprint makes the cut-in branches
    # overtake the slower car on either side, two mirror local optima within 1% of each other
    return build_problem(segs, ego_lateral_offset_m=0.6, ego_yaw_rad=0.04, target_speed_mps=6.0, dtype=dtype)


def _casadi_step_cost(cost: MindCost, n_agents: int, n_segments: int) -> ca.Function:
    """Scalar step cost ``l(x [6], u [2], p)`` identical to :meth:`MindCost.value`."""
    w, lim = cost.weights, cost.limits
    x = ca.SX.sym("x", 6)
    u = ca.SX.sym("u", 2)
    n_par = 2 + 5 + 6 * n_agents + 6 * n_segments
    p = ca.SX.sym("p", n_par)
    weight, v_tgt = p[0], p[1]
    em, ep = p[2:4], p[4:7]
    px, py, v, yaw, acc, steer = x[0], x[1], x[2], x[3], x[4], x[5]
    off = 7
    col = 0
    for d_c in cost.circle_offsets:  # ego footprint circles along the heading
        cx, cy = px + float(d_c) * ca.cos(yaw), py + float(d_c) * ca.sin(yaw)
        for a in range(n_agents):
            q = p[off + 6 * a : off + 6 * a + 6]  # mean(2), p00, p01, p11, active
            dx, dy = cx - q[0], cy - q[1]
            dist = ca.sqrt(q[2] * dx * dx + 2 * q[3] * dx * dy + q[4] * dy * dy + w.distance_eps)
            hinge = ca.fmax(cost.d_bnd - dist, 0) * q[5]
            col = col + hinge * hinge
    off += 6 * n_agents
    best = None
    head = None
    for k in range(n_segments):
        q = p[off + 6 * k : off + 6 * k + 6]  # start(2), dir(2), inv_len2, heading
        rx, ry = px - q[0], py - q[1]
        t = ca.fmin(ca.fmax((rx * q[2] + ry * q[3]) * q[4], 0), 1)
        ex, ey = rx - t * q[2], ry - t * q[3]
        d2 = ex * ex + ey * ey
        if best is None:
            best, head = d2, q[5]
        else:
            better = d2 < best
            head = ca.if_else(better, q[5], head)
            best = ca.if_else(better, d2, best)
    dyaw = yaw - head
    head_res = ca.atan2(ca.sin(dyaw), ca.cos(dyaw))
    route = w.route_lateral * best + w.route_heading * head_res * head_res
    speed = w.speed * (v - v_tgt) ** 2
    lat = v * v * ca.tan(steer) / cost.wheelbase_m
    comfort = w.accel * acc**2 + w.jerk * u[0] ** 2 + w.steer_rate * u[1] ** 2 + w.steer * steer**2 + w.lateral_accel * lat**2
    limits = w.limits * (
        ca.fmax(v - lim.speed_max_mps, 0) ** 2
        + ca.fmax(lim.speed_min_mps - v, 0) ** 2
        + ca.fmax(acc - lim.accel_max_mps2, 0) ** 2
        + ca.fmax(lim.accel_min_mps2 - acc, 0) ** 2
        + ca.fmax(ca.fabs(steer) - lim.steer_max_rad, 0) ** 2
    )
    de_x, de_y = px - em[0], py - em[1]
    decision = w.decision * (ep[0] * de_x * de_x + 2 * ep[1] * de_x * de_y + ep[2] * de_y * de_y)
    total = weight * (route + speed + comfort + limits + decision + w.collision * col)
    return ca.Function("step_cost", [x, u, p], [total])


def _casadi_dynamics(dt: float, wheelbase: float) -> ca.Function:
    x = ca.SX.sym("x", 6)
    u = ca.SX.sym("u", 2)
    v, yaw = x[2], x[3]
    nxt = ca.vertcat(
        x[0] + dt * v * ca.cos(yaw),
        x[1] + dt * v * ca.sin(yaw),
        x[2] + dt * x[4],
        x[3] + dt * v * ca.tan(x[5]) / wheelbase,
        x[4] + dt * u[0],
        x[5] + dt * u[1],
    )
    return ca.Function("f", [x, u], [nxt])


def _step_parameters(solver: TreeILQR, problem: TrajectoryTreeProblem) -> np.ndarray:
    t = solver.cost.prepare(problem)
    prec = t.agent_prec
    agents = torch.cat(
        (t.agent_mean, prec[..., 0, 0:1], prec[..., 0, 1:2], prec[..., 1, 1:2], t.agent_active[..., None]), -1
    ).flatten(1)
    segs = torch.cat(
        (t.seg_start, t.seg_dir, t.seg_inv_len2[..., None], t.seg_heading[..., None]), -1
    ).flatten(1)
    ego = torch.stack((t.ego_prec[:, 0, 0], t.ego_prec[:, 0, 1], t.ego_prec[:, 1, 1]), -1)
    par = torch.cat((t.weight[:, None], t.target_speed[:, None], t.ego_mean, ego, agents, segs), -1)
    return par.detach().cpu().numpy().T  # [n_par, S]


def solve_ipopt(
    problem: TrajectoryTreeProblem,
    config: ILQRConfig,
    initial_controls: np.ndarray | None = None,
    repeats: int = 3,
) -> IpoptSolution:
    """Solve ``problem`` as an NLP with IPOPT (module docstring).

    The iLQR's hard limits (if ``config.solver.hard_limits``) are bounds on the state variables
    (module docstring). IPOPT runs with its default options (only output switched off). The NLP (CasADi graph, its
    derivatives and the IPOPT instance) is built once (``build_ms``); the solve from the initial
    guess is then repeated ``repeats`` times and the median wall / thread CPU time is reported.
    """
    t0 = time.perf_counter()
    solver = TreeILQR(config)
    n_steps, n_trees = problem.num_steps, problem.num_trees
    n_agents = int(problem.agent_mean.shape[1])
    n_segs = int(problem.route.shape[1]) - 1
    params = _step_parameters(solver, problem)
    step_cost = _casadi_step_cost(solver.cost, n_agents, n_segs).map(n_steps)
    dyn = _casadi_dynamics(config.dynamics.dt_s, config.dynamics.wheelbase_m).map(n_steps)
    x_var = ca.MX.sym("X", 6, n_steps)
    u_var = ca.MX.sym("U", 2, n_steps)
    x0 = ca.DM(problem.x0.detach().cpu().numpy().T)
    full = ca.horzcat(x0, x_var)
    par_idx = problem.parent_aug.cpu().numpy().tolist()
    x_parent = full[:, par_idx]
    g = ca.vec(x_var - dyn(x_parent, u_var))
    per_step = step_cost(x_var, u_var, ca.DM(params))
    objective = ca.sum2(per_step)
    nlp = {"x": ca.vertcat(ca.vec(x_var), ca.vec(u_var)), "f": objective, "g": g}
    opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes"}
    nlp_solver = ca.nlpsol("tree_nlp", "ipopt", nlp, opts)
    cost_fn = ca.Function("per_step", [x_var, u_var], [per_step])

    if initial_controls is None:  # the iLQR's default start
        u_init = np.zeros((n_steps, 2))
        u_init[:, 1] = config.solver.seed_steer_rate
    else:
        u_init = np.asarray(initial_controls, dtype=np.float64)
    x_init = solver.rollout(problem, torch.as_tensor(u_init, dtype=problem.dtype)).cpu().numpy()
    w0 = np.concatenate((x_init.reshape(-1), u_init.reshape(-1)))  # column-major vec of [6, S] == row-major [S, 6]
    steer_limit, speed_floor = _hard_limits(solver)
    x_lo, x_hi = _state_bounds(n_steps, steer_limit, speed_floor)
    lbx = np.concatenate((x_lo, np.full(2 * n_steps, -np.inf)))
    ubx = np.concatenate((x_hi, np.full(2 * n_steps, np.inf)))
    t1 = time.perf_counter()
    walls, cpus = [], []
    for _ in range(max(1, repeats)):
        w_start, c_start = time.perf_counter(), time.thread_time()
        sol = nlp_solver(x0=w0, lbx=lbx, ubx=ubx, lbg=0, ubg=0)
        cpus.append((time.thread_time() - c_start) * 1e3)
        walls.append((time.perf_counter() - w_start) * 1e3)
    w = np.asarray(sol["x"]).reshape(-1)
    states = w[: 6 * n_steps].reshape(n_steps, 6)
    controls = w[6 * n_steps :].reshape(n_steps, 2)
    step_values = np.asarray(cost_fn(states.T, controls.T)).reshape(-1)
    tree_cost = np.zeros(n_trees)
    np.add.at(tree_cost, problem.step_tree.cpu().numpy(), step_values)
    stats = nlp_solver.stats()
    x_sol = w[: 6 * n_steps]
    active = int(((x_sol - x_lo < 1e-6) | (x_hi - x_sol < 1e-6)).sum())
    return IpoptSolution(
        states=states,
        controls=controls,
        cost=float(sol["f"]),
        tree_cost=tree_cost,
        solve_ms=float(np.median(walls)),
        solve_cpu_ms=float(np.median(cpus)),
        build_ms=(t1 - t0) * 1e3,
        iterations=int(stats.get("iter_count", -1)),
        status=str(stats.get("return_status", "")),
        active_bounds=active,
    )


@dataclass(frozen=True)
class Comparison:
    """iLQR vs IPOPT on one problem."""

    num_steps: int
    ilqr_cost: float
    ipopt_cost: float
    rel_cost_gap: float  # (ilqr - ipopt) / |ipopt|
    max_position_diff_m: float
    max_speed_diff_mps: float
    ilqr_ms: float  # median wall
    ilqr_cpu_ms: float  # median thread CPU time
    ilqr_iterations: int
    ipopt_ms: float  # median wall of the solve (NLP built beforehand)
    ipopt_cpu_ms: float
    ipopt_build_ms: float
    ipopt_iterations: int
    ipopt_status: str
    speedup_wall: float
    speedup_cpu: float
    ilqr_clamped_steps: int  # iLQR steps with a strictly active hard-limit clamp
    ipopt_active_bounds: int  # state bounds touched by IPOPT's optimum


def compare(problem: TrajectoryTreeProblem, config: ILQRConfig, repeats: int = 3) -> Comparison:
    """Solve ``problem`` with both solvers from the same initial guess (the iLQR's default start) and compare.

    Both are timed over ``repeats`` solves (medians, after one warm-up solve of the iLQR).
    """
    solver = TreeILQR(config)
    result = solver.solve(problem)
    walls, cpus = [], []
    for _ in range(max(1, repeats)):
        w0, c0 = time.perf_counter(), time.thread_time()
        result = solver.solve(problem)
        cpus.append((time.thread_time() - c0) * 1e3)
        walls.append((time.perf_counter() - w0) * 1e3)
    ilqr_ms, ilqr_cpu = statistics.median(walls), statistics.median(cpus)
    ref = solve_ipopt(problem, config, repeats=repeats)
    ilqr_cost = float(result.cost.sum())
    states = result.states.detach().cpu().numpy()
    return Comparison(
        num_steps=problem.num_steps,
        ilqr_cost=ilqr_cost,
        ipopt_cost=ref.cost,
        rel_cost_gap=(ilqr_cost - ref.cost) / max(abs(ref.cost), 1e-12),
        max_position_diff_m=float(np.abs(states[:, :2] - ref.states[:, :2]).max()),
        max_speed_diff_mps=float(np.abs(states[:, 2] - ref.states[:, 2]).max()),
        ilqr_ms=ilqr_ms,
        ilqr_cpu_ms=ilqr_cpu,
        ilqr_iterations=int(result.iterations.max()),
        ipopt_ms=ref.solve_ms,
        ipopt_cpu_ms=ref.solve_cpu_ms,
        ipopt_build_ms=ref.build_ms,
        ipopt_iterations=ref.iterations,
        ipopt_status=ref.status,
        speedup_wall=ref.solve_ms / ilqr_ms,
        speedup_cpu=ref.solve_cpu_ms / ilqr_cpu,
        ilqr_clamped_steps=clamped_steps(problem, solver, states, result.controls.detach().cpu().numpy()),
        ipopt_active_bounds=ref.active_bounds,
    )


def main() -> None:
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    torch.set_num_threads(1)
    config = load_planner_config().ilqr
    rows = {name: compare(reference_problem(small=small), config, repeats=15 if small else 9)
            for name, small in (("small", True), ("reference", False))}
    RESULTS.mkdir(parents=True, exist_ok=True)
    payload = {"command": "python -m benchmarks.ipopt_reference", "config": "conf/planner/optim/ilqr.yaml",
               "cases": {k: asdict(v) for k, v in rows.items()}}
    (RESULTS / "ipopt_reference.json.tmp").write_text(json.dumps(payload, indent=2))
    (RESULTS / "ipopt_reference.json.tmp").replace(RESULTS / "ipopt_reference.json")
    lines = [
        "# Tree iLQR vs CasADi + IPOPT on the same trajectory-tree problem",
        "",
        "Command: `python -m benchmarks.ipopt_reference` (2-core CPU, float64, torch 1 thread).",
        "`reference`: trunk 5 steps + 3 branches x 20 steps (25 steps at 0.2 s), 2 agents; "
        "`small`: trunk 3 + 2 branches x 7 steps. Same dynamics, costs, data and initial guess (zero jerk, steer rate solver.seed_steer_rate).",
        "Hard limits: the iLQR clamps steer to +-limits.steer_max_rad and speed to >= limits.speed_min_mps in its "
        "rollout; the NLP has them as bounds on every state variable (same problem while no clamp is strictly "
        "active; `clamped` = iLQR steps with a strictly active clamp, `active` = state bounds IPOPT's optimum "
        "touches).",
        "IPOPT: default options (output off), exact Hessian, MUMPS; the NLP is built once beforehand (build ms) and "
        "the solve is timed alone. Times are medians over repeats: wall and the solving thread's CPU time "
        "(the machine has 2 cores shared with other jobs).",
        "",
        "| case | steps | iLQR cost | IPOPT cost | rel. gap | max pos. diff (m) | max speed diff (m/s) "
        "| iLQR wall / CPU ms | iLQR it | IPOPT wall / CPU ms | IPOPT build ms | IPOPT it | IPOPT status "
        "| speed-up x (wall / CPU) | clamped / active |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, c in rows.items():
        lines.append(
            f"| {name} | {c.num_steps} | {c.ilqr_cost:.5f} | {c.ipopt_cost:.5f} | {c.rel_cost_gap:+.2e} | "
            f"{c.max_position_diff_m:.3f} | {c.max_speed_diff_mps:.3f} | {c.ilqr_ms:.1f} / {c.ilqr_cpu_ms:.1f} | "
            f"{c.ilqr_iterations} | {c.ipopt_ms:.1f} / {c.ipopt_cpu_ms:.1f} | {c.ipopt_build_ms:.0f} | "
            f"{c.ipopt_iterations} | {c.ipopt_status} | {c.speedup_wall:.1f} / {c.speedup_cpu:.1f} | "
            f"{c.ilqr_clamped_steps} / {c.ipopt_active_bounds} |"
        )
    (RESULTS / "ipopt_reference.md").write_text("\n".join(lines) + "\n")
    for name, c in rows.items():
        log.info("%s: %s", name, c)
    if not math.isfinite(rows["reference"].rel_cost_gap):
        raise SystemExit("non-finite comparison")


if __name__ == "__main__":
    main()
