"""Re-prediction from pseudo-observations: how the velocity fit changes what the network predicts next.

AIME and BF-SRCH re-predict from pseudo-observations: the history shifted by the branch time with
the predicted means appended (:func:`mind.tree.pseudo_history.pseudo_history`). The network also reads
the velocities and headings of those appended steps, which the builder derives from the means.
This script compares derivations (``window:order`` of the causal least-squares velocity fit; ``1:1``
is the one-step backward difference) on the first ``--sequences`` sequences of a kind of the
*validation* split, with the shipped network, at a branch ``--shift`` steps ahead. For the agents
that Table II counts (``task.modality_agents``; the ego excluded), over the next 4 s:

- **from log**: minADE against the log of the re-prediction from the *logged* future appended (what
  the fit does to real motion; the real observation at that time gives about the same);
- **from winner**: the same from the root mode nearest to the log over the shift (a near-perfect
  prediction of the first second: what a pseudo-observation usually is);
- **self-consistency**: for every root mode, the ADE of the nearest re-predicted mode to the root
  mode's own continuation (median over the modes, mean over agents). A network fed a faithful
  pseudo-observation of its own mode should be able to continue it; the smaller, the more the
  deeper trees of AIME and BF-SRCH agree with each other.

    python -m benchmarks.reprediction --sequences 15 --kind intersection --variants 1:1 5:1 9:2 13:2

Writes ``results/benchmarks/reprediction.{md,json}``.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch
from hydra.utils import instantiate
from tqdm import tqdm

from benchmarks.tree_drift import add_common_arguments, table2_setup
from mind.core.geometry import from_frame, to_frame
from mind.data.synthetic import generate_scenario
from mind.report.records import atomic_write_json, atomic_write_text, git_info
from mind.tree import root_observation_from_scenario
from mind.tree.coverage import root_prediction
from mind.tree.pseudo_history import pseudo_history

log = logging.getLogger(__name__)
REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "results" / "benchmarks"
EVAL_STEPS = 40  # 4 s after the branch


def parse_variant(text: str) -> tuple[int, int]:
    try:
        window, order = (int(v) for v in text.split(":"))
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"--variants: expected WINDOW:ORDER such as 9:2, got {text!r}") from err
    return window, order


def predict_map(predictor, inputs) -> np.ndarray:
    """Means ``[B, K, A, T, 2]`` of a batch of scenes, in the map frame."""
    with torch.inference_mode():
        out = predictor(inputs, use_route=True)
        scene = out.to_scene_frame(inputs.agent_pose)
    return from_frame(scene.means.double().numpy(), inputs.origin.double().numpy()[:, None, None, None])


def ade(pred: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Mean displacement ``[..., K]`` of ``pred [..., K, S, 2]`` to ``target [..., S, 2]``."""
    return np.linalg.norm(pred - target[..., None, :, :], axis=-1).mean(-1)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sequences", type=int, default=15)
    parser.add_argument("--kind", default="intersection")
    parser.add_argument("--split", default="val")
    parser.add_argument("--shift", type=int, default=10, help="branch time in steps")
    parser.add_argument("--variants", type=parse_variant, nargs="+", default=[(1, 1), (5, 1), (9, 2), (13, 2)])
    add_common_arguments(parser)
    args = parser.parse_args(argv)
    cfg, predictor, features, rule = table2_setup(args)
    base = instantiate(cfg.planner.tree)
    variants = {v: replace(base, velocity_window_steps=v[0], velocity_fit_order=v[1]) for v in args.variants}
    plan = instantiate(cfg.data.synthetic).plan(args.split, args.kind)[: args.sequences]
    shift = args.shift
    per: dict[tuple[int, int], list[tuple[float, float, float]]] = {v: [] for v in variants}
    for kind, seed in tqdm(plan, desc="sequences"):
        scenario = generate_scenario(kind, seed)
        root = root_observation_from_scenario(scenario, features)
        origin0 = root.inputs.origin[0].double().numpy()
        start = root.inputs.agent_pose[0, :, :2].double().numpy()
        mask = root.inputs.agent_mask[0].numpy().astype(bool)
        modes = root_prediction(predictor, root, True)  # [K, A, T, 2] root frame
        track = root.inputs.agent_track_index[0].numpy().astype(np.int64)
        now = scenario.num_observed_steps - 1
        span = slice(now + 1, now + 1 + shift + EVAL_STEPS)
        logged_ok = (track >= 0) & scenario.tracks.valid[np.maximum(track, 0), span].all(axis=1)
        cols = np.flatnonzero(rule.select(modes, start, mask) & logged_ok)
        cols = cols[cols != 0]
        if not len(cols):
            continue
        logged = to_frame(scenario.tracks.positions[np.maximum(track, 0), span], origin0)  # [A, S+E, 2] root frame
        winner = int(np.argmin(np.linalg.norm(modes[:, cols, :shift] - logged[None, cols, :shift], axis=-1).mean(axis=(1, 2))))
        path_log = modes[0].copy()
        path_log[:, : shift + EVAL_STEPS] = logged  # only the first `shift` steps enter the history
        paths = np.concatenate([path_log[None], modes[winner][None], modes], axis=0)  # [2 + K, A, T, 2]
        future_map = scenario.tracks.positions[np.maximum(track, 0), now + 1 + shift : now + 1 + shift + EVAL_STEPS]
        continuation = from_frame(modes[:, cols, shift : shift + EVAL_STEPS], origin0)  # [K, C, E, 2] map frame
        for v, tree_cfg in variants.items():
            hist = pseudo_history(root.history, origin0, np.full(len(paths), shift), paths, tree_cfg)
            pred = predict_map(predictor, root.builder(hist))[:, :, :, :EVAL_STEPS]  # [2 + K, K, A, E, 2]
            by_agent = pred[:, :, cols].swapaxes(1, 2)  # [2 + K, C, K', E, 2]: re-predicted modes per agent
            from_log = ade(by_agent[0], future_map[cols]).min(-1)  # [C]
            from_winner = ade(by_agent[1], future_map[cols]).min(-1)
            consistency = np.median(ade(by_agent[2:], continuation).min(-1), axis=0)  # median over the root modes
            per[v].extend(zip(from_log.tolist(), from_winner.tolist(), consistency.tolist()))
    if not per[args.variants[0]]:
        raise SystemExit(f"no {args.kind} sequence among the first {args.sequences} has a counted agent")
    summary = {f"{w}:{o}": dict(zip(("from_log", "from_winner", "consistency"), np.mean(per[(w, o)], axis=0).round(4).tolist()),
                                consistency_median=float(np.median(np.asarray(per[(w, o)])[:, 2])))
               for w, o in variants}
    info = git_info()
    revision = info.revision + (" (uncommitted changes)" if info.dirty else "")
    n_agents = len(per[args.variants[0]])
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(args.out / "reprediction.json", {"kind": args.kind, "split": args.split, "shift_steps": shift,
                                                        "agents": n_agents, "variants": summary, "git_revision": revision})
    current = f"{base.velocity_window_steps}:{base.velocity_fit_order}"
    lines = [
        "# Re-prediction from pseudo-observations: velocity fit",
        "",
        f"- command: `python -m benchmarks.reprediction {' '.join(sys.argv[1:])}`".rstrip(),
        f"- git revision: `{revision}`; network: `{os.path.relpath(str(cfg.ckpt_path), REPO)}`",
        f"- first {args.sequences} {args.kind} sequences of the {args.split} split; {n_agents} counted agents (Table II's rule, ego excluded);"
        f" branch after {shift} steps, scored over the next {EVAL_STEPS} steps; the configured fit is `{current}`",
        "- window:order = causal least-squares velocity fit over that many steps (1:1 = one-step differences)",
        "",
        "| window:order | from log: minADE vs log (m) | from winner: minADE vs log (m) | self-consistency mean (m) | self-consistency median (m) |",
        "|---|---:|---:|---:|---:|",
        *[f"| {k}{' (configured)' if k == current else ''} | {r['from_log']:.2f} | {r['from_winner']:.2f} | {r['consistency']:.2f} | {r['consistency_median']:.2f} |"
          for k, r in summary.items()],
    ]
    atomic_write_text(args.out / "reprediction.md", "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
