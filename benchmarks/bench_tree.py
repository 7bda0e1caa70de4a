"""Scenario-tree benchmark: SS, AIME and BF-SRCH on the same network and scenes.

For every scene the three builders of ``conf/planner/tree/{ss,aime,bf_srch}.yaml`` grow a tree
from the same root observation with the same network and delta, and ``aime_budget`` is AIME with
the closed-loop planner's compute budget (``planner.tree.max_branch_nodes`` of ``conf/planner/aime.yaml``). Reported per method: leaves
(Scen.Num), nodes, network calls, pseudo-observations predicted, wall time and its share inside
the network (median over repeats), cost relative to SS, and the Table II coverage of BF-SRCH's
interaction modalities.

    python -m benchmarks.bench_tree                       # CPU-default network, random weights
    python -m benchmarks.bench_tree --ckpt runs/x/last.ckpt --device cuda
    python -m benchmarks.bench_tree --bf-depth 3 --repeats 1   # quick look

Scenes: the AV2 scenario folders under ``--samples`` (default ``$MIND_AV2_SAMPLES`` or
``../shared/av2_samples``). Writes ``results/benchmarks/tree.{md,json}``. Without ``--ckpt`` the
network has random weights: timings and call counts are meaningful, coverage and tree sizes are not.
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
)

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
    net_cfg = OmegaConf.load(REPO / "conf" / "model" / "cpu.yaml").net
    return instantiate(net_cfg).to(device).eval(), "conf/model/cpu.yaml, random weights (seed 0)"


def feature_config(args: argparse.Namespace) -> FeatureConfig:
    cfg: FeatureConfig = instantiate(OmegaConf.load(REPO / "conf" / "data" / "av2.yaml").features)
    return replace(cfg, max_agents=args.max_agents, max_lanes=args.max_lanes)


def tree_configs(args: argparse.Namespace) -> dict[str, TreeConfig]:
    cfgs = {m: instantiate(OmegaConf.load(REPO / "conf" / "planner" / "tree" / f"{m}.yaml"))
            for m in METHODS if m != "aime_budget"}
    budget = OmegaConf.load(REPO / "conf" / "planner" / "aime.yaml").tree.get("max_branch_nodes")
    cfgs["aime_budget"] = replace(cfgs["aime"], max_branch_nodes=budget)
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
    cfgs = tree_configs(args)
    delta = cfgs["aime"].delta_rad
    scene_dirs = sorted(p for p in Path(args.samples).iterdir() if p.is_dir())[: args.max_scenes]
    if not scene_dirs:
        raise FileNotFoundError(f"no scenario folders under {args.samples}")
    records = []
    for sd in scene_dirs:
        scenario = load_scenario(sd)
        root = root_observation_from_scenario(scenario, fcfg, map_tokens=build_map_tokens(scenario.map, fcfg))
        build_tree(net, root, cfgs["ss"])  # warm-up (allocator, first-call overheads)
        results = {}
        for m in METHODS:
            reps = args.bf_repeats if m == "bf_srch" else args.repeats
            results[m] = timed_builds(net, root, cfgs[m], reps)
        bf_modalities = distinct_modalities(results["bf_srch"][0].tree, delta)
        ss_wall = statistics.median(results["ss"][1])
        for m in METHODS:
            res, walls, nets = results[m]
            met = tree_metrics(res, delta, reference=bf_modalities)
            wall = statistics.median(walls)
            records.append(
                dict(
                    scenario_id=scenario.scenario_id,
                    kind=scenario.kind.value,
                    method=m,
                    num_agents=root.inputs.num_agents,
                    num_lanes=root.inputs.num_lanes,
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
    return dict(meta=meta, scenes=records, summary=summary)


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
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--out", default=str(RESULTS))
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(message)s")
    out = run(args)
    atomic_write_json(Path(args.out) / "tree.json", out)
    atomic_write_text(Path(args.out) / "tree.md", to_markdown(out))
    log.info("wrote %s", Path(args.out) / "tree.md")


if __name__ == "__main__":
    main()
