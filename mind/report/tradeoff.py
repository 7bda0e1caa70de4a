"""Safety against speed in closed loop: each planner's collision share against its avgSpd, both with
their 95 % intervals, one panel per synthetic suite of Table III, drawn from the table's CSV.

    python -m mind.report.tradeoff results/table3_ablations.csv --out results/figures/table3_tradeoff.png

Each of the paper's planners (:data:`mind.report.labels.PAPER_PLANNERS`) has one colour; its main
row (the paper's setting) is a filled marker named after the planner, each of its ablation rows
(:data:`mind.report.labels.ABLATIONS`) a hollow marker named after its extra. Better planners sit
to the right (faster) and low (fewer collisions). Rows that did not run (NaN) are left out and
counted in the panel's title.
"""

from __future__ import annotations

import argparse
import logging
from collections.abc import Sequence
from pathlib import Path

import pandas as pd

from mind.report.labels import ABLATIONS, PAPER_PLANNERS, planner_labels

log = logging.getLogger(__name__)

#: the columns of a Table III CSV (``conf/report/table3*.yaml``) that the figure reads
COLUMNS = ("scenario", "method", "avg_spd", "avg_spd_ci95_lo", "avg_spd_ci95_hi",
           "collisions", "collisions_ci95_lo", "collisions_ci95_hi")
#: the panels: Table III's synthetic suites (the AV2 demo rows are single episodes)
SUITES = {"suite": "Synthetic suite", "suite_slow": "Synthetic suite (slow hand-over)"}
_COLOURS = {"mb_cp": "tab:green", "nn_cp": "tab:orange", "aime": "tab:blue"}


def tradeoff_points(table: pd.DataFrame, scenarios: Sequence[str] = tuple(SUITES)) -> pd.DataFrame:
    """One row per planner and suite of ``table`` that ran: ``scenario``, ``method``, ``family`` (the
    paper planner it is or extends), ``extra`` (``""`` for the paper's setting, else the ablation's
    extra: ``guard``, ``margin``, ...), ``x`` / ``x_lo`` / ``x_hi`` (avgSpd, m/s) and ``y`` / ``y_lo`` /
    ``y_hi`` (collision share, %).

    Raises:
        ValueError: a column of :data:`COLUMNS` is missing (named), or a method is neither a paper
            planner nor one of its ablation rows.
    """
    missing = [c for c in COLUMNS if c not in table.columns]
    if missing:
        raise ValueError(f"tradeoff: the table lacks columns {missing} (a Table III CSV has them)")
    rows = table[table["scenario"].isin(list(scenarios))].dropna(subset=["avg_spd", "collisions"])
    out = []
    for r in rows.itertuples(index=False):
        method = str(r.method)
        family = method if method in PAPER_PLANNERS else ABLATIONS.get(method)
        if family is None:
            raise ValueError(f"tradeoff: method {method!r} is neither a paper planner {PAPER_PLANNERS} nor one of "
                             "their ablation rows (mind.report.labels.ABLATIONS)")
        out.append({"scenario": r.scenario, "method": method, "family": family,
                    "extra": "" if method == family else method[len(family) + 1:],
                    "x": r.avg_spd, "x_lo": r.avg_spd_ci95_lo, "x_hi": r.avg_spd_ci95_hi,
                    "y": 100 * r.collisions, "y_lo": 100 * r.collisions_ci95_lo, "y_hi": 100 * r.collisions_ci95_hi})
    return pd.DataFrame(out, columns=["scenario", "method", "family", "extra", "x", "x_lo", "x_hi", "y", "y_lo", "y_hi"])


def plot_tradeoff(table: pd.DataFrame, out: Path | str, source: str = "",
                  scenarios: Sequence[str] = tuple(SUITES)) -> Path:
    """Draw :func:`tradeoff_points` of ``table`` into ``out`` (PNG), one panel per scenario; returns
    ``out``. ``source`` (e.g. the CSV's path) goes into the figure's caption."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    points = tradeoff_points(table, scenarios)
    fig, axes = plt.subplots(1, len(scenarios), figsize=(6.2 * len(scenarios), 4.8), squeeze=False)
    for ax, scenario in zip(axes[0], scenarios):
        here = points[points["scenario"] == scenario]
        expected = table[table["scenario"] == scenario]
        for p in here.itertuples(index=False):
            colour = _COLOURS.get(p.family, "tab:gray")
            main = p.extra == ""
            xerr = [[max(p.x - p.x_lo, 0.0)], [max(p.x_hi - p.x, 0.0)]] if pd.notna(p.x_lo) else None
            yerr = [[max(p.y - p.y_lo, 0.0)], [max(p.y_hi - p.y, 0.0)]] if pd.notna(p.y_lo) else None
            ax.errorbar(p.x, p.y, xerr=xerr, yerr=yerr, fmt="o" if main else "s", ms=8 if main else 5,
                        color=colour, mfc=colour if main else "white", elinewidth=1.4 if main else 0.7,
                        alpha=1.0 if main else 0.75, capsize=2, zorder=3 if main else 2)
            ax.annotate(planner_labels(p.family).planner if main else f"+{p.extra.replace('_', ' ')}", (p.x, p.y),
                        textcoords="offset points", xytext=(5, 4), fontsize=9 if main else 7,
                        fontweight="bold" if main else "normal", color=colour)
        skipped = len(expected) - len(here)
        note = f" ({skipped} row{'s' if skipped > 1 else ''} not run)" if skipped else ""
        ax.set_title(SUITES.get(scenario, scenario) + note, fontsize=10)
        ax.set_xlabel("avgSpd (m/s), 95 % bootstrap interval")
        ax.set_ylabel("collision share (%), 95 % Wilson interval")
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3)
    fig.suptitle("Closed loop: collisions against speed (filled: the paper's setting; hollow: one extra each)",
                 fontsize=11)
    if source:
        fig.text(0.01, 0.01, f"from {source}", fontsize=7, color="gray")
    fig.tight_layout(rect=(0, 0.03, 1, 0.95))
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m mind.report.tradeoff TABLE_CSV --out PNG``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("table", type=Path, help="a Table III CSV (results/table3_ablations.csv: every row)")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    if not args.table.is_file():
        parser.error(f"{args.table}: no such table CSV")
    plot_tradeoff(pd.read_csv(args.table), args.out, source=str(args.table))
    log.info("wrote %s", args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
