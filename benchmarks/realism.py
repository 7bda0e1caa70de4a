"""Realism of the training world: generated scenes against real Argoverse 2 scenes, quantity by quantity.

``python -m benchmarks.realism [--real ROOT] [--out DIR] [--name NAME] [--scenes N] [--preset NAME]``

* ``--real``: any AV2 root (``<root>/<split>/<id>/``) or flat folder of scenario folders
  (default ``../shared/av2_samples``, the four samples: their statistics are the reference;
  their tracks are never trained on).
* the synthetic side: ``--scenes`` generated scenes (equal mix of kinds, seeds from ``--seed``),
  as the training data module makes them; ``--preset NAME`` generates them with the synthetic
  world ``conf/data/synthetic_world/<NAME>.yaml`` instead (its generator settings and its mix of
  kinds, interleaved by share).
* ``--tracker-steps observed`` measures the tracker's signature (``jitter_slow_m``,
  ``heading_step_slow_rad``, ``velocity_fd_gap_mps``) on the observed steps (the first
  ``num_observed_steps``) of both sides, where the generator's tracker noise is (the future is
  the clean ground truth); the default ``all`` measures every step, as ``realism_before`` did.

For every quantity of :mod:`mind.data.realism` (kinematics per object group, stops, tracks,
agents around the ego, the map around the ego, the tracker's signature) and every channel of the
network's inputs (:func:`mind.data.realism.input_channels`), the report gives one distance,
Wasserstein-1 divided by the real sample's standard deviation (0 = same distribution), and the
summaries of both samples. Writes ``<out>/<name>.md``, ``.json``
(``{quantity: {"w1_norm": ..., "synthetic": summary, "real": summary}}``) and ``.png`` (overlaid
histograms). When ``<out>/realism_before.json`` exists, the Markdown report shows its distances
beside the new ones. A quantity is scored (counts in the median and in the comparison with
``before``) when its real values come from at least ``MIN_SOURCES`` tracks (per-track and per-step
quantities) or scenes (:func:`mind.data.realism.source_counts`); the before report's median is
taken over the same quantities.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import platform
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from mind.data.features import FeatureConfig, build_scene_inputs
from mind.data.index import ScenarioIndex
from mind.data.realism import (
    MIN_SOURCES,
    Summary,
    collect,
    input_channels,
    normalised_w1,
    scenario_quantities,
    source_counts,
)
from mind.data.scenario import Scenario
from mind.data.synthetic import SyntheticConfig, generate_scenario

log = logging.getLogger("benchmarks.realism")
REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "results" / "benchmarks"
AV2_SAMPLES = Path(os.environ.get("MIND_AV2_SAMPLES", REPO.parent / "shared" / "av2_samples"))
KINDS = ("highway", "street", "intersection")
BEFORE = "realism_before"
WORLDS = REPO / "conf" / "data" / "synthetic_world"
TRACKER_QUANTITIES = ("jitter_slow_m/", "heading_step_slow_rad/", "velocity_fd_gap_mps/")


def load_preset(name: str) -> tuple[SyntheticConfig, tuple[str, ...], tuple[float, ...]]:
    """Generator settings, kinds and their mix of the synthetic world ``conf/data/synthetic_world/<name>.yaml``."""
    from hydra.utils import instantiate
    from omegaconf import OmegaConf

    from mind.utils.config_schema import compose_file

    path = WORLDS / f"{name}.yaml"
    if not path.is_file():
        known = sorted(p.stem for p in WORLDS.glob("*.yaml"))
        raise SystemExit(f"--preset {name}: no {path} (known: {known})")
    cfg = compose_file(path)
    node = OmegaConf.select(cfg, "data.synthetic", default=cfg)
    settings = instantiate(node.generator)
    if not isinstance(settings, SyntheticConfig):
        raise SystemExit(f"{path}: generator is a {type(settings).__name__}, expected SyntheticConfig")
    kinds = tuple(node.get("kinds", KINDS))
    mix = tuple(float(m) for m in node.get("mix", [1.0] * len(kinds)))
    if len(mix) != len(kinds) or min(mix) < 0 or sum(mix) <= 0:
        raise SystemExit(f"{path}: mix {list(mix)} does not weigh the kinds {list(kinds)}")
    return settings, kinds, mix


def kind_sequence(n: int, kinds: tuple[str, ...], mix: tuple[float, ...]) -> list[str]:
    """``n`` kinds interleaved by share (smooth weighted round robin; equal mix: in turn)."""
    w = np.asarray(mix, dtype=np.float64) / float(np.sum(mix))
    credit, out = np.zeros(len(kinds)), []
    for _ in range(n):
        credit += w
        k = int(np.argmax(np.round(credit, 9)))  # ties (float error) to the first kind
        credit[k] -= 1.0
        out.append(kinds[k])
    return out


def synthetic_scenes(n: int, seed: int, cfg: SyntheticConfig | None = None,
                     kinds: tuple[str, ...] = KINDS, mix: tuple[float, ...] | None = None) -> list[Scenario]:
    seq = kind_sequence(n, kinds, mix or (1.0,) * len(kinds))
    return [generate_scenario(seq[i], seed + i, cfg) for i in tqdm(range(n), desc="synthetic", leave=False)]


def observed_part(sc: Scenario) -> Scenario:
    """The scenario cut to its observed steps."""
    n = sc.num_observed_steps
    return replace(sc, tracks=sc.tracks.slice_time(0, n), timestamps_ns=sc.timestamps_ns[:n])


def observed_tracker_quantities(sc: Scenario) -> dict[str, np.ndarray]:
    """:func:`mind.data.realism.scenario_quantities`, the tracker's signature on the observed steps."""
    out = scenario_quantities(sc)
    observed = scenario_quantities(observed_part(sc))
    out.update({k: v for k, v in observed.items() if k.startswith(TRACKER_QUANTITIES)})
    return out


def real_scenes(root: Path) -> list[Scenario]:
    report = ScenarioIndex(root).load_all()
    if report.skipped:
        log.warning("%d real scenario(s) skipped as unreadable", len(report.skipped))
    if not report.scenarios:
        raise SystemExit(f"no readable AV2 scenario under {root}")
    return list(report.scenarios)


def samples(scenes: list[Scenario], features: FeatureConfig, batch: int = 16,
            tracker_observed: bool = False) -> dict[str, np.ndarray]:
    """Every realism quantity and every network input channel of ``scenes`` (inputs built in batches)."""
    quantities = collect(scenes, observed_tracker_quantities if tracker_observed else scenario_quantities)
    batches = [scenes[k:k + batch] for k in range(0, len(scenes), batch)]
    return {**quantities, **collect(batches, lambda b: input_channels(build_scene_inputs(b, features)))}


def compare(syn: dict[str, np.ndarray], real: dict[str, np.ndarray], sources: dict[str, int] | None = None
            ) -> dict[str, dict]:
    """One entry per quantity; ``sources`` (:func:`mind.data.realism.source_counts` of the real
    scenes; a quantity it lacks counts as coming from every real scene) sets ``real_sources`` and
    ``scored`` (at least :data:`MIN_SOURCES`)."""
    report = {}
    for name in sorted(set(syn) | set(real)):
        s, r = syn.get(name, np.zeros(0)), real.get(name, np.zeros(0))
        entry = {"w1_norm": normalised_w1(s, r), "synthetic": Summary.of(s).as_dict(), "real": Summary.of(r).as_dict()}
        if sources is not None:
            entry["real_sources"] = int(sources.get(name, sources.get("__scenes__", 0)))
            entry["scored"] = bool(entry["real_sources"] >= MIN_SOURCES and math.isfinite(entry["w1_norm"]))
        report[name] = entry
    return report


def scored_median(report: dict[str, dict], names: set[str] | None = None) -> float:
    """Median distance over the scored quantities (all finite ones for a report without
    ``scored``), or over ``names`` when given."""
    vals = [v["w1_norm"] for k, v in report.items() if math.isfinite(v["w1_norm"])
            and (k in names if names is not None else v.get("scored", True))]
    return float(np.median(vals)) if vals else float("nan")


def _fmt(x: float) -> str:
    return "–" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.3g}"


def write_markdown(path: Path, report: dict[str, dict], before: dict[str, dict] | None, header: list[str]) -> None:
    scored = {k for k, v in report.items() if v.get("scored", math.isfinite(v["w1_norm"]))}
    lines = ["# Realism of the synthetic world (`benchmarks/realism.py`)", "", *header, ""]
    line = f"Median normalised W1 over the {len(scored)} scored quantities: **{scored_median(report, scored):.3f}**"
    if before:
        common = scored & set(before)
        worse = sorted(k for k in common if report[k]["w1_norm"] > before[k]["w1_norm"])
        line += (f" (before, over the same quantities: {scored_median(before, common):.3f}); "
                 f"{len(worse)} of {len(common)} worse than before" + (f": {', '.join(f'`{k}`' for k in worse)}" if worse else ""))
    lines.append(line + ".")
    unscored = sorted(set(report) - scored)
    if unscored:
        lines.append(f"Not scored (real values from fewer than {MIN_SOURCES} tracks or scenes, "
                     "`mind.data.realism.source_counts`; listed last): " + ", ".join(f"`{k}`" for k in unscored) + ".")
    lines += ["", "W1 / real std: 0 = the same distribution; quantities sorted by distance, largest first.", ""]
    cols = ("| quantity | W1 / std |" + (" before |" if before else "")
            + " synthetic n / median [p5, p95] | real n (sources) / median [p5, p95] |")
    lines += [cols, "|" + "---|" * (cols.count("|") - 1)]

    def order(kv: tuple[str, dict]) -> tuple[bool, float]:
        w = kv[1]["w1_norm"]
        return (kv[0] not in scored, -w if math.isfinite(w) else -1e9)

    for name, v in sorted(report.items(), key=order):
        s, r = v["synthetic"], v["real"]
        row = f"| `{name}`{'' if name in scored else ' (not scored)'} | {_fmt(v['w1_norm'])} |"
        if before:
            row += f" {_fmt(before.get(name, {}).get('w1_norm', float('nan')))} |"
        src = f" ({v['real_sources']})" if "real_sources" in v else ""
        row += (f" {s['n']} / {_fmt(s['p50'])} [{_fmt(s['p5'])}, {_fmt(s['p95'])}] |"
                f" {r['n']}{src} / {_fmt(r['p50'])} [{_fmt(r['p5'])}, {_fmt(r['p95'])}] |")
        lines.append(row)
    path.write_text("\n".join(lines) + "\n")


def write_figure(path: Path, syn: dict[str, np.ndarray], real: dict[str, np.ndarray], report: dict[str, dict]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [n for n in sorted(report) if len(syn.get(n, [])) and len(real.get(n, []))]
    cols = 6
    rows = int(math.ceil(len(names) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(3.0 * cols, 2.2 * rows), squeeze=False)
    for ax, name in zip(axes.flat, names):
        s, r = syn[name], real[name]
        lo, hi = np.quantile(np.concatenate([s, r]), [0.01, 0.99])
        if hi <= lo:
            lo, hi = lo - 0.5, hi + 0.5
        bins = np.linspace(lo, hi, 31)
        ax.hist(np.clip(s, lo, hi), bins=bins, density=True, alpha=0.5, label="synthetic", color="tab:blue")
        ax.hist(np.clip(r, lo, hi), bins=bins, density=True, alpha=0.5, label="real (AV2)", color="tab:orange")
        ax.set_title(f"{name}\nW1/std {report[name]['w1_norm']:.2f}", fontsize=7)
        ax.tick_params(labelsize=6)
    for ax in list(axes.flat)[len(names):]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=70)
    plt.close(fig)


def _revision() -> str:
    try:
        rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=REPO, capture_output=True, text=True,
                             check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=REPO, capture_output=True,
                               text=True, check=True).stdout.strip()
        return rev + (" (uncommitted changes)" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--real", type=Path, default=AV2_SAMPLES, help="AV2 root or flat folder of scenarios")
    parser.add_argument("--out", type=Path, default=RESULTS)
    parser.add_argument("--name", default="realism", help="report file stem (realism_before for the first report)")
    parser.add_argument("--scenes", type=int, default=300, help="generated scenes (equal mix of kinds)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--preset", default=None,
                        help="synthetic world conf/data/synthetic_world/<NAME>.yaml (default: the generator's defaults)")
    parser.add_argument("--tracker-steps", choices=("all", "observed"), default="all",
                        help="steps on which the tracker's signature is measured (both sides)")
    args = parser.parse_args(argv)
    observed = args.tracker_steps == "observed"
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    t0 = time.perf_counter()
    features = FeatureConfig()
    real_set = real_scenes(args.real)
    real = samples(real_set, features, tracker_observed=observed)
    sources = {**source_counts(real_set, observed_part if observed else None), "__scenes__": len(real_set)}
    settings, kinds, mix = load_preset(args.preset) if args.preset else (None, KINDS, (1.0,) * len(KINDS))
    syn = samples(synthetic_scenes(args.scenes, args.seed, settings, kinds, mix), features, tracker_observed=observed)
    report = compare(syn, real, sources)
    args.out.mkdir(parents=True, exist_ok=True)
    before_path = args.out / f"{BEFORE}.json"
    before = json.loads(before_path.read_text()) if before_path.is_file() and args.name != BEFORE else None
    command = "python -m benchmarks.realism" + ("" if args.name == "realism" else f" --name {args.name}") + (
        "" if args.scenes == 300 else f" --scenes {args.scenes}") + (f" --preset {args.preset}" if args.preset else "") + (
        " --tracker-steps observed" if observed else "")
    share = ", ".join(f"{k} {m / sum(mix):.0%}" for k, m in zip(kinds, mix))
    header = [f"Command: `{command}` (revision {_revision()})  ",
              f"Real: {len(ScenarioIndex(args.real))} scenarios under `{args.real.name}/`; synthetic: {args.scenes} "
              f"generated scenes ({share}, interleaved; seeds {args.seed}..{args.seed + args.scenes - 1})"
              + (f" with the synthetic world `conf/data/synthetic_world/{args.preset}.yaml`" if args.preset else "") + ".  ",
              "The tracker's signature (`jitter_slow_m`, `heading_step_slow_rad`, `velocity_fd_gap_mps`) is measured on "
              + ("the observed steps of both sides.  " if observed else "all steps of both sides.  "),
              f"Machine: {platform.processor() or platform.machine()}, Python {platform.python_version()}; "
              f"{time.perf_counter() - t0:.0f} s."]
    (args.out / f"{args.name}.json").write_text(json.dumps(report, indent=1, sort_keys=True) + "\n")
    write_markdown(args.out / f"{args.name}.md", report, before, header)
    write_figure(args.out / f"{args.name}.png", syn, real, report)
    log.info("wrote %s.{md,json,png} (median W1/std over the scored quantities %.3f)", args.out / args.name,
             scored_median(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
