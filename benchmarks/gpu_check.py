"""One prepared accelerator check (≤ 10 minutes): training throughput, forward latency and a MIND cycle.

    python -m benchmarks.gpu_check [--device cuda] [--steps 300] [--out results/benchmarks]

For the session that has a GPU lent for a few minutes; on a machine without one it refuses
unless ``--device cpu`` is given (the smoke run of the tests). It measures, on ``--device``:

1. **Training**: ``--steps`` AdamW steps of ``model=paper`` (the paper-size network,
   ``conf/model/paper.yaml``) at batch ``--batch`` under bf16 autocast (``trainer=gpu``'s mixed
   precision with bfloat16), on scenes of 50 agents / 150 map tokens
   (:func:`benchmarks.bench_model.random_scene_batch`, the model benchmark's shape budget; the
   loss is the training loss, :func:`mind.model.losses.prediction_loss`). Reports scenes/s after
   warm-up steps, and the loss at the first and last step (it must fall).
2. **Forward latency** of ``model=paper`` and of the shipped CPU network (``conf/model/cpu.yaml``),
   batch 1 and 32, fp32 and bf16, eval mode.
3. **One MIND planning cycle**: ``planner=aime`` in the paper's setting with the shipped checkpoint
   on the device and the tree iLQR on the device (``planner.bridge.device``), the cycles of one
   synthetic intersection episode (median and p95 ms, after one warm-up cycle).

Writes ``<out>/gpu.md`` and ``<out>/gpu.json``.
"""

from __future__ import annotations

import argparse
import json
import logging
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import torch
from hydra.utils import instantiate

from benchmarks.bench_model import _compose, random_scene_batch
from mind.model.losses import prediction_loss

log = logging.getLogger("benchmarks.gpu_check")
REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "results" / "benchmarks"


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def _timed_ms(fn, device: torch.device, repeats: int, warmup: int = 3) -> list[float]:
    for _ in range(warmup):
        fn()
    _sync(device)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        _sync(device)
        times.append((time.perf_counter() - t0) * 1e3)
    return times


def bench_training(device: torch.device, steps: int, batch: int, warmup: int = 5) -> dict:
    """``steps`` AdamW steps of ``model=paper`` under bf16 autocast on ``device``."""
    cfg = _compose(["model=paper"])
    torch.manual_seed(0)
    module = instantiate(cfg.model, _recursive_=False).to(device)
    opt = torch.optim.AdamW(module.parameters(), lr=1e-4)
    batches = [random_scene_batch(batch, seed=s).to(device) for s in range(4)]
    losses, t_start = [], None
    for step in range(steps + warmup):
        if step == warmup:
            _sync(device)
            t_start = time.perf_counter()
        x = batches[step % len(batches)]
        with torch.autocast(device_type=device.type, dtype=torch.bfloat16):
            terms = prediction_loss(module.net(x), x, module.loss_config)
        opt.zero_grad(set_to_none=True)
        terms.total.backward()
        torch.nn.utils.clip_grad_norm_(module.parameters(), 5.0)
        opt.step()
        losses.append(float(terms.total.detach()))
    _sync(device)
    wall = time.perf_counter() - t_start
    return {"model": "paper", "params": sum(p.numel() for p in module.parameters()), "batch": batch, "steps": steps,
            "scenes_per_s": steps * batch / wall, "ms_per_step": 1e3 * wall / steps, "loss_first": losses[0],
            "loss_last": float(np.mean(losses[-5:])),
            "peak_mem_mb": torch.cuda.max_memory_allocated(device) / 2**20 if device.type == "cuda" else None}


def bench_forward(device: torch.device, model: str, repeats: int) -> dict:
    cfg = _compose([f"model={model}"])
    torch.manual_seed(0)
    net = instantiate(cfg.model.net).eval().to(device)
    out = {}
    for b in (1, 32):
        x = random_scene_batch(b).to(device)
        for precision in ("fp32", "bf16"):
            def run(x=x, precision=precision):
                with torch.inference_mode(), torch.autocast(device_type=device.type, dtype=torch.bfloat16,
                                                            enabled=precision == "bf16"):
                    net(x)
            times = _timed_ms(run, device, repeats if b == 1 else max(5, repeats // 4))
            out[f"b{b}_{precision}"] = {"median_ms": statistics.median(times), "per_scene_ms": statistics.median(times) / b}
    return out


def bench_cycle(device: torch.device, cycles: int) -> dict:
    """The cycles of one synthetic intersection episode of ``planner=aime`` with the network and
    the tree iLQR on ``device``."""
    from mind.data.synthetic import generate_scenario
    from mind.sim.agents import AgentsConfig
    from mind.sim.env import SimConfig, SimEnv
    from mind.tasks.closed_loop import compose_closed_loop, planner_factory

    cfg = compose_closed_loop(["planner=aime", f"planner.bridge.device={device}"])

    def load():
        return instantiate(cfg.predictor).eval().to(device)

    planner = planner_factory(cfg, load, 0.0)()
    env = SimEnv(generate_scenario("intersection", 3), SimConfig(ego_box_offset_m=0.0), AgentsConfig())
    state = env.reset()
    times = []
    for k in range(cycles + 1):
        t0 = time.perf_counter()
        out = planner.plan(env.observe(state))
        _sync(device)
        if k > 0:  # the first cycle warms up
            times.append((time.perf_counter() - t0) * 1e3)
        state = env.step(state, out.control)
    return {"planner": "aime (paper setting)", "cycles": len(times), "median_ms": statistics.median(times),
            "p95_ms": float(np.percentile(times, 95))}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", default="cuda")
    parser.add_argument("--steps", type=int, default=300, help="timed training steps")
    parser.add_argument("--batch", type=int, default=32)
    parser.add_argument("--repeats", type=int, default=50, help="timed batch-1 forwards per setting")
    parser.add_argument("--cycles", type=int, default=20, help="timed MIND planning cycles")
    parser.add_argument("--out", type=Path, default=OUT)
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    device = torch.device(args.device)
    if device.type == "cuda" and not torch.cuda.is_available():
        raise SystemExit("gpu_check: no CUDA device here (pass --device cpu for a smoke run)")
    t0 = time.perf_counter()
    report = {"device": torch.cuda.get_device_name(device) if device.type == "cuda" else platform.processor() or "cpu",
              "torch": torch.__version__, "date": time.strftime("%Y-%m-%d %H:%M:%S"), "command": " ".join(argv)}
    report["training"] = bench_training(device, args.steps, args.batch)
    log.info("training: %.0f scenes/s", report["training"]["scenes_per_s"])
    report["forward"] = {m: bench_forward(device, m, args.repeats) for m in ("paper", "cpu")}
    report["cycle"] = bench_cycle(device, args.cycles)
    log.info("MIND cycle: %.1f ms median", report["cycle"]["median_ms"])
    report["wall_s"] = time.perf_counter() - t0
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "gpu.json").write_text(json.dumps(report, indent=1) + "\n")
    tr, cy = report["training"], report["cycle"]
    lines = ["# Accelerator check", "", f"- command: `python -m benchmarks.gpu_check {report['command']}`".rstrip(),
             f"- device: {report['device']}; torch {report['torch']}; {report['date']}; {report['wall_s']:.0f} s in all", "",
             f"**Training** (`model=paper`, {tr['params']:,} parameters, batch {tr['batch']}, bf16 autocast, "
             f"{tr['steps']} timed steps on 50-agent / 150-token scenes): **{tr['scenes_per_s']:.0f} scenes/s** "
             f"({tr['ms_per_step']:.1f} ms per step); loss {tr['loss_first']:.2f} -> {tr['loss_last']:.2f}"
             + (f"; peak memory {tr['peak_mem_mb']:.0f} MB" if tr["peak_mem_mb"] else "") + ".", "",
             "**Forward latency** (eval, median ms; per scene at batch 32):", "",
             "| model | b1 fp32 | b1 bf16 | b32 fp32 (per scene) | b32 bf16 (per scene) |", "|---|---:|---:|---:|---:|"]
    for m, f in report["forward"].items():
        lines.append(f"| {m} | {f['b1_fp32']['median_ms']:.1f} | {f['b1_bf16']['median_ms']:.1f} | "
                     f"{f['b32_fp32']['median_ms']:.1f} ({f['b32_fp32']['per_scene_ms']:.2f}) | "
                     f"{f['b32_bf16']['median_ms']:.1f} ({f['b32_bf16']['per_scene_ms']:.2f}) |")
    lines += ["", f"**MIND planning cycle** ({cy['planner']}, shipped checkpoint, network and tree iLQR on the device, "
              f"{cy['cycles']} cycles of one synthetic intersection): median {cy['median_ms']:.1f} ms, p95 {cy['p95_ms']:.1f} ms.", ""]
    (args.out / "gpu.md").write_text("\n".join(lines))
    log.info("wrote %s", args.out / "gpu.md")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
