"""Report of a planner tuning study (``python evaluate.py -m experiment=tune_<planner>``).

    python -m mind.report.tuning multirun/tune_mb_cp [--out results/tuning]

Reads every trial of the study's sweep dir (``<n>/.hydra/overrides.yaml``, ``<n>/record.json``,
``<n>/metrics.json``) and its ``optimization_results.yaml`` (whose ``best_params`` name the tuned
parameters and must be the best complete trial), and writes ``<out>/<study>.md`` (command,
revisions, episodes, the chosen values, the best trials with their collision share and its Wilson
interval), ``<out>/<study>.csv`` (every trial) and ``<out>/<study>.png`` (the objective per trial with the best so far, and speed against
collisions). The chosen values are the sampler's best trial; the planner's config names them and
links this report.
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pandas as pd
from omegaconf import OmegaConf

from mind.metrics.intervals import wilson_interval
from mind.report.records import atomic_write_text

METRICS = {"sim/score": "score", "sim/collisions": "collisions", "sim/avg_speed_mps": "avgSpd (m/s)",
           "sim/rms_acc_mps2": "rmsAcc (m/s²)", "sim/num_episodes": "episodes"}
NOT_PARAMS = ("experiment", "task_name", "hydra.")
#: what the dir of a study's second stage says of its first stage (conf/tuning/rescore.yaml, written by
#: mind.tasks.rescore)
PROVENANCE = "rescore.json"
#: ``task.score_collision_penalty`` of a study whose records predate the key (conf/task/closed_loop.yaml)
LEGACY_COLLISION_PENALTY = 10.0


def describe_alias(aliases: Mapping, name: str) -> str:
    """In words, the episodes of the ``task.aliases`` entry ``name`` (a trial's resolved config): its
    seeds, kind and hand-over speed, or its parts; ``see the trials config`` when the entry is missing."""
    entry = aliases.get(name) if isinstance(aliases, Mapping) else None
    if not isinstance(entry, Mapping):
        return "see the trials config"
    if "parts" in entry:
        parts = [str(p) for p in entry["parts"]]
        return "as many of each part: " + "; ".join(f"`{p}` ({describe_alias(aliases, p)})" for p in parts)
    if not entry.get("suite"):
        return ", ".join(f"{k} {v}" for k, v in entry.items())
    kind = str(entry.get("kind", "synthetic")).replace("_", " ")
    text = f"synthetic {kind} scenes with reactive agents, seeds from {int(entry.get('first_seed', 0)):,}"
    if entry.get("max_handover_speed_mps") is not None:
        text += f" whose ego is handed over at <= {float(entry['max_handover_speed_mps']):g} m/s"
    return text


#: the columns of :func:`read_study` that describe a trial's run, not its sampled values
RECORD_COLUMNS = ("trial", "status", "git_revision", "git_dirty", "code")


def read_study(sweep: Path | str) -> pd.DataFrame:
    """One row per trial dir: the :data:`RECORD_COLUMNS` (``code``: the record's code fingerprint), the tuned parameters
    (their override keys) and the :data:`METRICS` (NaN for a trial without metrics); the study's
    ``experiment=`` override (of its first trial; the sweep dir's name when none) in
    ``frame.attrs["experiment"]`` and the episodes' ``scenario`` (of the first trial's record; ``None``
    when no record holds one) in ``frame.attrs["scenario"]``, its ``task.aliases`` in ``frame.attrs["aliases"]``
    and its ``task.score_collision_penalty`` in ``frame.attrs["score_collision_penalty"]``
    (:data:`LEGACY_COLLISION_PENALTY` for records that predate the key).

    Raises ``ValueError`` naming ``sweep`` when it holds no trial."""
    sweep = Path(sweep)
    rows = []
    experiment = scenario = None
    aliases: dict = {}
    penalty = LEGACY_COLLISION_PENALTY
    for job in sorted((p for p in sweep.iterdir() if p.is_dir() and p.name.isdigit()), key=lambda p: int(p.name)):
        overrides = job / ".hydra" / "overrides.yaml"
        if not overrides.is_file():
            continue
        row: dict = {"trial": int(job.name)}
        for item in OmegaConf.load(overrides):
            key, _, value = str(item).partition("=")
            if key == "experiment" and experiment is None:
                experiment = value
            if not key.startswith(NOT_PARAMS):
                row[key] = float(value) if _is_number(value) else value
        record = json.loads((job / "record.json").read_text()) if (job / "record.json").is_file() else {}
        if scenario is None and isinstance(record.get("config"), dict):
            scenario = record["config"].get("scenario")
            task = record["config"].get("task") or {}
            aliases = task.get("aliases") or {}
            penalty = task.get("score_collision_penalty", LEGACY_COLLISION_PENALTY)
        row.update(status=record.get("status", "not started"), git_revision=record.get("git_revision"),
                   git_dirty=record.get("git_dirty"), code=(record.get("inputs") or {}).get("code"))
        metrics = json.loads((job / "metrics.json").read_text()) if (job / "metrics.json").is_file() else {}
        row.update({k: float(metrics.get(k, math.nan)) for k in METRICS})
        rows.append(row)
    if not rows:
        raise ValueError(f"{sweep}: no trial dirs (<n>/.hydra/overrides.yaml) in this sweep dir")
    frame = pd.DataFrame(rows)
    frame.attrs["experiment"] = experiment or sweep.name
    frame.attrs["scenario"] = None if scenario is None else str(scenario)
    frame.attrs["aliases"] = aliases
    frame.attrs["score_collision_penalty"] = float(penalty)
    return frame


def _same(a: object, b: object) -> bool:
    """A trial's parameter equals a ``best_params`` value (numbers to float rounding)."""
    try:
        return math.isclose(float(a), float(b), rel_tol=1e-12, abs_tol=1e-12)
    except (TypeError, ValueError):
        return str(a) == str(b)


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _natural(text: str) -> tuple:
    """Sort key: numbers by value, before other text."""
    try:
        return (0, float(text), text)
    except ValueError:
        return (1, 0.0, text)


def _fmt(value: object) -> str:
    if isinstance(value, float):
        return f"{value:.0f}" if value.is_integer() and abs(value) < 1e6 else f"{value:.4g}"
    return str(value)


def write_report(sweep: Path | str, out_dir: Path | str, top: int = 10) -> tuple[Path, Path]:
    """Write ``<out_dir>/<study>.md`` and ``.png`` for the study in ``sweep``; returns both paths."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    sweep, out_dir = Path(sweep), Path(out_dir)
    study = sweep.name
    frame = read_study(sweep)
    done = frame[frame["status"] == "complete"].dropna(subset=["sim/score"])
    if done.empty:
        raise ValueError(f"{sweep}: no complete trial to report")
    results = sweep / "optimization_results.yaml"
    best = OmegaConf.to_container(OmegaConf.load(results)) if results.is_file() else None
    # the tuned parameters are the sampler's (other overrides of the command are settings, not choices)
    # (a grid study's: the overrides that vary across its trials; one set on every trial is a setting)
    overrides = [c for c in frame.columns if c not in (*RECORD_COLUMNS, *METRICS)]
    params = list(best["best_params"]) if best else (
        [c for c in overrides if frame[c].astype(str).nunique() > 1] or overrides)
    missing = [p for p in params if p not in frame.columns]
    if missing:
        raise ValueError(f"{results}: best_params {missing} are not among the trials' overrides")
    ranked = done.sort_values(["sim/score", "trial"], ascending=[False, True])
    winner = ranked.iloc[0]
    if best and any(not _same(winner[p], v) for p, v in best["best_params"].items()):
        raise ValueError(f"{sweep}: the best complete trial ({int(winner['trial'])}) is not the study's best_params "
                         f"in {results.name}: trial dirs of another study are mixed in")
    # trials with exactly the best score (a grid cell that does not change an episode): the choice among
    # them is the config's, by the tie rule its line states
    tied = ranked[ranked["sim/score"] == winner["sim/score"]]
    tied_params = [p for p in params if tied[p].astype(str).nunique() > 1]
    # the command: the study's experiment and the overrides typed beside it (a setting of every trial)
    settings = [c for c in overrides if c not in params and frame[c].astype(str).nunique() == 1]
    command = " ".join(["python evaluate.py -m", f"experiment={frame.attrs['experiment']}",
                        *(f"{c}={_fmt(frame[c].iloc[0])}" for c in settings)])
    rescored = (sweep / PROVENANCE).is_file()
    if rescored:  # the second stage of a study (mind.tasks.rescore), its command from the dir's provenance
        origin = json.loads((sweep / PROVENANCE).read_text())
        command = " ".join(["python -m mind.tasks.rescore", origin["study"], f"--top {origin['top']} --episodes {origin['episodes']}",
                            *([f"--out {origin['out']}"] if origin.get("out") else []), *origin.get("overrides", [])])
    revisions = sorted({str(r)[:10] for r in done["git_revision"] if isinstance(r, str) and r})
    flags = done["git_dirty"]
    tree = ("some trials from a dirty tree" if flags.eq(True).any() else
            "tree state not recorded for some trials" if flags.isna().any() else "clean tree")
    # the code the trials ran (records.code_fingerprint: mind, conf and the entry points as run), which a
    # dirty tree whose edits lie elsewhere (a report written beside the trials) leaves as it is
    codes = sorted({str(c)[:12] for c in done["code"] if isinstance(c, str) and c})
    if codes:
        tree += f"; code fingerprint {', '.join(f'`{c}`' for c in codes)}"
    n_ep = int(done["sim/num_episodes"].max()) if done["sim/num_episodes"].notna().any() else 0

    out_dir.mkdir(parents=True, exist_ok=True)
    png = out_dir / f"{study}.png"
    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(10, 3.8))
    ax0.plot(done["trial"], done["sim/score"], "o", ms=4, label="trial")
    order = done.sort_values("trial")
    ax0.plot(order["trial"], order["sim/score"].cummax(), "-", label="best so far")
    ax0.set_xlabel("trial")
    ax0.set_ylabel(f"sim/score (avgSpd - {frame.attrs['score_collision_penalty']:g} collision share - rmsAcc)")
    ax0.legend(loc="lower right")
    share = done["sim/collisions"]
    sc = ax1.scatter(done["sim/avg_speed_mps"], share, c=done["sim/score"], cmap="viridis", s=20)
    ax1.scatter([winner["sim/avg_speed_mps"]], [winner["sim/collisions"]], s=120, facecolors="none", edgecolors="red",
                label=f"chosen (trial {int(winner['trial'])})")
    ax1.set_xlabel("avgSpd (m/s)")
    ax1.set_ylabel(f"collision share ({n_ep} episodes)")
    ax1.legend(loc="upper left")
    fig.colorbar(sc, ax=ax1, label="score")
    fig.suptitle(f"{study}: {len(done)} complete trials")
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)

    lines = [
        f"# Tuning study `{study}`",
        "",
        f"- command: `{command}` (resumes when run again); this report: "
        f"`python -m mind.report.tuning {sweep.as_posix()} --out {out_dir.as_posix()}`",
        f"- git revision of the trials: {', '.join(f'`{r}`' for r in revisions) or 'unknown'} ({tree}); every "
        f"trial: `{(out_dir / (study + '.csv')).as_posix()}`",
        f"- trials: {len(done)} complete of {len(frame)}; {n_ep} episodes each of `scenario={frame.attrs['scenario']}` "
        f"({describe_alias(frame.attrs['aliases'], str(frame.attrs['scenario']))}; apart from Table III's suites and "
        "every training / validation / test seed)",
        f"- objective: `sim/score` = avgSpd - {frame.attrs['score_collision_penalty']:g} × collision share - rmsAcc, maximised "
        + ("by Optuna's seeded TPE sampler" if best else
           "over the first stage's best trials, each scored again here" if rescored else
           "over the grid of the study's sweep (every value run)"),
        "- chosen: the best trial"
        + (f" (`optimization_results.yaml`: best value {best['best_value']:.3f})" if best else "")
        + (f"; trials {', '.join(_tied_trial(row, tied_params) for _, row in tied.iterrows())} tie at the best "
           "score: the planner's config takes one of them by the tie rule its line states" if tied_params else "")
        + f"; with {n_ep} episodes one collision is a share of {1 / max(n_ep, 1):.2f}, so close scores are within noise",
        "",
        "## Chosen values",
        "",
        "| parameter | value |",
        "| --- | ---: |",
        *(f"| `{p}` | {' or '.join(sorted({_fmt(v) for v in tied[p]}, key=_natural)) if p in tied_params else _fmt(winner[p])} |"
          for p in params),
        "",
        f"## Best {min(top, len(ranked))} trials",
        "",
        "| trial | score | collision share (95 % Wilson) | avgSpd (m/s) | rmsAcc (m/s²) | " + " | ".join(f"`{p.split('.')[-1]}`" for p in params) + " |",
        "| ---: | ---: | --- | ---: | ---: | " + " | ".join("---:" for _ in params) + " |",
    ]
    for _, r in ranked.head(top).iterrows():
        n = int(r["sim/num_episodes"]) if np.isfinite(r["sim/num_episodes"]) else 0
        lo, hi = wilson_interval(int(round(r["sim/collisions"] * n)), n) if n else (math.nan, math.nan)
        lines.append(
            f"| {int(r['trial'])} | {r['sim/score']:.3f} | {r['sim/collisions']:.2f} [{lo:.2f}, {hi:.2f}] | "
            f"{r['sim/avg_speed_mps']:.2f} | {r['sim/rms_acc_mps2']:.2f} | " + " | ".join(_fmt(r[p]) for p in params) + " |")
    lines += ["", f"![{study}: score per trial, speed against collisions]({png.name})", ""]
    md = atomic_write_text(out_dir / f"{study}.md", "\n".join(lines))
    atomic_write_text(out_dir / f"{study}.csv", frame.to_csv(index=False))
    return md, png


def _tied_trial(row: pd.Series, params: Sequence[str]) -> str:
    """``3 (`a` 16, `b` 48)``: a tied trial with its values of the parameters the tied trials differ in."""
    return f"{int(row['trial'])} ({', '.join(f'`{p}` {_fmt(row[p])}' for p in params)})"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sweep", type=Path, help="the study's sweep dir (multirun/tune_<planner>)")
    parser.add_argument("--out", type=Path, default=Path("results/tuning"))
    parser.add_argument("--top", type=int, default=10, help="trials listed in the report")
    args = parser.parse_args(argv)
    for path in write_report(args.sweep, args.out, args.top):
        print(path)


if __name__ == "__main__":
    main()
