"""How far the agents travel in each tree builder's futures, against the logged future (Table II diagnostic).

Table II scores a builder by the share of BF-SRCH's interaction modalities its leaves hold. The
modalities of a tree are homotopy classes of the agents' paths, so two builders whose futures move
the agents by different amounts find different modalities. This script grows the SS, AIME (Table
II's settings, ``experiment=table2``) and BF-SRCH trees of the first ``--sequences`` test sequences
of a kind with the shipped network and reports, for the agents that Table II's coverage counts
(``task.modality_agents``), the probability-weighted mean distance travelled over the horizon and
the speed over its last second, beside the same numbers of the logged future. Each re-prediction
from a pseudo-observation (BF-SRCH: every second, five times; AIME: at its branch times) feeds the
network its own predicted means as history; a network that slows agents down on such histories
makes the deeper trees drift.

    python -m benchmarks.tree_drift --sequences 10 --kind intersection

Writes ``results/benchmarks/tree_drift.{md,json}``.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
import time
from pathlib import Path

import numpy as np
import torch
from hydra import compose, initialize_config_dir
from hydra.core.hydra_config import HydraConfig
from hydra.utils import instantiate
from omegaconf import DictConfig
from tqdm import tqdm

from mind.core.geometry import to_frame
from mind.data.synthetic import generate_scenario
from mind.report.records import atomic_write_json, atomic_write_text, git_info
from mind.tree import build_tree, root_observation_from_scenario
from mind.tree.coverage import root_prediction

log = logging.getLogger(__name__)
REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "results" / "benchmarks"
LAST_SECOND_STEPS = 10


def travel(means: np.ndarray, prob: np.ndarray, start: np.ndarray, cols: np.ndarray) -> tuple[float, float]:
    """Probability-weighted mean distance (m) and last-second speed (m/s) of ``cols``.

    Args:
        means: ``[L, A, T, 2]`` leaf means; prob: ``[L]`` leaf probabilities; start: ``[A, 2]``
            current positions (same frame); cols: int ``[C]`` counted agents.
    """
    p = prob / prob.sum()
    m = means[:, cols]
    dist = np.linalg.norm(m[:, :, -1] - start[cols][None], axis=-1)  # [L, C]
    speed = np.linalg.norm(m[:, :, -1] - m[:, :, -1 - LAST_SECOND_STEPS], axis=-1) / (LAST_SECOND_STEPS * 0.1)
    return float((p[:, None] * dist).sum(0).mean()), float((p[:, None] * speed).sum(0).mean())


def add_common_arguments(parser: argparse.ArgumentParser) -> None:
    """``--threads``, ``--ckpt`` and ``--out`` of the Table II diagnostics."""
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--ckpt", type=Path, default=None, help="predictor checkpoint (default: Table II's, the shipped one)")
    parser.add_argument("--out", type=Path, default=OUT)


def table2_setup(args: argparse.Namespace) -> tuple[DictConfig, torch.nn.Module, object, object]:
    """Logging and torch threads from ``args``, then Table II's composed config (``experiment=table2
    planner=aime data.kind=args.kind``, ``ckpt_path`` when given), its predictor in eval mode,
    feature config and modality-agent rule."""
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    torch.set_num_threads(args.threads)
    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base=None):
        overrides = ["experiment=table2", "planner=aime", f"data.kind={args.kind}"]
        if args.ckpt is not None:
            overrides.append(f"ckpt_path={args.ckpt.resolve()}")
        cfg = compose("evaluate", overrides=overrides, return_hydra_config=True)
    HydraConfig.instance().set_config(cfg)
    return cfg, instantiate(cfg.predictor).eval(), instantiate(cfg.data.features), instantiate(cfg.task.modality_agents)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sequences", type=int, default=10)
    parser.add_argument("--kind", default="intersection")
    add_common_arguments(parser)
    args = parser.parse_args(argv)
    cfg, predictor, features, rule = table2_setup(args)
    builders = {"SS": instantiate(cfg.task.figure.trees.ss), "AIME": instantiate(cfg.planner.tree),
                "BF-SRCH": instantiate(cfg.task.reference)}
    source = instantiate(cfg.data.synthetic)
    plan = source.plan("test", args.kind)[: args.sequences]
    rows: list[dict] = []
    for kind, seed in tqdm(plan, desc="sequences"):
        scenario = generate_scenario(kind, seed)
        root = root_observation_from_scenario(scenario, features)
        start = root.inputs.agent_pose[0, :, :2].double().numpy()
        mask = root.inputs.agent_mask[0].numpy().astype(bool)
        counted = rule.select(root_prediction(predictor, root, True), start, mask)
        cols = np.flatnonzero(counted)
        if not len(cols):
            continue
        row: dict = {"scenario_id": scenario.scenario_id, "agents": int(len(cols))}
        # the logged future of the same agents, in the root frame
        track = root.inputs.agent_track_index[0].numpy().astype(np.int64)[cols]
        now = scenario.num_observed_steps - 1
        horizon = builders["AIME"].horizon_steps
        fut = scenario.tracks.positions[track, now + 1 : now + 1 + horizon]
        ok = scenario.tracks.valid[track, now + 1 : now + 1 + horizon].all(axis=1)
        if ok.any():
            local = to_frame(fut[ok], root.inputs.origin[0].double().numpy())  # [C', T, 2] root frame
            row["log"] = travel(local[None], np.ones(1), start[cols][ok], np.arange(int(ok.sum())))  # one certain future
        for name, tree_cfg in builders.items():
            t0 = time.perf_counter()
            with torch.inference_mode():
                tree = build_tree(predictor, root, tree_cfg).tree
            leaves = tree.leaves()
            tr = tree.trajectories(leaves, covariances=False)
            row[name] = travel(tr.means, tree.prob[leaves], start, cols)
            log.debug("%s %s: %d leaves in %.1f s", scenario.scenario_id, name, tree.num_leaves, time.perf_counter() - t0)
        rows.append(row)
    if not rows:
        raise SystemExit(f"no {args.kind} sequence among the first {args.sequences} has a counted agent")
    methods = ["log", "SS", "AIME", "BF-SRCH"]
    mean = {m: tuple(np.mean([r[m][k] for r in rows if m in r]) for k in (0, 1)) for m in methods}
    info = git_info()
    revision = info.revision + (" (uncommitted changes)" if info.dirty else "")
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(args.out / "tree_drift.json", {"kind": args.kind, "rows": rows, "mean": mean, "git_revision": revision})
    lines = [
        "# Agent travel in the scenario trees' futures vs the logged future",
        "",
        f"- command: `python -m benchmarks.tree_drift {' '.join(sys.argv[1:])}`".rstrip(),
        f"- git revision: `{revision}`; network: `{os.path.relpath(str(cfg.ckpt_path), REPO)}`; Table II settings (`experiment=table2`)",
        f"- {len(rows)} {args.kind} test sequences with counted agents; {sum(r['agents'] for r in rows)} counted agents",
        f"- per sequence: probability-weighted mean over the leaves, mean over the counted agents; horizon {horizon} steps",
        "",
        "| future | travel over the horizon (m) | speed over its last second (m/s) |",
        "|---|---:|---:|",
        *[f"| {m} | {mean[m][0]:.1f} | {mean[m][1]:.2f} |" for m in methods],
        "",
        "| sequence | agents | " + " | ".join(f"{m} travel (m)" for m in methods) + " |",
        "|---|---:|" + "---:|" * len(methods),
        *[f"| {r['scenario_id']} | {r['agents']} | " + " | ".join(f"{r[m][0]:.1f}" if m in r else "—" for m in methods) + " |"
          for r in rows],
    ]
    atomic_write_text(args.out / "tree_drift.md", "\n".join(lines) + "\n")
    print("\n".join(lines[:14]))


if __name__ == "__main__":
    main()
