"""Learning curves from a run's CSV log: samples seen, validation minFDE, the figure."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mind.report.learning_curve import main, read_curve


def _log(path: Path) -> Path:
    rows = [{"step": s, "train/loss": 5.0 - 0.01 * s} for s in range(9, 600, 10)]
    rows += [{"step": 299, "val/minFDE": 4.0}, {"step": 599, "val/minFDE": 3.5}, {"step": 9, "lr-AdamW": 1e-4}]
    pd.DataFrame(rows).to_csv(path, index=False)
    return path


def test_samples_seen_and_values(tmp_path: Path) -> None:
    c = read_curve("cpu", _log(tmp_path / "metrics.csv"), batch_size=32)
    np.testing.assert_array_equal(c.val_samples, [300 * 32, 600 * 32])
    np.testing.assert_array_equal(c.val_min_fde, [4.0, 3.5])
    assert len(c.train_samples) == 60 and c.train_loss[0] == pytest.approx(5.0 - 0.09)


def test_cli_writes_the_figure_and_names_bad_files(tmp_path: Path, capsys) -> None:
    log = _log(tmp_path / "metrics.csv")
    out = tmp_path / "curve.png"
    assert main(["--run", f"a={log}:8", "--run", f"b={log}", "--out", str(out)]) == 0
    assert out.is_file() and out.stat().st_size > 1000
    assert "best val/minFDE 3.500 m at 4,800" in capsys.readouterr().out  # (599 + 1) * 8
    bad = tmp_path / "bad.csv"
    pd.DataFrame([{"step": 1, "train/loss": 1.0}]).to_csv(bad, index=False)
    with pytest.raises(ValueError, match=r"bad\.csv: no logged val/minFDE"):
        read_curve("x", bad)
