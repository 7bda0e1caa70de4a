"""Tree-iLQR planner benchmark: all policies' trajectory trees solved together, vs CasADi + IPOPT.

``python -m benchmarks.bench_planner`` writes ``results/benchmarks/planner.{md,json}``.

Cases (25 steps at 0.2 s, 2 agents, hand-made highway cut-in trees from
:mod:`mind.planning.examples`): 1 policy with 1 leaf; 6 policies with 1 leaf each; 6 policies with
30 leaves in total; 6 policies with 200 leaves in total. Each case is solved ``--repeats`` times
(after 2 warm-up solves); wall time (median, min) and the thread's CPU time (median) are reported,
the latter being robust to other processes sharing the 2 cores. IPOPT solves the same NLP from the
same initial guess (cases up to ``--ipopt-max-leaves`` leaves); its time excludes building the NLP.
The iLQR's hard limits (steer clamp, speed floor) are bounds on the NLP's state variables (see
:mod:`benchmarks.ipopt_reference` for when the two problems coincide); each row counts the iLQR
steps with a strictly active clamp and the state bounds IPOPT's optimum touches. ``ilqr_cost_from_ipopt``
is the iLQR's cost when started from IPOPT's controls: equal to IPOPT's cost while its own cost is
higher means the two solvers found different local optima of the same problem.
"""

from __future__ import annotations

import argparse
import json
import logging
import platform
import statistics
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import torch

from benchmarks.ipopt_reference import clamped_steps, solve_ipopt
from mind.planning.examples import build_problem, forest_segments, split_leaves
from mind.planning.ilqr import TreeILQR
from mind.planning.reward import ContingencyPlanner, load_planner_config

log = logging.getLogger(__name__)
RESULTS = Path(__file__).resolve().parents[1] / "results" / "benchmarks"
CASES = ((1, 1), (6, 6), (6, 30), (6, 200))  # (policies, total leaves)


@dataclass(frozen=True)
class CaseResult:
    policies: int
    leaves: int
    steps: int
    ilqr_wall_ms_median: float
    ilqr_wall_ms_min: float
    ilqr_cpu_ms_median: float
    plan_wall_ms_median: float  # solve + reward + selection
    iterations_max: int
    converged_all: bool
    fallback_any: bool
    ilqr_cost: float
    ipopt_wall_ms: float | None
    ipopt_cpu_ms: float | None
    ipopt_build_ms: float | None
    ipopt_iterations: int | None
    ipopt_cost: float | None
    rel_cost_gap: float | None
    speedup_wall: float | None
    speedup_cpu: float | None
    ilqr_clamped_steps: int  # steps with a strictly active hard-limit clamp
    ipopt_active_bounds: int | None  # state bounds touched by IPOPT's optimum
    ilqr_cost_from_ipopt: float | None  # iLQR started from IPOPT's controls


def run_case(policies: int, leaves: int, repeats: int, ipopt_max_leaves: int) -> CaseResult:
    cfg = load_planner_config()
    solver = TreeILQR(cfg.ilqr)
    planner = ContingencyPlanner(cfg)
    problem = build_problem(forest_segments(split_leaves(leaves, policies)))
    for _ in range(2):
        result = solver.solve(problem)
    walls, cpus, plans = [], [], []
    for _ in range(repeats):
        w0, c0 = time.perf_counter(), time.thread_time()
        result = solver.solve(problem)
        cpus.append((time.thread_time() - c0) * 1e3)
        walls.append((time.perf_counter() - w0) * 1e3)
        plans.append(planner.plan(problem).total_ms)
    ilqr_cost = float(result.cost.sum())
    ipopt_wall = ipopt_cpu = ipopt_cost = gap = ipopt_build = None
    ipopt_it = ipopt_active = from_ipopt = None
    if leaves <= ipopt_max_leaves:
        ref = solve_ipopt(problem, cfg.ilqr, repeats=5)
        ipopt_cpu, ipopt_build = ref.solve_cpu_ms, ref.build_ms
        ipopt_wall, ipopt_cost, ipopt_it = ref.solve_ms, ref.cost, ref.iterations
        ipopt_active = ref.active_bounds
        from_ipopt = float(solver.solve(problem, initial_controls=torch.as_tensor(ref.controls)).cost.sum())
        gap = (ilqr_cost - ref.cost) / max(abs(ref.cost), 1e-12)
    wall_med = statistics.median(walls)
    cpu_med = statistics.median(cpus)
    return CaseResult(
        policies=policies,
        leaves=leaves,
        steps=problem.num_steps,
        ilqr_wall_ms_median=wall_med,
        ilqr_wall_ms_min=min(walls),
        ilqr_cpu_ms_median=cpu_med,
        plan_wall_ms_median=statistics.median(plans),
        iterations_max=int(result.iterations.max()),
        converged_all=bool(result.converged.all()),
        fallback_any=bool(result.fallback.any()),
        ilqr_cost=ilqr_cost,
        ipopt_wall_ms=ipopt_wall,
        ipopt_cpu_ms=ipopt_cpu,
        ipopt_build_ms=ipopt_build,
        ipopt_iterations=ipopt_it,
        ipopt_cost=ipopt_cost,
        rel_cost_gap=gap,
        speedup_wall=None if ipopt_wall is None else ipopt_wall / wall_med,
        speedup_cpu=None if ipopt_cpu is None else ipopt_cpu / cpu_med,
        ilqr_clamped_steps=clamped_steps(problem, solver, result.states.detach().cpu().numpy(),
                                         result.controls.detach().cpu().numpy()),
        ipopt_active_bounds=ipopt_active,
        ilqr_cost_from_ipopt=from_ipopt,
    )


def _fmt(v: float | None, spec: str) -> str:
    return "n/a" if v is None else format(v, spec)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--ipopt-max-leaves", type=int, default=30)
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    torch.set_num_threads(1)
    rows = []
    for policies, leaves in CASES:
        row = run_case(policies, leaves, args.repeats, args.ipopt_max_leaves)
        log.info("%s", row)
        rows.append(row)
    try:
        load = open("/proc/loadavg").read().split()[:3]  # noqa: SIM115
    except OSError:
        load = []
    meta = {
        "command": "python -m benchmarks.bench_planner",
        "config": "conf/planner/optim/ilqr.yaml",
        "machine": f"{platform.machine()} {platform.processor() or ''}".strip(),
        "torch": torch.__version__,
        "threads": 1,
        "dtype": "float64",
        "load_average_at_end": load,
    }
    RESULTS.mkdir(parents=True, exist_ok=True)
    tmp = RESULTS / "planner.json.tmp"
    tmp.write_text(json.dumps({"meta": meta, "cases": [asdict(r) for r in rows]}, indent=2))
    tmp.replace(RESULTS / "planner.json")
    lines = [
        "# Contingency planner: batched tree iLQR vs CasADi + IPOPT",
        "",
        f"Command: `python -m benchmarks.bench_planner` (torch {torch.__version__}, 1 thread, float64, CPU; "
        f"load average at the end {' '.join(load)} on a 2-core machine shared with other jobs).",
        "All policies of a case are solved in one call. 25 steps at 0.2 s, 2 agents. Wall = median over "
        "repeats (min in brackets); CPU = the solving thread's CPU time (robust to other processes).",
        "IPOPT: same NLP, same data and initial guess (the iLQR's default start: zero jerk, steer rate solver.seed_steer_rate), default options (output off), exact Hessian, "
        "MUMPS; the NLP is built once beforehand (build ms) and only the solve is timed (median of 5).",
        "Hard limits: the iLQR clamps steer to +-limits.steer_max_rad and speed to >= limits.speed_min_mps in its "
        "rollout; the NLP has them as bounds on every state variable (same problem while no clamp is strictly "
        "active). `clamped / active`: iLQR steps with a strictly active clamp / state bounds IPOPT's optimum touches.",
        "Last column: the iLQR's cost from its default start / when started from IPOPT's controls (equal to IPOPT's cost "
        "while the first is higher: a different local optimum of the same problem, not a different problem).",
        "",
        "| policies | leaves | steps | iLQR wall ms | iLQR CPU ms | plan ms (solve+select) | iterations "
        "| IPOPT wall / CPU ms | IPOPT build ms | IPOPT it | cost gap vs IPOPT | speed-up x (wall / CPU) "
        "| clamped / active | iLQR cost / from IPOPT's optimum |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r.policies} | {r.leaves} | {r.steps} | {r.ilqr_wall_ms_median:.1f} ({r.ilqr_wall_ms_min:.1f}) | "
            f"{r.ilqr_cpu_ms_median:.1f} | {r.plan_wall_ms_median:.1f} | {r.iterations_max} | "
            f"{_fmt(r.ipopt_wall_ms, '.1f')} / {_fmt(r.ipopt_cpu_ms, '.1f')} | {_fmt(r.ipopt_build_ms, '.0f')} | "
            f"{_fmt(r.ipopt_iterations, 'd')} | {_fmt(r.rel_cost_gap, '+.1e')} | "
            f"{_fmt(r.speedup_wall, '.1f')} / {_fmt(r.speedup_cpu, '.1f')} | "
            f"{r.ilqr_clamped_steps} / {_fmt(r.ipopt_active_bounds, 'd')} | "
            f"{r.ilqr_cost:.4f} / {_fmt(r.ilqr_cost_from_ipopt, '.4f')} |"
        )
    lines += ["", "Target: 6 policies / 30 leaves in <= 50 ms and >= 20x faster than IPOPT."]
    (RESULTS / "planner.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
