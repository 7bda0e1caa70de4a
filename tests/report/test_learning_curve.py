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


def test_a_resumed_run_directory_is_joined_and_timed(tmp_path: Path) -> None:
    """Versions join in order; the steps a resumed start redid come from the later version."""
    first = [{"step": s, "train/loss": 5.0, "train/wall_s": 0.1 * s} for s in range(9, 400, 10)]
    first += [{"step": 199, "val/minFDE": 4.0}, {"step": 399, "val/minFDE": 9.9}]  # 399: lost, redone
    second = [{"step": s, "train/loss": 4.0, "train/wall_s": 0.1 * s + 5.0} for s in range(309, 600, 10)]
    second += [{"step": 399, "val/minFDE": 3.8}, {"step": 599, "val/minFDE": 3.5}]
    for version, rows in ((0, first), (1, second)):
        (tmp_path / "csv" / f"version_{version}").mkdir(parents=True)
        pd.DataFrame(rows).to_csv(tmp_path / "csv" / f"version_{version}" / "metrics.csv", index=False)
    c = read_curve("run", tmp_path)
    np.testing.assert_array_equal(c.val_samples, [200 * 32, 400 * 32, 600 * 32])
    np.testing.assert_array_equal(c.val_min_fde, [4.0, 3.8, 3.5])
    np.testing.assert_allclose(c.val_wall_s, [0.1 * 199, 0.1 * 399 + 5.0, 0.1 * 599 + 5.0])
    assert len(c.train_samples) == 30 + 30  # steps 9..299 from the first start, 309..599 from the second
    out = tmp_path / "curve.png"
    assert main(["--run", f"run={tmp_path}", "--out", str(out)]) == 0 and out.stat().st_size > 1000
    with pytest.raises(ValueError, match="no csv/version_"):
        read_curve("x", tmp_path / "csv")
