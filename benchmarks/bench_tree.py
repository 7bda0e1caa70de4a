"""Scenario-tree benchmark: SS, AIME and BF-SRCH on the same network and scenes.

For every scene the three builders of ``conf/planner/tree/{ss,aime,bf_srch}.yaml`` grow a tree
from the same root observation with the same network and delta, and ``aime_budget`` is AIME with
the closed-loop planner's tree settings (``conf/planner/tree_closed_loop/aime.yaml``: branching budget, pruning floor, pseudo-observation velocities). Reported per method: leaves
(Scen.Num), nodes, network calls, pseudo-observations predicted, wall time and its share inside
the network (median over repeats), cost relative to SS, and the Table II coverage of BF-SRCH's
interaction modalities.

    python -m benchmarks.bench_tree                       # CPU-default network, random weights
    python -m benchmarks.bench_tree --ckpt runs/x/last.ckpt --device cuda
    python -m benchmarks.bench_tree --bf-depth 3 --repeats 1   # quick look

Scenes: the AV2 scenario folders under ``--samples`` (default ``$MIND_AV2_SAMPLES`` or
``../shared/av2_samples``), all methods; and ``--synthetic`` test sequences of each synthetic kind
(highway, street, intersection), SS and AIME only, for the median / p95 build time per kind.
``aime_budget`` is built from the planner's network input (``conf/planner/inputs/budget.yaml``: the
nearest agents and map tokens) as in closed loop; the other methods from the full feature budget
(``--max-agents`` / ``--max-lanes``). Writes ``results/benchmarks/tree.{md,json}``. Without ``--ckpt``
the network has random weights: timings and call counts are meaningful, coverage and tree sizes are not.
The coverage column counts every agent of the scene in the modality tuple (Table II counts only the
agents that interact with the ego, see ``mind/tree/coverage.py``), so it is near 0 here.
"""

from __future__ import annotations

import argparse
import logging
import os
import platform
import statistics
import time
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
import torch
from hydra.utils import instantiate
from omegaconf import OmegaConf

from mind.data.av2 import load_scenario
from mind.data.features import FeatureConfig, build_map_tokens
from mind.report.records import atomic_write_json, atomic_write_text, git_info
from mind.tree import (
    TreeConfig,
    TreeResult,
    build_tree,
    distinct_modalities,
    root_observation_from_scenario,
    tree_metrics,
    tree_preset,
)
from mind.utils.config_schema import compose_file

log = logging.getLogger(__name__)
REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "results" / "benchmarks"
METHODS = ("ss", "aime", "aime_budget", "bf_srch")  # aime_budget: the closed-loop planner's capped AIME
PAPER_TABLE2 = {  # Coverage (%), Scen.Num, Comp.Cost (x SS), averaged per kind in the paper
    "highway": {"ss": (93.6, 6, 1.0), "aime": (96.4, 11.4, 2.7), "bf_srch": (100.0, 7776, 1974.8)},
    "street": {"ss": (79.2, 6, 1.0), "aime": (88.9, 34.3, 4.6), "bf_srch": (100.0, 7776, 2567.7)},
    "intersection": {"ss": (17.8, 6, 1.0), "aime": (79.5, 197.1, 17.2), "bf_srch": (100.0, 7776, 3179.5)},
}


def load_network(ckpt: str | None, device: str) -> tuple[torch.nn.Module, str]:
    """The trained network of ``ckpt``, or the CPU-default architecture with seeded random weights."""
    if ckpt:
        from mind.model.lit_module import load_predictor

        return load_predictor(ckpt, map_location=device), f"checkpoint {ckpt}"
    torch.manual_seed(0)
    net_cfg = compose_file(REPO / "conf" / "model" / "cpu.yaml").net
    return instantiate(net_cfg).to(device).eval(), "conf/model/cpu.yaml, random weights (seed 0)"


def feature_config(args: argparse.Namespace) -> FeatureConfig:
    cfg: FeatureConfig = instantiate(compose_file(REPO / "conf" / "data" / "av2.yaml").features)
    return replace(cfg, max_agents=args.max_agents, max_lanes=args.max_lanes)


def budget_feature_config(args: argparse.Namespace) -> FeatureConfig:
    """The closed-loop planner's network input (``conf/planner/inputs/budget.yaml``)."""
    budget = compose_file(REPO / "conf" / "planner" / "inputs" / "budget.yaml")
    base = feature_config(args)
    return replace(base, max_agents=min(base.max_agents, int(budget.max_agents)),
                   max_lanes=min(base.max_lanes, int(budget.max_lanes)))


def tree_configs(args: argparse.Namespace) -> dict[str, TreeConfig]:
    cfgs = {m: tree_preset(m) for m in METHODS if m != "aime_budget"}
    # the closed-loop planner's tree settings (branching budget, pruning floor, pseudo-observation
    # velocities: the values conf/planner/tree_closed_loop/aime.yaml states), at the benchmark's horizon
    planner_tree = OmegaConf.to_container(OmegaConf.load(REPO / "conf" / "planner" / "tree_closed_loop" / "aime.yaml"))
    cfgs["aime_budget"] = replace(cfgs["aime"], **{k: v for k, v in planner_tree.items() if k != "horizon_steps"})
    cfgs["bf_srch"] = replace(cfgs["bf_srch"], max_depth=args.bf_depth, chunk_size=args.chunk_size)
    return {m: replace(c, horizon_steps=args.horizon) for m, c in cfgs.items()}


def timed_builds(net, root, cfg: TreeConfig, repeats: int) -> tuple[TreeResult, list[float], list[float]]:
    walls, nets, res = [], [], None
    for _ in range(repeats):
        res = build_tree(net, root, cfg)
        walls.append(res.stats.total_wall_time_s)
        nets.append(float(sum(res.stats.network_time_s)))
    return res, walls, nets


def run(args: argparse.Namespace) -> dict:
    torch.set_num_threads(args.threads)
    device = args.device
    net, net_desc = load_network(args.ckpt, device)
    fcfg = feature_config(args)
    fcfg_budget = budget_feature_config(args)
    cfgs = tree_configs(args)
    delta = cfgs["aime"].delta_rad
    scene_dirs = sorted(p for p in Path(args.samples).iterdir() if p.is_dir())[: args.max_scenes]
    if not scene_dirs:
        raise FileNotFoundError(f"no scenario folders under {args.samples}")
    records = []
    for sd in scene_dirs:
        scenario = load_scenario(sd)
        root = root_observation_from_scenario(scenario, fcfg, map_tokens=build_map_tokens(scenario.map, fcfg))
        root_budget = root_observation_from_scenario(scenario, fcfg_budget,
                                                     map_tokens=build_map_tokens(scenario.map, fcfg_budget))
        build_tree(net, root, cfgs["ss"])  # warm-up (allocator, first-call overheads)
        results = {}
        for m in METHODS:
            reps = args.bf_repeats if m == "bf_srch" else args.repeats
            results[m] = timed_builds(net, root_budget if m == "aime_budget" else root, cfgs[m], reps)
        bf_modalities = distinct_modalities(results["bf_srch"][0].tree, delta)
        ss_wall = statistics.median(results["ss"][1])
        for m in METHODS:
            res, walls, nets = results[m]
            same_agents = m != "aime_budget" or root_budget.inputs.num_agents == root.inputs.num_agents
            met = tree_metrics(res, delta, reference=bf_modalities if same_agents else None)
            wall = statistics.median(walls)
            root_m = root_budget if m == "aime_budget" else root
            records.append(
                dict(
                    scenario_id=scenario.scenario_id,
                    kind=scenario.kind.value,
                    method=m,
                    num_agents=root_m.inputs.num_agents,
                    num_lanes=root_m.inputs.num_lanes,
                    num_leaves=met.num_leaves,
                    num_nodes=met.num_nodes,
                    max_depth=met.max_depth,
                    network_calls=met.network_calls,
                    calls_per_depth=list(res.stats.network_calls),
                    nodes_per_depth=list(res.stats.nodes_predicted),
                    nodes_predicted=met.nodes_predicted,
                    num_modalities=met.num_modalities,
                    coverage=met.coverage,
                    wall_time_s=wall,
                    wall_time_all_s=walls,
                    network_time_s=statistics.median(nets),
                    cost_vs_ss=wall / ss_wall,
                    merged=res.stats.merged,
                    pruned_prob=res.stats.pruned_prob,
                    pruned_route=res.stats.pruned_route,
                    abandoned=res.stats.abandoned,
                )
            )
            log.info("%s %s: %d leaves, %d calls, %.3f s", scenario.scenario_id[:8], m, met.num_leaves,
                     met.network_calls, wall)
    per_kind = synthetic_timings(args, net, fcfg, fcfg_budget, cfgs) if args.synthetic > 0 else []
    summary = {}
    for m in METHODS:
        rows = [r for r in records if r["method"] == m]
        summary[m] = {
            k: float(np.mean([r[k] for r in rows]))
            for k in ("coverage", "num_leaves", "network_calls", "nodes_predicted", "wall_time_s", "network_time_s",
                      "cost_vs_ss")
        }
    gi = git_info()
    meta = dict(
        network=net_desc,
        device=device if device != "cuda" else torch.cuda.get_device_name(0),
        torch_threads=torch.get_num_threads(),
        cpu=platform.processor() or platform.machine(),
        cpu_count=os.cpu_count(),
        torch=torch.__version__,
        git_revision=gi.revision,
        git_dirty=gi.dirty,
        features=fcfg.to_dict(),
        trees={m: {k: (v.value if hasattr(v, "value") else v) for k, v in asdict(c).items()} for m, c in cfgs.items()},
        repeats=args.repeats,
        bf_repeats=args.bf_repeats,
        date=time.strftime("%Y-%m-%d %H:%M:%S"),
    )
    return dict(meta=meta, scenes=records, summary=summary, per_kind=per_kind)


SYNTHETIC_METHODS = ("ss", "aime", "aime_table2", "aime_budget")


def synthetic_timings(args: argparse.Namespace, net, fcfg: FeatureConfig, fcfg_budget: FeatureConfig,
                      cfgs: dict[str, TreeConfig]) -> list[dict]:
    """Median / p95 build time per synthetic kind of SS, AIME (upstream beta), AIME with Table II's
    beta (``conf/experiment/table2.yaml``) and the planner's capped AIME on ``args.synthetic`` test
    sequences per kind."""
    from tqdm import tqdm

    from mind.data.sources import generate_synthetic

    source = instantiate(compose_file(REPO / "conf" / "data" / "synthetic.yaml").synthetic)
    table2_beta = float(OmegaConf.load(REPO / "conf" / "experiment" / "table2.yaml").planner.tree.beta)
    methods = {"ss": cfgs["ss"], "aime": cfgs["aime"], "aime_table2": replace(cfgs["aime"], beta=table2_beta),
               "aime_budget": cfgs["aime_budget"]}
    rows: dict[tuple[str, str], list[tuple[float, int, int]]] = {}
    kinds = ("highway", "street", "intersection")
    bar = tqdm(total=len(kinds) * args.synthetic, desc="synthetic trees", unit="seq")
    for kind in kinds:
        for _, seed in source.plan("test", kind)[: args.synthetic]:
            scenario = generate_synthetic(kind, seed, source.generator)
            roots = {f: root_observation_from_scenario(scenario, f, map_tokens=build_map_tokens(scenario.map, f))
                     for f in (fcfg, fcfg_budget)}
            for m, cfg in methods.items():
                root = roots[fcfg_budget if m == "aime_budget" else fcfg]
                res, walls, _ = timed_builds(net, root, cfg, args.synthetic_repeats)
                rows.setdefault((kind, m), []).append(
                    (statistics.median(walls), res.tree.leaves().size, int(sum(res.stats.network_calls))))
            bar.update()
    bar.close()
    out = []
    for (kind, m), vals in rows.items():
        walls = np.array([v[0] for v in vals])
        out.append(dict(kind=kind, method=m, beta=methods[m].beta, sequences=len(vals),
                        median_ms=float(1e3 * np.median(walls)), p95_ms=float(1e3 * np.percentile(walls, 95)),
                        leaves=float(np.mean([v[1] for v in vals])), calls=float(np.mean([v[2] for v in vals]))))
    return out


def to_markdown(out: dict) -> str:
    meta, rows, summary = out["meta"], out["scenes"], out["summary"]
    lines = [
        "# Scenario-tree benchmark (SS / AIME / BF-SRCH)",
        "",
        f"Network: {meta['network']}. Device: {meta['device']} ({meta['torch_threads']} torch threads, "
        f"{meta['cpu_count']} cores). BF-SRCH depth {meta['trees']['bf_srch']['max_depth']}, chunk "
        f"{meta['trees']['bf_srch']['chunk_size']}; horizon {meta['trees']['aime']['horizon_steps']} steps; "
        f"agents <= {meta['features']['max_agents']}, map tokens <= {meta['features']['max_lanes']}. "
        f"Wall times are medians over {meta['repeats']} builds (BF-SRCH {meta['bf_repeats']}). "
        f"git {meta['git_revision'][:10]}{' (dirty)' if meta['git_dirty'] else ''}, {meta['date']}.",
        "",
    ]
    if "random weights" in meta["network"]:
        lines += [
            "With random weights only the timings and call counts mean something; coverage and tree sizes "
            "depend on the trained network (rerun with `--ckpt`).",
            "",
        ]
    lines += [
        "| scene | kind | method | agents | leaves | nodes | calls (per depth) | predicted | coverage (%) | "
        "wall (ms) | network share | cost (x SS) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['scenario_id'][:8]} | {r['kind']} | {r['method']} | {r['num_agents']} | {r['num_leaves']} | "
            f"{r['num_nodes']} | {r['network_calls']} ({', '.join(map(str, r['calls_per_depth']))}) | "
            f"{r['nodes_predicted']} | {100 * r['coverage']:.1f} | {1000 * r['wall_time_s']:.1f} | "
            f"{r['network_time_s'] / max(r['wall_time_s'], 1e-12):.2f} | {r['cost_vs_ss']:.1f} |"
        )
    lines += [
        "",
        "Mean over scenes:",
        "",
        "| method | coverage (%) | leaves | calls | predicted | wall (ms) | cost (x SS) |",
        "|---|---|---|---|---|---|---|",
    ]
    for m, s in summary.items():
        lines.append(
            f"| {m} | {100 * s['coverage']:.1f} | {s['num_leaves']:.1f} | {s['network_calls']:.1f} | "
            f"{s['nodes_predicted']:.1f} | {1000 * s['wall_time_s']:.1f} | {s['cost_vs_ss']:.1f} |"
        )
    if out.get("per_kind"):
        n = out["per_kind"][0]["sequences"]
        lines += [
            "",
            f"Build time per kind: the first {n} synthetic test sequences of each kind (wall per tree = median "
            "over repeats; median and p95 over sequences). `aime`: conf/planner/tree/aime.yaml (upstream beta); "
            "`aime_table2`: with Table II's beta (conf/experiment/table2.yaml); `aime_budget`: the closed-loop "
            "planner's (its tree settings: capped branching, pruning floor 0.05, one-step pseudo-observation velocities; its network input budget).",
            "",
            "| kind | method | beta | median (ms) | p95 (ms) | leaves (mean) | network calls (mean) |",
            "|---|---|---|---|---|---|---|",
        ]
        for r in out["per_kind"]:
            beta = "-" if r["method"] == "ss" else f"{r['beta']:g}"
            lines.append(f"| {r['kind']} | {r['method']} | {beta} | {r['median_ms']:.1f} | {r['p95_ms']:.1f} | "
                         f"{r['leaves']:.1f} | {r['calls']:.1f} |")
    lines += ["", "Paper, Table II (coverage % / Scen.Num / Comp.Cost x SS):", ""]
    for kind, vals in PAPER_TABLE2.items():
        lines.append(f"- {kind}: " + "; ".join(f"{m} {c} / {n} / {x}x" for m, (c, n, x) in vals.items()))
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--ckpt", default=None, help="training checkpoint; default: CPU-default net, random weights")
    p.add_argument("--device", default="cpu")
    p.add_argument("--samples", default=os.environ.get("MIND_AV2_SAMPLES", str(REPO.parent / "shared" / "av2_samples")))
    p.add_argument("--max-scenes", type=int, default=4)
    p.add_argument("--max-agents", type=int, default=64)
    p.add_argument("--max-lanes", type=int, default=160)
    p.add_argument("--horizon", type=int, default=60)
    p.add_argument("--bf-depth", type=int, default=5)
    p.add_argument("--chunk-size", type=int, default=256)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--bf-repeats", type=int, default=1)
    p.add_argument("--threads", type=int, default=2, help="torch threads (2: both cores of the target machine)")
    p.add_argument("--synthetic", type=int, default=10, help="synthetic test sequences per kind (0: AV2 scenes only)")
    p.add_argument("--synthetic-repeats", type=int, default=3)
    p.add_argument("--out", default=str(RESULTS))
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(message)s")
    out = run(args)
    atomic_write_json(Path(args.out) / "tree.json", out)
    atomic_write_text(Path(args.out) / "tree.md", to_markdown(out))
    log.info("wrote %s", Path(args.out) / "tree.md")


if __name__ == "__main__":
    main()
