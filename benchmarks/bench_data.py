"""Data throughput: synthetic scenes generated per second and scene tensors built per second.

``python -m benchmarks.bench_data [--quick]`` measures, in one process with one torch thread:

* synthetic generation (``mind.data.synthetic.generate_scenario``) per kind, scenes/s;
* scene-tensor building (``build_scene_inputs`` on a batch of scenes, map tokens included) on the
  AV2 samples, on synthetic scenes of each kind and on a reference scene of 30 agents / 100 lanes;
  also with map tokens precomputed (the AIME re-prediction case, where the map is shared);
* ``build_from_states`` for an AIME-sized batch (M = 60 pseudo-observations of one scene);
* reading a cached scene back (``FeatureCache.load``, RPE recomputed).

Rates are per core: the best of several repeats of process CPU time (the machine may be shared,
which inflates wall time but much less the CPU time of this process); wall-clock rates of the
same runs are reported beside them. Writes ``results/benchmarks/data.{md,json}``.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import platform
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from mind.data.cache import FeatureCache
from mind.data.features import (
    FeatureConfig,
    build_from_states,
    build_map_tokens,
    build_scene_inputs,
    select_agents,
)
from mind.data.scenario import Crosswalks, LaneGraph, Polylines, Scenario, ScenarioMap, Tracks
from mind.types import DT_S, EGO_TRACK_ID, NUM_TOTAL_STEPS, LaneType, ObjectType, ScenarioKind, TrackCategory

log = logging.getLogger(__name__)
RESULTS = Path(__file__).resolve().parents[1] / "results" / "benchmarks"
AV2_SAMPLES = Path(os.environ.get("MIND_AV2_SAMPLES", Path(__file__).resolve().parents[2] / "shared" / "av2_samples"))
TARGET_SYNTHETIC_PER_S = 50.0
TARGET_TENSORS_PER_S = 200.0


@dataclass(frozen=True)
class Rate:
    """Items per second from the best repeat (CPU time and wall time of the same repeat)."""

    items: int
    cpu_s: float
    wall_s: float

    @property
    def per_s_cpu(self) -> float:
        return self.items / self.cpu_s

    @property
    def per_s_wall(self) -> float:
        return self.items / self.wall_s

    def as_dict(self) -> dict[str, float]:
        return {"items": self.items, "per_s_cpu": round(self.per_s_cpu, 1), "per_s_wall": round(self.per_s_wall, 1),
                "ms_per_item_cpu": round(1e3 * self.cpu_s / self.items, 3)}


def measure(fn: Callable[[], object], items: int, repeats: int) -> Rate:
    fn()  # warm-up
    best: tuple[float, float] | None = None
    for _ in range(repeats):
        c0, w0 = time.process_time(), time.perf_counter()
        fn()
        c, w = time.process_time() - c0, time.perf_counter() - w0
        if best is None or c < best[0]:
            best = (c, w)
    assert best is not None
    return Rate(items, max(best[0], 1e-9), max(best[1], 1e-9))


def reference_scene(num_agents: int = 30, rows: int = 5, segments: int = 20, seed: int = 0) -> Scenario:
    """A 200 m road of ``rows x segments`` 10 m lane segments (100 lanes, all within the lane
    radius of the ego at its middle) with ``num_agents`` constant-velocity vehicles (ego included)
    and one crosswalk: the scene size the targets refer to."""
    rng = np.random.default_rng(seed)
    width, seg_len, x0 = 3.5, 10.0, -100.0
    cl, left, right, succ = [], [], [], []
    for i in range(rows):
        for k in range(segments):
            xs = np.linspace(x0 + k * seg_len, x0 + (k + 1) * seg_len, 6)
            y = i * width + 0.02 * (xs - x0) * np.sin(0.01 * xs)
            cl.append(np.stack([xs, y], -1))
            left.append(np.stack([xs, y + width / 2], -1))
            right.append(np.stack([xs, y - width / 2], -1))
            if k + 1 < segments:
                succ.append((i * segments + k, i * segments + k + 1))
    n = rows * segments
    idx = np.arange(n)
    row = idx // segments
    succ_arr = np.array(succ, dtype=np.int64)
    lanes = LaneGraph(
        lane_ids=idx + 1, centerlines=Polylines.from_list(cl), left_boundaries=Polylines.from_list(left),
        right_boundaries=Polylines.from_list(right), is_intersection=np.zeros(n, dtype=bool),
        lane_types=np.full(n, int(LaneType.VEHICLE)), successors=succ_arr, predecessors=succ_arr[:, ::-1].copy(),
        left_neighbors=np.where(row + 1 < rows, idx + segments, -1), right_neighbors=np.where(row > 0, idx - segments, -1),
        left_mark_types=np.array(["DASHED_WHITE"] * n), right_mark_types=np.array(["DASHED_WHITE"] * n),
    )  # fmt: skip
    crosswalks = Crosswalks(ids=np.array([1]), edge1=np.array([[[60.0, -3.0], [60.0, 17.0]]]),
                            edge2=np.array([[[63.0, -3.0], [63.0, 17.0]]]))
    steps = np.arange(NUM_TOTAL_STEPS) - 49
    x_now = np.r_[0.0, rng.uniform(-90, 90, num_agents - 1)]
    lane_now = np.r_[0, rng.integers(0, rows, num_agents - 1)]
    speed = np.r_[10.0, rng.uniform(5, 15, num_agents - 1)]
    pos = np.stack([x_now[:, None] + speed[:, None] * steps * DT_S, np.broadcast_to(lane_now[:, None] * width, (num_agents, len(steps)))], -1)
    cats = np.full(num_agents, int(TrackCategory.UNSCORED_TRACK))
    cats[1] = int(TrackCategory.FOCAL_TRACK)
    cats[2:6] = int(TrackCategory.SCORED_TRACK)
    tracks = Tracks(
        track_ids=np.array([EGO_TRACK_ID] + [f"v{i}" for i in range(1, num_agents)]),
        object_types=np.full(num_agents, int(ObjectType.VEHICLE)), categories=cats, positions=pos,
        headings=np.zeros((num_agents, len(steps))), velocities=np.stack([speed[:, None] * np.ones(len(steps)), 0 * pos[..., 1]], -1),
        valid=np.ones((num_agents, len(steps)), dtype=bool),
    )  # fmt: skip
    return Scenario(
        scenario_id="reference-30x100", city="bench", kind=ScenarioKind.HIGHWAY,
        timestamps_ns=(np.arange(NUM_TOTAL_STEPS) * 100_000_000).astype(np.int64), tracks=tracks,
        map=ScenarioMap(lanes=lanes, crosswalks=crosswalks), ego_index=0, focal_index=1, num_observed_steps=50,
    ).validate()  # fmt: skip


def scene_sizes(scenarios: list[Scenario], cfg: FeatureConfig) -> dict[str, float]:
    x = build_scene_inputs(scenarios, cfg)
    return {
        "agents_mean": round(float(x.agent_mask.sum(1).float().mean()), 1),
        "map_tokens_mean": round(float(x.lane_mask.sum(1).float().mean()), 1),
        "tracks_mean": round(float(np.mean([s.tracks.num_agents for s in scenarios])), 1),
        "lanes_mean": round(float(np.mean([s.map.lanes.num_lanes for s in scenarios])), 1),
    }


def tensor_rates(name: str, scenarios: list[Scenario], cfg: FeatureConfig, batch: int, repeats: int) -> dict:
    scs = [scenarios[i % len(scenarios)] for i in range(batch)]
    toks = [build_map_tokens(s.map, cfg) for s in scs]
    full = measure(lambda: build_scene_inputs(scs, cfg), batch, repeats)
    pre = measure(lambda: build_scene_inputs(scs, cfg, map_tokens=toks), batch, repeats)
    log.info("%s: %.0f scene tensors/s per core (%.0f with map tokens precomputed)", name, full.per_s_cpu, pre.per_s_cpu)
    return {"name": name, "batch": batch, **scene_sizes(scenarios, cfg), "full": full.as_dict(), "map_tokens_precomputed": pre.as_dict()}


def aime_rate(scenario: Scenario, cfg: FeatureConfig, m: int, repeats: int) -> dict:
    t = scenario.tracks
    sel = select_agents(scenario, cfg)
    tokens = build_map_tokens(scenario.map, cfg)
    cur = scenario.current_step
    shift = np.arange(m) % 30  # branch times 0..2.9 s: the history shifted with ground truth appended
    steps = (cur - cfg.history_steps + 1) + shift[:, None] + np.arange(cfg.history_steps)[None]
    pos = t.positions[sel][:, steps].transpose(1, 0, 2, 3)
    head = t.headings[sel][:, steps].transpose(1, 0, 2)
    valid = t.valid[sel][:, steps].transpose(1, 0, 2)
    route = np.stack([np.linspace(-50, 250, 30), np.zeros(30)], -1) + t.positions[scenario.ego_index, cur]

    def run() -> object:
        return build_from_states(tokens, pos, head, valid, t.object_types[sel], cfg, route=route)

    rate = measure(run, m, repeats)
    return {"M": m, "agents": len(sel), "calls_per_s_cpu": round(1.0 / rate.cpu_s, 1), **rate.as_dict()}


def machine_info() -> dict[str, object]:
    cpu = platform.processor() or ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {
        "cpu": cpu, "logical_cores": os.cpu_count(), "platform": platform.platform(), "python": sys.version.split()[0],
        "numpy": np.__version__, "torch": torch.__version__, "torch_threads": torch.get_num_threads(),
        "load_avg_1min": round(os.getloadavg()[0], 2) if hasattr(os, "getloadavg") else None,
    }  # fmt: skip


def write_report(result: dict, out_dir: Path) -> None:
    out_dir.mkdir(parents=True, exist_ok=True)
    tmp = out_dir / ".data.json.tmp"
    tmp.write_text(json.dumps(result, indent=2))
    os.replace(tmp, out_dir / "data.json")
    m = result["machine"]
    lines = [
        "# Data throughput (`benchmarks/bench_data.py`)",
        "",
        f"Command: `{result['command']}`  ",
        f"Machine: {m['cpu']}, {m['logical_cores']} logical cores (shared; 1-min load {m['load_avg_1min']}), "
        f"Python {m['python']}, numpy {m['numpy']}, torch {m['torch']} with {m['torch_threads']} thread.  ",
        "Rates are per core: items / process CPU time of the best repeat. The wall-clock rate of the same repeat is given "
        "beside it; on a shared machine (load above the core count) it is lower than the per-core rate because the "
        "process does not get a whole core.",
        "",
        "## Synthetic generation",
        "",
    ]
    gen = result.get("synthetic_generation")
    if gen is None:
        lines.append(f"not measured: {result.get('synthetic_unavailable')}")
    else:
        lines += ["| kind | scenes | scenes/s (CPU) | scenes/s (wall) | ms/scene (CPU) |", "|---|---|---|---|---|"]
        for k, r in gen["per_kind"].items():
            lines.append(f"| {k} | {r['items']} | {r['per_s_cpu']:.1f} | {r['per_s_wall']:.1f} | {r['ms_per_item_cpu']:.1f} |")
        o = gen["overall"]
        lines.append(f"| **all (equal mix)** | {o['items']} | **{o['per_s_cpu']:.1f}** | {o['per_s_wall']:.1f} | {o['ms_per_item_cpu']:.1f} |")
        lines += ["", f"Target >= {TARGET_SYNTHETIC_PER_S:.0f} scenes/s overall: **{'met' if gen['target_met'] else 'NOT met'}**."]
    lines += [
        "",
        "## Scene tensors (`build_scene_inputs`, one batch)",
        "",
        "| scenes | batch | agents | map tokens | tensors/s (CPU) | tensors/s (wall) | ms/scene (CPU) | tensors/s (CPU), map tokens precomputed |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in result["scene_tensors"]:
        f, p = r["full"], r["map_tokens_precomputed"]
        lines.append(
            f"| {r['name']} | {r['batch']} | {r['agents_mean']} | {r['map_tokens_mean']} | **{f['per_s_cpu']:.0f}** | "
            f"{f['per_s_wall']:.0f} | {f['ms_per_item_cpu']:.2f} | {p['per_s_cpu']:.0f} |"
        )
    ref = result["target_scene_tensors"]
    lines += [
        "",
        f"Target >= {TARGET_TENSORS_PER_S:.0f} scene tensors/s per core on the {ref['scene']} scene: "
        f"**{'met' if ref['met'] else 'NOT met'}** ({ref['per_s_cpu']:.0f}/s).",
        "",
        "## Other paths",
        "",
    ]
    a = result["aime_build_from_states"]
    lines.append(
        f"- `build_from_states`, M = {a['M']} pseudo-observations x {a['agents']} agents of one AV2 scene: "
        f"{a['calls_per_s_cpu']:.0f} calls/s ({a['per_s_cpu']:.0f} scenes/s, {1e3 / a['calls_per_s_cpu']:.1f} ms per call)."
    )
    c = result["cache_load"]
    lines.append(f"- `FeatureCache.load` (torch.load + RPE): {c['per_s_cpu']:.0f} scenes/s ({c['ms_per_item_cpu']:.2f} ms/scene).")
    lines.append("")
    tmp = out_dir / ".data.md.tmp"
    tmp.write_text("\n".join(lines))
    os.replace(tmp, out_dir / "data.md")


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer scenes and repeats (smoke run)")
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    torch.set_num_threads(1)
    repeats = 2 if args.quick else 7
    per_kind = 4 if args.quick else 40
    batch = 8 if args.quick else 32
    cfg = FeatureConfig()
    result: dict = {"command": "python -m benchmarks.bench_data" + (" --quick" if args.quick else ""),
                    "machine": machine_info(), "feature_config": cfg.to_dict()}

    # --- synthetic generation ---
    synthetic_scenes: dict[str, list[Scenario]] = {}
    try:
        from mind.data.synthetic import generate_scenario
    except ImportError as err:
        result["synthetic_generation"] = None
        result["synthetic_unavailable"] = str(err)
    else:
        rates = {}
        for kind in ScenarioKind:
            seeds = range(per_kind)
            rates[kind.value] = measure(lambda k=kind, s=seeds: [generate_scenario(k, i) for i in s], per_kind, 1 if not args.quick else 1)
            synthetic_scenes[kind.value] = [generate_scenario(kind, i) for i in range(min(per_kind, batch))]
            log.info("synthetic %s: %.1f scenes/s per core", kind.value, rates[kind.value].per_s_cpu)
        total = Rate(sum(r.items for r in rates.values()), sum(r.cpu_s for r in rates.values()), sum(r.wall_s for r in rates.values()))
        result["synthetic_generation"] = {
            "per_kind": {k: r.as_dict() for k, r in rates.items()},
            "overall": total.as_dict(),
            "target_per_s": TARGET_SYNTHETIC_PER_S,
            "target_met": total.per_s_cpu >= TARGET_SYNTHETIC_PER_S,
        }

    # --- scene tensors ---
    rows = []
    ref = reference_scene()
    rows.append(tensor_rates("reference 30 agents / 100 lanes + 1 crosswalk", [ref], cfg, batch, repeats))
    av2: list[Scenario] = []
    if AV2_SAMPLES.is_dir():
        from mind.data.index import ScenarioIndex

        av2 = list(ScenarioIndex(AV2_SAMPLES).load_all().scenarios)
        rows.append(tensor_rates(f"AV2 samples ({len(av2)})", av2, cfg, batch, repeats))
    for kind, scs in synthetic_scenes.items():
        rows.append(tensor_rates(f"synthetic {kind}", scs, cfg, batch, repeats))
    if synthetic_scenes:
        mixed = [s for scs in synthetic_scenes.values() for s in scs]
        rows.append(tensor_rates("synthetic, all kinds", mixed, cfg, batch, repeats))
    result["scene_tensors"] = rows
    r0 = rows[0]["full"]
    result["target_scene_tensors"] = {"scene": rows[0]["name"], "per_s_cpu": r0["per_s_cpu"], "target_per_s": TARGET_TENSORS_PER_S,
                                      "met": r0["per_s_cpu"] >= TARGET_TENSORS_PER_S}

    # --- AIME-sized build_from_states and cache reads ---
    base = av2[1] if len(av2) > 1 else ref
    result["aime_build_from_states"] = aime_rate(base, cfg, 60, repeats)
    with tempfile.TemporaryDirectory() as tmp:
        cache = FeatureCache(tmp, "bench")
        scs = av2 or [ref]
        for i, s in enumerate(scs):
            cache.save(f"s{i}", build_scene_inputs([s], cfg))
        n = 8 * len(scs)
        result["cache_load"] = measure(lambda: [cache.load(f"s{i % len(scs)}") for i in range(n)], n, repeats).as_dict()

    write_report(result, args.out)
    log.info("wrote %s", args.out / "data.md")
    return result


if __name__ == "__main__":
    main()
