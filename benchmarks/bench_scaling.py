"""How the network's forward grows with the scene: agents x map tokens, batch 1 and an AIME depth.

    python -m benchmarks.bench_scaling [--ckpt checkpoints/mind_cpu.ckpt] [--agents 8,32,64,128]
                                       [--lanes 32,128,256] [--batch 6] [--repeats 10]

For every (agents, map tokens) pair the forward of the planner's network (eval, inference mode,
``--threads`` torch threads) is timed on random scenes (:func:`benchmarks.bench_model.random_scene_batch`)
at batch 1 and at ``--batch`` scenes that share one map (an AIME depth of pseudo-observations:
the same lane tokens, other agents), with the tokens' memory footprint (the fusion's
``[B, N, M, D]`` memories dominate) and the process's peak RSS. Writes
``results/benchmarks/scaling.{md,json,png}``: median ms per call against agents, one line per
map-token count.
"""

from __future__ import annotations

import argparse
import logging
import platform
import resource
import sys
import time
from pathlib import Path

import torch

from benchmarks.bench_closed_loop import _predictor
from benchmarks.bench_model import _summary, _timed, random_scene_batch
from mind.data.features import relative_pose_encoding
from mind.report.records import atomic_write_json, atomic_write_text

log = logging.getLogger("benchmarks.bench_scaling")
REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "results" / "benchmarks"


def shared_map_batch(batch: int, agents: int, lanes: int, seed: int = 0):
    """``batch`` scenes with scene 0's map tokens and lane poses and their own agents."""
    x = random_scene_batch(batch, seed, agents, lanes)
    rep = lambda t: t[:1].expand(batch, *t.shape[1:]).clone()  # noqa: E731
    x = x.replace(lane_points=rep(x.lane_points), lane_attr=rep(x.lane_attr), lane_pose=rep(x.lane_pose))
    pose = torch.cat([x.agent_pose, x.lane_pose], 1)
    return x.replace(rpe=relative_pose_encoding(pose, torch.cat([x.agent_mask, x.lane_mask], 1)))


def _ints(text: str) -> list[int]:
    return [int(v) for v in text.split(",") if v]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ckpt", type=Path, default=REPO / "checkpoints" / "mind_cpu.ckpt")
    parser.add_argument("--agents", type=_ints, default=[8, 32, 64, 128])
    parser.add_argument("--lanes", type=_ints, default=[32, 128, 256])
    parser.add_argument("--batch", type=int, default=6, help="scenes sharing one map (an AIME depth)")
    parser.add_argument("--repeats", type=int, default=10)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--out", type=Path, default=OUT)
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    torch.set_num_threads(args.threads)
    net, label = _predictor(args.ckpt if args.ckpt.is_file() else None)
    c = net.config
    rows = []
    for lanes in args.lanes:
        for agents in args.agents:
            n = agents + lanes
            m = min(c.num_neighbors, n) if c.num_neighbors > 0 else n
            row = {"agents": agents, "lanes": lanes, "tokens": n, "keys_per_token": m,
                   # fusion memories m_ij [B, N, M, D] float32, per scene
                   "memory_mb_per_scene": n * m * c.d_model * 4 / 1e6}
            for key, x in (("batch1", random_scene_batch(1, 0, agents, lanes)),
                           (f"batch{args.batch}_shared_map", shared_map_batch(args.batch, agents, lanes))):
                with torch.inference_mode():
                    stats = _summary(_timed(lambda x=x: net(x), args.repeats))
                row[key] = stats
            rows.append(row)
            log.info("%d agents / %d lanes: %.1f ms (batch 1), %.1f ms (batch %d, one map)", agents, lanes,
                     row["batch1"]["median_ms"], row[f"batch{args.batch}_shared_map"]["median_ms"], args.batch)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    meta = {"command": "python -m benchmarks.bench_scaling " + " ".join(argv), "network": label,
            "threads": args.threads, "machine": platform.processor() or platform.machine(), "torch": torch.__version__,
            "date": time.strftime("%Y-%m-%d %H:%M:%S"), "peak_rss_mb": peak, "batch": args.batch}
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(args.out / "scaling.json", {"meta": meta, "rows": rows})
    shared = f"batch{args.batch}_shared_map"
    lines = ["# Forward cost against scene size (`benchmarks/bench_scaling.py`)", "",
             f"- command: `{meta['command'].rstrip()}`", f"- network: {label}; torch threads: {args.threads}",
             f"- machine: {meta['machine']}, torch {meta['torch']}, {meta['date']}; peak RSS {peak:.0f} MB", "",
             f"| agents | map tokens | keys / token | fusion memory per scene (MB) | batch 1 median (ms) | "
             f"batch {args.batch}, one map: median (ms) | per scene (ms) |",
             "| ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for r in rows:
        lines.append(f"| {r['agents']} | {r['lanes']} | {r['keys_per_token']} | {r['memory_mb_per_scene']:.1f} | "
                     f"{r['batch1']['median_ms']:.1f} | {r[shared]['median_ms']:.1f} | "
                     f"{r[shared]['median_ms'] / args.batch:.1f} |")
    atomic_write_text(args.out / "scaling.md", "\n".join(lines) + "\n")
    _plot(args.out / "scaling.png", rows, shared, args.batch)
    log.info("wrote %s", args.out / "scaling.md")
    return 0


def _plot(path: Path, rows: list[dict], shared: str, batch: int) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(9, 3.4), sharey=True)
    for ax, key, title in ((axes[0], "batch1", "batch 1"), (axes[1], shared, f"batch {batch}, one map (per call)")):
        for lanes in sorted({r["lanes"] for r in rows}):
            sel = [r for r in rows if r["lanes"] == lanes]
            ax.plot([r["agents"] for r in sel], [r[key]["median_ms"] for r in sel], "o-", label=f"{lanes} map tokens")
        ax.set_xscale("log", base=2)
        ax.set_yscale("log")
        ax.set_xlabel("agents")
        ax.set_title(title, fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("forward median (ms)")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


if __name__ == "__main__":
    raise SystemExit(main())
