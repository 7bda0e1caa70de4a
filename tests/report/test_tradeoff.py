"""The safety-against-speed figure of Table III (mind.report.tradeoff)."""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd
import pytest

from mind.report.tradeoff import main, plot_tradeoff, tradeoff_points


def _table() -> pd.DataFrame:
    rows = []
    for scenario in ("scen1", "suite", "suite_slow"):
        for k, method in enumerate(("mb_cp", "aime", "aime_guard", "nn_cp_input_budget")):
            share = 0.01 * (k + 1)
            rows.append({"scenario": scenario, "method": method, "avg_spd": 5.0 + k, "avg_spd_ci95_lo": 4.9 + k,
                         "avg_spd_ci95_hi": 5.1 + k, "collisions": share, "collisions_ci95_lo": share / 2,
                         "collisions_ci95_hi": share * 2, "status": "complete"})
    table = pd.DataFrame(rows)
    table.loc[(table["scenario"] == "suite_slow") & (table["method"] == "aime_guard"),
              ["avg_spd", "collisions"]] = math.nan  # a row that did not run
    return table


def test_points_name_each_rows_family_and_extra_in_percent() -> None:
    points = tradeoff_points(_table())
    assert set(points["scenario"]) == {"suite", "suite_slow"}  # the AV2 demo rows are single episodes
    assert len(points) == 7  # 2 suites x 4 planners, less the row that did not run
    suite = points[points["scenario"] == "suite"].set_index("method")
    assert suite.loc["aime", "family"] == "aime" and suite.loc["aime", "extra"] == ""
    assert suite.loc["aime_guard", "family"] == "aime" and suite.loc["aime_guard", "extra"] == "guard"
    assert suite.loc["nn_cp_input_budget", "family"] == "nn_cp"
    assert suite.loc["nn_cp_input_budget", "extra"] == "input_budget"
    assert suite.loc["aime_guard", ["y", "y_lo", "y_hi"]].tolist() == pytest.approx([3.0, 1.5, 6.0])
    assert suite.loc["mb_cp", ["x", "x_lo", "x_hi"]].tolist() == pytest.approx([5.0, 4.9, 5.1])


def test_bad_tables_name_the_problem() -> None:
    with pytest.raises(ValueError, match="collisions_ci95_hi"):
        tradeoff_points(_table().drop(columns=["collisions_ci95_hi"]))
    bad = _table()
    bad.loc[5, "method"] = "bf_srch"  # a suite row
    with pytest.raises(ValueError, match="bf_srch"):
        tradeoff_points(bad)


def test_figure_from_the_csv(tmp_path: Path) -> None:
    csv = tmp_path / "table3_ablations.csv"
    _table().to_csv(csv, index=False)
    out = tmp_path / "fig" / "tradeoff.png"
    assert main([str(csv), "--out", str(out)]) == 0
    assert out.stat().st_size > 10_000
    assert plot_tradeoff(_table(), tmp_path / "b.png") == tmp_path / "b.png"
