"""Closed-loop jobs side by side: collision share and avgSpd with their intervals, each job paired
with a reference job on the same seeds.

    python -m mind.tasks.compare_runs --run "MIND weights=DIR" --run "NN+CP weights=DIR2" \\
        [--reference "NN+CP weights"] [--title T] --out results/analysis/NAME.md

Each ``DIR`` is the run dir of one ``evaluate.py task=closed_loop`` job (its ``episodes.csv``,
``record.json`` and ``.hydra/overrides.yaml``; a job still running, or stopped, is read from its
``episodes.partial.jsonl`` as far as it has gone, and the report says so). Per job: episodes,
collisions, the collision share with its Wilson 95 % interval, mean avgSpd with its bootstrap 95 %
interval (:mod:`mind.metrics.intervals`) and mean rmsAcc; and against the reference job (default:
the first) on the episodes both ran (the same scenario id and seed): the collision discordance
(this job collided and the reference did not / the reverse), the exact McNemar p-value and the
paired Wilcoxon p-value of avgSpd. Writes the markdown table with each job's command and git
revision, and a ``.csv`` beside it.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from omegaconf import OmegaConf

from mind.metrics.intervals import (
    bootstrap_mean_interval,
    paired_mean_test,
    paired_share_test,
    wilson_interval,
)
from mind.report.dashboard import markdown_table
from mind.report.records import atomic_write_text
from mind.report.sweep_records import read_json
from mind.tasks.closed_loop import EPISODE_LOG, episode_table, read_episode_lines

#: what makes two jobs' rows the same episode
EPISODE_KEY = ("scenario_id", "seed")


@dataclass(frozen=True)
class Run:
    """One closed-loop job: its label, episodes (one row per episode) and provenance."""

    label: str
    path: Path
    episodes: pd.DataFrame
    revision: str
    dirty: bool
    complete: bool
    overrides: tuple[str, ...]


def load_run(label: str, path: str | Path) -> Run:
    """Read one job dir (module docstring).

    Raises:
        FileNotFoundError: the dir has neither ``episodes.csv`` nor ``episodes.partial.jsonl``.
        ValueError: no finished episode, a column the comparison reads is missing or has a missing
            collision value, two rows are the same episode, or ``record.json`` is unreadable.
    """
    path = Path(path)
    csv = path / "episodes.csv"
    if csv.is_file():
        episodes = pd.read_csv(csv)
    elif (path / EPISODE_LOG).is_file():  # a job still running (or stopped): the episodes it finished
        csv = path / EPISODE_LOG
        episodes = episode_table(read_episode_lines(csv.read_text().splitlines()[1:]))  # after the fingerprint
    else:
        raise FileNotFoundError(f"{path}: neither episodes.csv nor {EPISODE_LOG} (not a closed-loop job dir)")
    if episodes.empty:
        raise ValueError(f"{csv}: no finished episode")
    missing = [c for c in (*EPISODE_KEY, "collision", "avg_speed_mps", "rms_acc_mps2") if c not in episodes]
    if missing:
        raise ValueError(f"{csv}: missing column(s) {missing}")
    if episodes["collision"].isna().any():
        raise ValueError(f"{csv}: {int(episodes['collision'].isna().sum())} episode(s) without a collision value")
    same = episodes.duplicated(list(EPISODE_KEY))
    if same.any():
        raise ValueError(f"{csv}: episodes repeat ({episodes.loc[same, 'scenario_id'].tolist()[:5]})")
    record = read_json(path / "record.json") or {}
    over = path / ".hydra" / "overrides.yaml"
    overrides = tuple(str(o) for o in OmegaConf.load(over)) if over.is_file() else ()
    return Run(label=label, path=path, episodes=episodes.set_index(list(EPISODE_KEY), drop=False),
               revision=str(record.get("git_revision") or "unknown"), dirty=bool(record.get("git_dirty", True)),
               complete=record.get("status") == "complete", overrides=overrides)


def compare(runs: Sequence[Run], reference: str | None = None) -> pd.DataFrame:
    """One row per run (module docstring); ``reference``: the label paired against (default: the first)."""
    if not runs:
        raise ValueError("compare: no run")
    by_label = {r.label: r for r in runs}
    if len(by_label) != len(runs):
        raise ValueError(f"compare: labels repeat: {[r.label for r in runs]}")
    if reference is not None and reference not in by_label:
        raise ValueError(f"compare: reference {reference!r} is not one of {list(by_label)}")
    ref = by_label[reference] if reference is not None else runs[0]
    rows = []
    for run in runs:
        ep = run.episodes
        hit = ep["collision"].to_numpy(dtype=float) > 0.5
        lo, hi = wilson_interval(int(hit.sum()), len(hit))
        spd_lo, spd_hi = bootstrap_mean_interval(ep["avg_speed_mps"].to_numpy(dtype=float))
        row = {"run": run.label, "episodes": len(ep), "collisions": int(hit.sum()),
               "collision_share": hit.mean(), "collision_lo": lo, "collision_hi": hi,
               "avg_spd": ep["avg_speed_mps"].mean(), "avg_spd_lo": spd_lo, "avg_spd_hi": spd_hi,
               "rms_acc": ep["rms_acc_mps2"].mean()}
        common = ep.index.intersection(ref.episodes.index)
        row["paired_episodes"] = len(common)
        if run is not ref and len(common):
            a = ep.loc[common, "collision"].to_numpy(dtype=float) > 0.5
            b = ref.episodes.loc[common, "collision"].to_numpy(dtype=float) > 0.5
            row["only_this"], row["only_reference"] = int((a & ~b).sum()), int((b & ~a).sum())
            row["collision_p"] = paired_share_test(a.astype(float), b.astype(float))
            row["avg_spd_p"] = paired_mean_test(ep.loc[common, "avg_speed_mps"].to_numpy(dtype=float),
                                                ref.episodes.loc[common, "avg_speed_mps"].to_numpy(dtype=float))
        rows.append(row)
    return pd.DataFrame(rows)


def render(table: pd.DataFrame, runs: Sequence[Run], reference: str, title: str, command: str) -> str:
    """The markdown report of :func:`compare`'s table."""
    shown = pd.DataFrame({
        "run": table["run"],
        "episodes": table["episodes"],
        "collisions (95 % Wilson)": [f"{int(c)} = {100 * s:.1f} % [{100 * lo:.1f}, {100 * hi:.1f}]" for c, s, lo, hi in
                                     zip(table["collisions"], table["collision_share"], table["collision_lo"],
                                         table["collision_hi"])],
        "avgSpd m/s (95 %)": [f"{v:.2f} [{lo:.2f}, {hi:.2f}]" for v, lo, hi in
                              zip(table["avg_spd"], table["avg_spd_lo"], table["avg_spd_hi"])],
        "rmsAcc": table["rms_acc"].map(lambda v: f"{v:.2f}"),
        f"vs {reference}: collided only here / only there": [
            "" if pd.isna(a) else f"{int(a)} / {int(b)} of {int(n)}" for a, b, n in
            zip(table.get("only_this", [np.nan] * len(table)), table.get("only_reference", [np.nan] * len(table)),
                table["paired_episodes"])],
        "McNemar p": ["" if pd.isna(p) else f"{p:.3g}" for p in table.get("collision_p", [np.nan] * len(table))],
        "avgSpd Wilcoxon p": ["" if pd.isna(p) else f"{p:.3g}" for p in table.get("avg_spd_p", [np.nan] * len(table))],
    })
    lines = [f"# {title}", "", f"- this report: `{command}`", ""]
    lines += [markdown_table(shown), "", "Jobs:", ""]
    for run in runs:
        state = "" if run.complete else " (not complete: the episodes so far)"
        dirty = " (uncommitted changes)" if run.dirty else ""
        lines.append(f"- {run.label}: `python evaluate.py {' '.join(run.overrides)}` at `{run.revision[:10]}`{dirty}{state}")
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m mind.tasks.compare_runs", description=__doc__.split("\n\n")[0])
    parser.add_argument("--run", action="append", required=True, metavar="LABEL=DIR", help="a job dir and its label")
    parser.add_argument("--reference", default=None, help="the label every run is paired with (default: the first)")
    parser.add_argument("--title", default="Closed-loop jobs compared on the same seeds")
    parser.add_argument("--out", type=Path, required=True, help="markdown file (a .csv is written beside it)")
    args = parser.parse_args(argv)
    runs = []
    for spec in args.run:
        label, sep, path = spec.partition("=")
        if not sep or not label or not path:
            parser.error(f"--run must be LABEL=DIR, got {spec!r}")
        runs.append(load_run(label, path))
    table = compare(runs, args.reference)
    reference = args.reference or runs[0].label
    words = [w for spec in args.run for w in ("--run", spec)]
    if args.reference:
        words += ["--reference", args.reference]
    command = shlex.join(["python", "-m", "mind.tasks.compare_runs", *words, "--title", args.title,
                          "--out", str(args.out)])
    args.out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(args.out, render(table, runs, reference, args.title, command))
    atomic_write_text(args.out.with_suffix(".csv"), table.to_csv(index=False))
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
