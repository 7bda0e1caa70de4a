"""Per-cycle planning latency of each planner in closed loop (DESIGN §9; targets on 2 CPU cores with
the planner's network: MIND median <= 40 ms and p95 <= 80 ms per cycle with trees that branch,
NN+CP and MB+CP <= 20 ms).

    python -m benchmarks.bench_closed_loop [--ckpt checkpoints/mind_cpu.ckpt] [--cycles 20] [--synthetic 3]

Every planner (built from ``conf/planner/<name>.yaml``) drives closed-loop episodes of ``--cycles``
planning cycles on the AV2 demo scenarios (``../shared/av2_samples``, log replay, ``conf/sim/av2_demos``)
and on ``--synthetic`` generated intersections (reactive agents, ``conf/sim/synthetic``). Each
cycle's wall time is split into tree building, trajectory-tree optimisation (bridge + batched
iLQR) and selection (reward, argmax, output). Without ``--ckpt`` the CPU-default network
(``conf/model/cpu.yaml``) is randomly initialised: the timings then reflect the architecture but
not the tree sizes a trained network produces. BF-SRCH runs with ``--bf-depth`` (default 2; the
paper's depth 5 has 7776 leaves). Writes ``results/benchmarks/closed_loop.{md,json}``.
"""

from __future__ import annotations

import argparse
import logging
import os
import platform
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch
from hydra.utils import instantiate

from benchmarks import quiet
from mind.data.index import ScenarioIndex
from mind.data.synthetic import generate_scenario
from mind.planning.planners import STAGES
from mind.planning.safety import STAGE_GUARD, EmergencyBrakeGuard
from mind.report.records import atomic_write_json, atomic_write_text
from mind.tasks.closed_loop import EpisodeSpec, compose_closed_loop, simulate, split_planner_guard
from mind.utils.config_schema import compose_file
from mind.utils.memory import peak_rss_mb, reset_peak_rss

log = logging.getLogger("benchmarks.bench_closed_loop")
REPO = Path(__file__).resolve().parents[1]
AV2 = Path(os.environ.get("MIND_AV2_SAMPLES", REPO.parent / "shared" / "av2_samples"))
OUT = REPO / "results" / "benchmarks"


def _predictor(ckpt: Path | None, compile: bool = False):
    if ckpt is not None:
        from mind.model.lit_module import load_predictor

        return load_predictor(ckpt, compile=compile).eval(), f"checkpoint {ckpt}" + (" (compiled)" if compile else "")
    torch.manual_seed(0)
    net = instantiate(compose_file(REPO / "conf" / "model" / "cpu.yaml").net).eval()
    if compile:
        net.compile(dynamic=True)
    return net, "CPU-default network (conf/model/cpu.yaml), random weights" + (" (compiled)" if compile else "")


def _stats(values: list[float], scale: float = 1e3, suffix: str = "_ms") -> dict[str, float]:
    """Median / p95 / mean of ``values`` times ``scale`` (default: seconds to ``*_ms``); NaN when empty."""
    v = np.asarray(values, dtype=np.float64) * scale
    if not len(v):
        return {f"{k}{suffix}": float("nan") for k in ("median", "p95", "mean")}
    return {f"median{suffix}": float(np.median(v)), f"p95{suffix}": float(np.percentile(v, 95)),
            f"mean{suffix}": float(v.mean())}


class _TreeSizes:
    """Passes planning cycles through and keeps each cycle's scenario-tree size (nodes, leaves)."""

    def __init__(self, inner) -> None:
        self.inner = inner
        self.nodes: list[int] = []
        self.leaves: list[int] = []

    def plan(self, obs):
        out = self.inner.plan(obs)
        last = getattr(self.inner, "last", None)
        if last is not None and getattr(last, "tree", None) is not None:
            self.nodes.append(last.tree.num_nodes)
            self.leaves.append(last.tree.num_leaves)
        return out

    def __getattr__(self, name):
        return getattr(self.inner, name)


def _episode(spec: EpisodeSpec, cycles: int, planner, suites: dict, guards: dict):
    """One closed-loop episode of ``cycles`` planning cycles inside the suite's guard (``guards``
    empty: no guard), and its wall time (s); ``planner`` may be a :class:`_TreeSizes`."""
    scenario = ScenarioIndex(AV2).load_id(spec.scenario_id) if spec.source == "av2" else generate_scenario(spec.kind, spec.seed)
    suite = suites[spec.source]
    h = suite.config.handover_time_s
    suite = replace(suite, config=replace(suite.config, episode_length_s=round(h + cycles * 0.1, 1)))
    t0 = time.perf_counter()
    run = EmergencyBrakeGuard(planner, guards[spec.source]) if guards else planner
    return simulate(spec, scenario, run, suite), time.perf_counter() - t0


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ckpt", type=Path, default=None, help="scene-predictor checkpoint (default: random CPU net)")
    parser.add_argument("--planners", default="aime,nn_cp,mb_cp,bf_srch")
    parser.add_argument("--cycles", type=int, default=20, help="planning cycles per episode")
    parser.add_argument("--synthetic", type=int, default=3, help="synthetic intersection episodes")
    parser.add_argument("--bf-depth", type=int, default=2, help="BF-SRCH depth (paper: 5)")
    parser.add_argument("--threads", type=int, default=2, help="torch threads (2: both cores of the target machine; 1 when other jobs share it)")
    parser.add_argument("--compile", action="store_true", help="torch.compile the network (load_predictor(compile=True))")
    parser.add_argument("--warmup-cycles", type=int, default=0,
                        help="untimed cycles per episode first (compiles every shape family; use with --compile)")
    parser.add_argument("--out", type=Path, default=OUT)
    parser.add_argument("overrides", nargs="*", help="Hydra overrides for every planner (e.g. planner.tree.max_branch_nodes=8)")
    argv = sys.argv[1:] if argv is None else list(argv)
    quiet.add_argument(parser)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    logging.getLogger("mind.planning.ilqr").setLevel(logging.ERROR)
    torch.set_num_threads(args.threads)
    load_before = quiet.wait_for_quiet(args.quiet_load, args.quiet_timeout)
    predictor, net_label = _predictor(args.ckpt, args.compile)
    episodes: list[tuple[str, EpisodeSpec]] = []
    if AV2.is_dir():
        episodes += [("av2", EpisodeSpec("av2", i, 0)) for i in ScenarioIndex(AV2).scenario_ids]
    episodes += [("synthetic", EpisodeSpec("synthetic", None, 9000 + k)) for k in range(args.synthetic)]
    rows = []
    for name in args.planners.split(","):
        reset_peak_rss()  # each planner's own peak memory (a worker runs one planner)
        # no drawing data (only a rendered episode needs it; the closed-loop task turns it off otherwise)
        cfg = compose_closed_loop([f"planner={name}", "predictor=constant_velocity", "planner.bridge.overlay=false",
                                   *args.overrides])
        suites = {s: instantiate(cfg.sim[s]) for s in ("av2", "synthetic")}
        node, guard = split_planner_guard(cfg)
        part = instantiate(node)
        kwargs = {}
        if "tree" in part.keywords:
            kwargs = {"predictor": predictor, "features": instantiate(cfg.data.features)}
            if name == "bf_srch":
                kwargs["tree"] = replace(part.keywords["tree"], max_depth=args.bf_depth)
        planner = part(**kwargs)
        guards = {s: replace(guard, ego_offset_m=suites[s].config.ego_box_offset_m) for s in suites} if guard else {}
        per_group: dict[str, dict[str, list[float]]] = {}
        sized = _TreeSizes(planner)

        warmup_s = sum(_episode(spec, args.warmup_cycles, planner, suites, guards)[1] for _, spec in episodes) if args.warmup_cycles > 0 else 0.0
        if args.warmup_cycles > 0:
            log.info("%s: warm-up (%d cycles per episode) %.1f s", name, args.warmup_cycles, warmup_s)
        for group, spec in episodes:
            sized.nodes, sized.leaves = [], []
            outcome, wall_s = _episode(spec, args.cycles, sized, suites, guards)
            acc = per_group.setdefault(group, {"total": [], "nodes": [], "leaves": [],
                                               **{s: [] for s in (*STAGES, STAGE_GUARD)}})
            acc["nodes"] += sized.nodes
            acc["leaves"] += sized.leaves
            acc["total"] += list(outcome.episode.plan_latency_s)
            for s in (*STAGES, STAGE_GUARD):
                acc[s] += outcome.stage_s.get(s, [])
            log.info("%s %s: %d cycles in %.1f s", name, outcome.scenario.scenario_id[:12], len(outcome.episode.plans),
                     wall_s)
        planner_rss = peak_rss_mb()
        for group, acc in per_group.items():
            rows.append({"planner": name, "scenes": group, "cycles": len(acc["total"]), "warmup_s": warmup_s,
                         "peak_rss_mb": planner_rss,
                         "nodes": _stats(acc["nodes"], 1.0, ""), "leaves": _stats(acc["leaves"], 1.0, ""),
                         "total": _stats(acc["total"]), **{s: _stats(acc[s]) for s in (*STAGES, STAGE_GUARD)}})
    meta = {"network": net_label, "threads": args.threads, "cycles_per_episode": args.cycles,
            "warmup_cycles": args.warmup_cycles,
            "bf_srch_depth": args.bf_depth, "machine": platform.processor() or platform.machine(),
            "torch": torch.__version__, "date": time.strftime("%Y-%m-%d %H:%M:%S"),
            "load_average_1min": load_before,
            # the highest of the planners' peaks (each planner resets the process's high-water mark)
            "peak_rss_mb": max([r["peak_rss_mb"] for r in rows], default=peak_rss_mb())}
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(args.out / "closed_loop.json", {"meta": meta, "rows": rows})
    lines = [
        "# Closed-loop planning latency per cycle",
        "",
        f"- command: `{' '.join(['python -m benchmarks.bench_closed_loop', *argv])}`",
        f"- network: {net_label}; torch threads: {args.threads}; {args.cycles} cycles per episode; BF-SRCH depth {args.bf_depth}"
        + (f"; {args.warmup_cycles} untimed warm-up cycles per episode first (per planner: "
           + ", ".join(f"{r['planner']} {r['warmup_s']:.0f} s" for r in rows if r["scenes"] == rows[0]["scenes"]) + ")"
           if args.warmup_cycles > 0 else ""),
        f"- machine: {meta['machine']}, torch {meta['torch']}, {meta['date']}; 1-min load average "
        f"{meta['load_average_1min']:.2f} before the run; peak RSS of the benchmark process "
        f"{meta['peak_rss_mb']:.0f} MB (every planner runs in this one process, one after the other; the "
        "table's peak RSS is the process's high-water mark while that planner ran, reset before it to the "
        "memory held then, so it also counts what earlier planners left allocated: an upper bound on a "
        "closed-loop worker running that planner alone)",
        "- targets (2 CPU cores, the planner's network): MIND (aime) median <= 40 ms and p95 <= 80 ms per cycle "
        "with trees that branch; NN+CP and MB+CP median <= 20 ms",
        "",
        "| planner | scenes | cycles | tree nodes median (p95) | leaves median | total median (ms) | total p95 (ms) | tree median | optimisation median | selection median | guard median | peak RSS (MB) |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for r in rows:
        lines.append(
            f"| {r['planner']} | {r['scenes']} | {r['cycles']} | {r['nodes']['median']:.0f} ({r['nodes']['p95']:.0f}) | "
            f"{r['leaves']['median']:.0f} | {r['total']['median_ms']:.0f} | {r['total']['p95_ms']:.0f} | "
            f"{r['tree_building']['median_ms']:.0f} | {r['trajectory_tree_optimisation']['median_ms']:.0f} | "
            f"{r['selection']['median_ms']:.1f} | {r[STAGE_GUARD]['median_ms']:.1f} | {r['peak_rss_mb']:.0f} |"
        )
    atomic_write_text(args.out / "closed_loop.md", "\n".join(lines) + "\n")
    log.info("wrote %s", args.out / "closed_loop.md")


if __name__ == "__main__":
    main()
