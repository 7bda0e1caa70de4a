"""Learning curves of training runs: validation minFDE against training samples seen.

``python -m mind.report.learning_curve --run LABEL=METRICS_CSV[:BATCH] ... --out FIG.png``

Each ``METRICS_CSV`` is the CSV log a run writes (Lightning's ``CSVLogger``, e.g.
``checkpoints/mind_cpu.metrics.csv`` or ``<run>/csv/version_0/metrics.csv``); ``BATCH`` is the
run's training batch size (default 32, ``data.batch_size``). Samples seen at a logged step are
``(step + 1) * BATCH``. The figure has one line per run: ``val/minFDE`` (m) on the left, the
training loss (a running mean over 10 logged values) on the right, both against samples seen.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

VAL_KEY = "val/minFDE"
TRAIN_KEY = "train/loss"


@dataclass(frozen=True)
class Curve:
    """One run's curves: samples seen ``[V]`` with ``val/minFDE`` ``[V]``; ``[T]`` with the training loss."""

    label: str
    val_samples: np.ndarray
    val_min_fde: np.ndarray
    train_samples: np.ndarray
    train_loss: np.ndarray


def read_curve(label: str, path: Path | str, batch_size: int = 32) -> Curve:
    """The curves of one run's ``metrics.csv``; raises ``ValueError`` naming the file when it has
    no ``step`` column or no logged ``val/minFDE``."""
    path = Path(path)
    if batch_size < 1:
        raise ValueError(f"{path}: batch size must be >= 1, got {batch_size}")
    frame = pd.read_csv(path)
    if "step" not in frame.columns:
        raise ValueError(f"{path}: no 'step' column (not a Lightning CSV log)")
    if VAL_KEY not in frame.columns or frame[VAL_KEY].notna().sum() == 0:
        raise ValueError(f"{path}: no logged {VAL_KEY}")
    val = frame[frame[VAL_KEY].notna()]
    train = frame[frame[TRAIN_KEY].notna()] if TRAIN_KEY in frame.columns else frame.iloc[:0]
    samples = lambda steps: (steps.to_numpy(dtype=np.float64) + 1.0) * batch_size  # noqa: E731
    loss = train[TRAIN_KEY].to_numpy(dtype=np.float64)
    return Curve(label, samples(val["step"]), val[VAL_KEY].to_numpy(dtype=np.float64), samples(train["step"]),
                 pd.Series(loss).rolling(10, min_periods=1).mean().to_numpy())


def plot(curves: list[Curve], out: Path | str) -> Path:
    """Write the figure (module docstring) to ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    fig, (ax_val, ax_train) = plt.subplots(1, 2, figsize=(9, 3.4))
    for c in curves:
        ax_val.plot(c.val_samples, c.val_min_fde, "o-", label=f"{c.label} (last {c.val_min_fde[-1]:.2f} m)")
        if len(c.train_samples):
            ax_train.plot(c.train_samples, c.train_loss, label=c.label)
    for ax, title in ((ax_val, "val/minFDE (m)"), (ax_train, "training loss (running mean of 10)")):
        ax.set_xlabel("training samples seen")
        ax.set_title(title, fontsize=9)
        ax.grid(True, alpha=0.3)
    ax_val.legend(fontsize=7)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return out


def _run_arg(text: str) -> tuple[str, Path, int]:
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"--run {text!r}: expected LABEL=METRICS_CSV[:BATCH]")
    label, rest = text.split("=", 1)
    path, _, batch = rest.partition(":")
    try:
        return label, Path(path), int(batch) if batch else 32
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"--run {text!r}: BATCH must be an integer") from err


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", type=_run_arg, action="append", required=True, help="LABEL=METRICS_CSV[:BATCH]")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    curves = [read_curve(label, path, batch) for label, path, batch in args.run]
    plot(curves, args.out)
    for c in curves:
        best = int(np.argmin(c.val_min_fde))
        print(f"{c.label}: {len(c.val_samples)} validations up to {c.val_samples[-1]:,.0f} samples; "
              f"best val/minFDE {c.val_min_fde[best]:.3f} m at {c.val_samples[best]:,.0f}; "
              f"last {c.val_min_fde[-1]:.3f} m" + ("" if math.isfinite(c.val_min_fde[-1]) else " (non-finite)"))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
