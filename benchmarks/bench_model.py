"""Scene predictor benchmark: parameters, forward latency, training throughput, memory.

    python -m benchmarks.bench_model [--quick]

Forward latency: one scene of 50 agents / 150 lanes (the DESIGN §9 budget: well under 50 ms
on a laptop CPU core pair), ``model=cpu`` and the closed-loop planners' ``model=planner`` at batch 1
and 32, ``model=paper`` at batch 1, ``torch.set_num_threads(2)``, eval mode, no grad. Training throughput: AdamW steps of the CPU model on cached synthetic scenes from
``mind.data.datamodule.SceneDataModule`` (data-loading share = time waiting for the next batch
/ total step time; with ``num_workers=0`` and with one prefetching worker). Peak memory: the process's max RSS. Writes
results/benchmarks/model.md and model.json.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import platform
import resource
import statistics
import tempfile
import time
from pathlib import Path

import torch
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate

from benchmarks import quiet
from mind.data.batch import AGENT_FEAT_DIM, LANE_ATTR_DIM, LANE_POINT_FEAT_DIM, ROUTE_FEAT_DIM, SceneInputs
from mind.data.features import relative_pose_encoding
from mind.model.losses import prediction_loss

log = logging.getLogger("benchmarks.bench_model")
REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "results" / "benchmarks"
NUM_AGENTS, NUM_LANES, HIST, FUT, POINTS, ROUTE = 50, 150, 50, 60, 20, 20


def random_scene_batch(batch: int, seed: int = 0, agents: int = NUM_AGENTS, lanes: int = NUM_LANES) -> SceneInputs:
    """Scenes of ``agents`` agents / ``lanes`` lanes (default 50 / 150) with valid masks and an RPE
    computed from random poses."""
    g = torch.Generator().manual_seed(seed)
    b, a, ln = batch, agents, lanes
    pose = torch.cat([torch.rand(b, a + ln, 2, generator=g) * 200 - 100,
                      torch.rand(b, a + ln, 1, generator=g) * 2 * math.pi - math.pi], -1)
    pose[:, 0] = 0.0
    mask = torch.ones(b, a + ln, dtype=torch.bool)
    hist = torch.randn(b, a, HIST, AGENT_FEAT_DIM, generator=g)
    hist[..., 6] = 1.0
    return SceneInputs(
        agent_hist=hist, agent_type=torch.zeros(b, a, dtype=torch.long), agent_pose=pose[:, :a],
        agent_mask=mask[:, :a], agent_track_index=torch.arange(a).expand(b, a),
        lane_points=torch.randn(b, ln, POINTS, LANE_POINT_FEAT_DIM, generator=g),
        lane_attr=torch.rand(b, ln, LANE_ATTR_DIM, generator=g), lane_pose=pose[:, a:], lane_mask=mask[:, a:],
        rpe=relative_pose_encoding(pose, mask), route_points=torch.randn(b, ROUTE, ROUTE_FEAT_DIM, generator=g),
        route_mask=torch.ones(b, dtype=torch.bool), fut_pos=torch.randn(b, a, FUT, 2, generator=g) * 10,
        fut_valid=torch.ones(b, a, FUT, dtype=torch.bool), scored_mask=mask[:, :a].clone(),
        origin=torch.zeros(b, 3, dtype=torch.float64), kind=torch.zeros(b, dtype=torch.long),
    )


def _compose(overrides: list[str]):
    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        return compose(config_name="train", overrides=overrides)


def _timed(fn, repeats: int, warmup: int = 2) -> list[float]:
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) * 1e3)
    return times


def _summary(times: list[float]) -> dict[str, float]:
    s = sorted(times)
    return {"median_ms": statistics.median(s), "p90_ms": s[min(len(s) - 1, int(0.9 * len(s)))], "min_ms": s[0],
            "runs": len(s)}


def bench_forward(model: str, batches: tuple[int, ...], repeats: int) -> dict:
    cfg = _compose([f"model={model}"])
    torch.manual_seed(0)
    net = instantiate(cfg.model.net).eval()
    c = net.config
    out = {"model": model, "params": sum(p.numel() for p in net.parameters()), "forward": {},
           "config": {"d_model": c.d_model, "d_edge": c.d_edge, "num_fusion_layers": c.num_fusion_layers,
                      "num_heads": c.num_heads, "num_neighbors": c.num_neighbors, "num_modes": c.num_modes,
                      "history_steps": c.history_steps}}
    for b in batches:
        x = random_scene_batch(b)
        with torch.inference_mode():
            times = _timed(lambda x=x: net(x), repeats if b == 1 else max(3, repeats // 6))
        stats = _summary(times)
        stats["per_scene_ms"] = stats["median_ms"] / b
        out["forward"][str(b)] = stats
        log.info("%s batch %d: %.1f ms median", model, b, stats["median_ms"])
    return out


def bench_training(steps: int, batch_size: int, num_train: int, num_workers: int = 0) -> dict:
    """AdamW steps of the CPU model on cached synthetic scenes (data generated once, untimed).

    With ``num_workers=0`` the loader runs in the training process (the share is the full cost
    of reading and collating a batch); with workers it prefetches in parallel and the share is the
    time the step still waits for its batch (what "compute-bound" means)."""
    cache = tempfile.mkdtemp(prefix="bench_model_cache_")
    cfg = _compose([
        "model=cpu", f"data.cache_dir={cache}", f"data.batch_size={batch_size}", f"data.num_workers={num_workers}",
        f"data.synthetic.num_train={num_train}", "data.synthetic.num_val=2", "data.synthetic.num_test=2",
    ])
    dm = instantiate(cfg.data)
    t0 = time.perf_counter()
    dm.prepare_data()
    dm.setup("fit")
    prepare_s = time.perf_counter() - t0
    torch.manual_seed(0)
    module = instantiate(cfg.model, _recursive_=False)
    opt = torch.optim.AdamW(module.parameters(), lr=1e-3)
    loader = dm.train_dataloader()
    data_s = compute_s = 0.0
    done = scenes = 0
    shapes = None
    while done < steps:
        it = iter(loader)
        while done < steps:
            t0 = time.perf_counter()
            try:
                batch = next(it)
            except StopIteration:
                break
            t1 = time.perf_counter()
            terms = prediction_loss(module.net(batch), batch, module.loss_config)
            opt.zero_grad()
            terms.total.backward()
            torch.nn.utils.clip_grad_norm_(module.parameters(), 5.0)
            opt.step()
            t2 = time.perf_counter()
            if done >= 2:  # skip warm-up steps
                data_s += t1 - t0
                compute_s += t2 - t1
                scenes += batch.batch_size
            shapes = (batch.num_agents, batch.num_lanes)
            done += 1
    total = data_s + compute_s
    return {"steps_timed": max(done - 2, 0), "batch_size": batch_size, "scenes_per_s": scenes / total,
            "data_share": data_s / total, "ms_per_step": 1e3 * total / max(done - 2, 1),
            "padded_agents_lanes": list(shapes or ()), "cache_prepare_s": prepare_s, "num_train": num_train,
            "num_workers": num_workers}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="fewer repeats (smoke run)")
    quiet.add_argument(parser)
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    torch.set_num_threads(2)
    repeats = 5 if args.quick else 30
    t_start = time.perf_counter()
    load_before = quiet.wait_for_quiet(args.quiet_load, args.quiet_timeout)
    forward = [bench_forward("cpu", (1, 32), repeats), bench_forward("planner", (1, 32), repeats),
               bench_forward("paper", (1,), max(3, repeats // 3))]
    steps, num_train = (6, 48) if args.quick else (30, 96)
    training = bench_training(steps=steps, batch_size=8, num_train=num_train)
    training_workers = bench_training(steps=steps, batch_size=8, num_train=num_train, num_workers=1)
    peak_rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    record = {
        "benchmark": "model", "command": "python -m benchmarks.bench_model" + (" --quick" if args.quick else ""),
        "torch": torch.__version__, "threads": torch.get_num_threads(), "cpu": platform.processor() or platform.machine(),
        "scene": {"agents": NUM_AGENTS, "lanes": NUM_LANES}, "forward": forward, "training_cpu_model": training,
        "training_cpu_model_1_worker": training_workers,
        "peak_rss_mb": peak_rss_mb, "wall_s": time.perf_counter() - t_start, "load_avg_1min": load_before,
    }
    OUT.mkdir(parents=True, exist_ok=True)
    tmp = OUT / "model.json.tmp"
    tmp.write_text(json.dumps(record, indent=2))
    tmp.replace(OUT / "model.json")
    lines = [
        "# Scene predictor benchmark", "",
        f"Command: `{record['command']}` — torch {record['torch']}, {record['threads']} threads, "
        f"CPU `{record['cpu']}`, 1-min load average {record['load_avg_1min']:.1f} before the run "
        "(a shared machine: other processes inflate median/p90; min is the least disturbed run).", "",
        f"Forward latency, one scene = {NUM_AGENTS} agents / {NUM_LANES} lanes, eval, no grad:", "",
        "| model | params | batch | median ms | p90 ms | min ms | median ms / scene |", "|---|---|---|---|---|---|---|",
    ]
    for f in forward:
        for b, s in f["forward"].items():
            lines.append(f"| {f['model']} | {f['params']:,} | {b} | {s['median_ms']:.1f} | {s['p90_ms']:.1f} "
                         f"| {s['min_ms']:.1f} | {s['per_scene_ms']:.2f} |")
    lines += ["", "Configs: " + "; ".join(
        f"`{f['model']}` d={f['config']['d_model']}, edge={f['config']['d_edge']}, "
        f"{f['config']['num_fusion_layers']} fusion layers x {f['config']['num_heads']} heads, "
        f"keys/token={f['config']['num_neighbors'] or 'all'}, history steps={f['config']['history_steps'] or 'all'}, "
        f"K={f['config']['num_modes']}" for f in forward)]
    lines += ["", "Training (CPU model, AdamW, cached synthetic scenes):", ""]
    for tr in (training, training_workers):
        lines += [
            f"- num_workers={tr['num_workers']}: {tr['scenes_per_s']:.1f} scenes/s at batch {tr['batch_size']} "
            f"({tr['ms_per_step']:.0f} ms/step, {tr['steps_timed']} steps timed; padded to "
            f"{tr['padded_agents_lanes']} agents/lanes); data-loading share of step time "
            f"{100 * tr['data_share']:.1f}%" + (" (reading + collating in the training process)" if tr["num_workers"] == 0
                                                  else " (waiting for the prefetched batch)"),
        ]
    lines += [
        f"- peak RSS of the benchmark process: {peak_rss_mb:.0f} MB", "",
        "The paper model (full attention over all token pairs) is meant for GPUs; at batch 32 on CPU its",
        "pairwise memories alone need several GB, so only batch 1 is timed here.", "",
    ]
    (OUT / "model.md.tmp").write_text("\n".join(lines))
    (OUT / "model.md.tmp").replace(OUT / "model.md")
    log.info("wrote %s and %s", OUT / "model.md", OUT / "model.json")


if __name__ == "__main__":
    main()
