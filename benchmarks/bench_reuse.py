"""What the tree builder re-uses, measured A/B: AIME tree builds on the AV2 demo scenes with and without
each saving, interleaved in one process so that a noisy host slows every variant alike.

    python -m benchmarks.bench_reuse [--ckpt checkpoints/mind_cpu.ckpt] [--repeats 5]

Variants (each builds the closed-loop MIND planner's tree, ``conf/planner/aime.yaml``, from the
root observation of every AV2 demo scenario):

- ``plain``: every fusion layer updates every token and each network call encodes its map tokens
  (the forward before these savings; the last layer's map-token updates are computed and dropped);
- ``agents_last``: the last fusion layer updates only the agent tokens (the network's forward);
- ``map_cache``: ``agents_last`` through :class:`mind.model.map_cache.CachedMapPredictor`, warmed by
  one build, as every planning cycle after the first of an episode sees it.

Every variant's tree is checked against ``plain``'s (same structure, means within 1e-3 m) before
anything is timed. Reports the median tree-build and network wall time per variant and scene, and
the speed-up over ``plain``; then the network forward alone, ``plain`` against ``agents_last``
(interleaved), on the forward benchmark's scene (``benchmarks/bench_model.py``: 50 agents /
150 map tokens) at batch 1 and 32. Writes ``results/benchmarks/reuse.{md,json}``.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np
import torch
from hydra.utils import instantiate

from benchmarks import quiet
from benchmarks.bench_model import random_scene_batch
from mind.data.index import ScenarioIndex
from mind.model.layers import FusionTransformer
from mind.model.map_cache import CachedMapPredictor
from mind.report.records import atomic_write_json, atomic_write_text
from mind.tasks.closed_loop import compose_closed_loop, split_planner_guard
from mind.tree.builder import build_tree
from mind.tree.observation import root_observation_from_scenario

REPO = Path(__file__).resolve().parents[1]
AV2 = Path(os.environ.get("MIND_AV2_SAMPLES", REPO.parent / "shared" / "av2_samples"))
OUT = REPO / "results" / "benchmarks"
VARIANTS = ("plain", "agents_last", "map_cache")


class _EveryTokenFusion(torch.nn.Module):
    """The fusion stack with every layer updating every token (the reference path)."""

    def __init__(self, fusion: FusionTransformer) -> None:
        super().__init__()
        self.inner = fusion

    def forward(self, node, edge, key_mask, neighbors=None, num_outputs=None):
        out = self.inner(node, edge, key_mask, neighbors)
        return out if num_outputs is None else out[:, :num_outputs]


class _PlainPredictor:
    """The network with :class:`_EveryTokenFusion` swapped in for the duration of each call."""

    def __init__(self, net) -> None:
        self.net = net
        self.fusion = _EveryTokenFusion(net.fusion)

    @property
    def history_read_steps(self):  # the same pseudo-observation window as the other variants
        return self.net.history_read_steps

    def __call__(self, inputs, use_route=True, num_steps=None):
        original = self.net.fusion
        self.net.fusion = self.fusion
        try:
            return self.net(inputs, use_route=use_route, num_steps=num_steps)
        finally:
            self.net.fusion = original

    def parameters(self):
        return self.net.parameters()


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ckpt", type=Path, default=REPO / "checkpoints" / "mind_cpu.ckpt")
    parser.add_argument("--repeats", type=int, default=5, help="timed builds per variant and scene")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--out", type=Path, default=OUT)
    argv = sys.argv[1:] if argv is None else list(argv)
    quiet.add_argument(parser)
    args = parser.parse_args(argv)
    from mind.model.lit_module import load_predictor

    torch.set_num_threads(args.threads)
    load_before = quiet.wait_for_quiet(args.quiet_load, args.quiet_timeout)
    net = load_predictor(args.ckpt).eval()
    cfg = compose_closed_loop(["planner=aime", "predictor=constant_velocity"])
    node, _ = split_planner_guard(cfg)
    tree_cfg = instantiate(node).keywords["tree"]
    features = instantiate(cfg.data.features)
    index = ScenarioIndex(AV2)
    roots = {sid[:8]: root_observation_from_scenario(index.load_id(sid), features) for sid in index.scenario_ids}
    predictors = {"plain": _PlainPredictor(net), "agents_last": net, "map_cache": CachedMapPredictor(net)}
    times = {v: {s: [] for s in roots} for v in VARIANTS}
    net_times = {v: {s: [] for s in roots} for v in VARIANTS}
    nodes = {}
    with torch.no_grad():
        for scene, root in roots.items():  # warm-up and the equality check
            ref = build_tree(predictors["plain"], root, tree_cfg).tree
            nodes[scene] = ref.num_nodes
            for v in VARIANTS[1:]:
                tree = build_tree(predictors[v], root, tree_cfg).tree
                if tree.num_nodes != ref.num_nodes or not np.array_equal(tree.parent, ref.parent):
                    raise AssertionError(f"{v} on {scene}: tree structure differs from the plain forward's")
                err = float(np.abs(tree.means - ref.means).max())
                if err > 1e-3:
                    raise AssertionError(f"{v} on {scene}: means differ from the plain forward's by {err:.2e} m")
        for _ in range(args.repeats):
            for scene, root in roots.items():
                for v in VARIANTS:
                    t0 = time.perf_counter()
                    res = build_tree(predictors[v], root, tree_cfg)
                    times[v][scene].append(time.perf_counter() - t0)
                    net_times[v][scene].append(sum(res.stats.network_time_s))
        forward = {}
        for batch in (1, 32):
            x = random_scene_batch(batch)
            torch.testing.assert_close(predictors["plain"](x).means, net(x).means, atol=1e-4, rtol=1e-4)
            ts = {"plain": [], "agents_last": []}
            for _ in range(3 * args.repeats + 2):
                for v in ts:
                    t0 = time.perf_counter()
                    predictors[v](x)
                    ts[v].append(time.perf_counter() - t0)
            forward[batch] = {v: float(np.median(t[2:])) * 1e3 for v, t in ts.items()}
    med = lambda xs: float(np.median(xs)) * 1e3  # noqa: E731
    rows = [{"scene": s, "nodes": nodes[s], **{f"{v}_ms": med(times[v][s]) for v in VARIANTS},
             **{f"{v}_network_ms": med(net_times[v][s]) for v in VARIANTS}} for s in roots]
    overall = {v: med([t for s in roots for t in times[v][s]]) for v in VARIANTS}
    meta = {"ckpt": str(args.ckpt), "threads": args.threads, "repeats": args.repeats, "load_average_1min": load_before,
            "machine": platform.processor() or platform.machine(), "torch": torch.__version__,
            "date": time.strftime("%Y-%m-%d %H:%M:%S")}
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(args.out / "reuse.json", {"meta": meta, "rows": rows, "overall_ms": overall,
                                                "forward_ms": forward})
    lines = [
        "# Tree building: what the network re-uses (A/B, interleaved)",
        "",
        f"- command: `{' '.join(['python -m benchmarks.bench_reuse', *(argv or [])])}`",
        f"- network: {args.ckpt.name}; torch threads {args.threads}; {args.repeats} timed builds per variant and scene, "
        f"interleaved; the MIND planner's tree settings (`conf/planner/aime.yaml`), root of each AV2 demo",
        f"- machine: {meta['machine']}, torch {meta['torch']}, {meta['date']}; 1-min load average {load_before:.2f} before the run",
        "- every variant's trees were checked equal to `plain`'s (structure; means within 1e-3 m) first",
        "",
        "| scene | tree nodes | " + " | ".join(f"{v} build (network) ms" for v in VARIANTS) + " |",
        "| --- | ---: | " + " | ".join("---:" for _ in VARIANTS) + " |",
    ]
    for r in rows:
        lines.append(f"| {r['scene']} | {r['nodes']} | "
                     + " | ".join(f"{r[f'{v}_ms']:.0f} ({r[f'{v}_network_ms']:.0f})" for v in VARIANTS) + " |")
    lines += ["", "Median over every scene and repeat: "
              + ", ".join(f"{v} {overall[v]:.0f} ms ({overall['plain'] / overall[v]:.2f}x plain)" for v in VARIANTS) + "."]
    lines += ["", f"Network forward alone (50 agents / 150 map tokens, median of {3 * args.repeats} interleaved calls):", "",
              "| batch | plain (ms) | agents_last (ms) | agents_last / plain |", "| ---: | ---: | ---: | ---: |"]
    for batch, f in forward.items():
        lines.append(f"| {batch} | {f['plain']:.1f} | {f['agents_last']:.1f} | {f['agents_last'] / f['plain']:.2f} |")
    atomic_write_text(args.out / "reuse.md", "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
