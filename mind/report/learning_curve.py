"""Learning curves of training runs: validation minFDE against training samples seen.

``python -m mind.report.learning_curve --run LABEL=METRICS[:BATCH] ... --out FIG.png``

Each ``METRICS`` is the CSV log a run writes (Lightning's ``CSVLogger``, e.g.
``checkpoints/mind_cpu.metrics.csv``) or a run's output directory, whose ``csv/version_*/metrics.csv``
(one per start of a resumed run) are joined in version order: the rows of an earlier start from
the step the next one resumed at are dropped (that work was redone). ``BATCH`` is the run's training
batch size (default 32, ``data.batch_size``). Samples seen at a logged step are ``(step + 1) * BATCH``.
The figure has one line per run: ``val/minFDE`` (m) and the training loss (a running mean over 10
logged values) against samples seen and, for runs that log ``train/wall_s``
(:class:`~mind.model.lit_module.TrainingClock`), ``val/minFDE`` against training hours: accuracy
against compute.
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
WALL_KEY = "train/wall_s"


@dataclass(frozen=True)
class Curve:
    """One run's curves: samples seen ``[V]`` with ``val/minFDE`` ``[V]``; ``[T]`` with the training loss."""

    label: str
    val_samples: np.ndarray
    val_min_fde: np.ndarray
    train_samples: np.ndarray
    train_loss: np.ndarray
    val_wall_s: np.ndarray | None = None  # ``[V]`` training seconds at each validation (None: not logged)


def read_metrics(path: Path | str) -> pd.DataFrame:
    """One run's log: a ``metrics.csv``, or a run directory's ``csv/version_*/metrics.csv`` joined
    in version order (module docstring); raises ``ValueError`` naming the path when there is none."""
    path = Path(path)
    if not path.is_dir():
        return pd.read_csv(path)
    files = sorted(path.glob("csv/version_*/metrics.csv"), key=lambda f: int(f.parent.name.split("_")[-1]))
    if not files:
        raise ValueError(f"{path}: no csv/version_*/metrics.csv in this run directory")
    frames = [pd.read_csv(f) for f in files]
    kept = []
    for frame, after in zip(frames, frames[1:] + [None]):
        if after is not None and "step" in after.columns and after["step"].notna().any() and "step" in frame.columns:
            frame = frame[frame["step"] < after["step"].min()]
        kept.append(frame)
    return pd.concat(kept, ignore_index=True)


def read_curve(label: str, path: Path | str, batch_size: int = 32) -> Curve:
    """The curves of one run's ``metrics.csv``; raises ``ValueError`` naming the file when it has
    no ``step`` column or no logged ``val/minFDE``."""
    path = Path(path)
    if batch_size < 1:
        raise ValueError(f"{path}: batch size must be >= 1, got {batch_size}")
    frame = read_metrics(path)
    if "step" not in frame.columns:
        raise ValueError(f"{path}: no 'step' column (not a Lightning CSV log)")
    if VAL_KEY not in frame.columns or frame[VAL_KEY].notna().sum() == 0:
        raise ValueError(f"{path}: no logged {VAL_KEY}")
    val = frame[frame[VAL_KEY].notna()]
    train = frame[frame[TRAIN_KEY].notna()] if TRAIN_KEY in frame.columns else frame.iloc[:0]
    samples = lambda steps: (steps.to_numpy(dtype=np.float64) + 1.0) * batch_size  # noqa: E731
    loss = train[TRAIN_KEY].to_numpy(dtype=np.float64)
    wall = None
    if WALL_KEY in frame.columns and frame[WALL_KEY].notna().any():
        clock = frame.loc[frame[WALL_KEY].notna(), ["step", WALL_KEY]].sort_values("step")
        # the clock's last reading at or before each validation step
        wall = pd.merge_asof(val[["step"]].sort_values("step"), clock, on="step")[WALL_KEY].to_numpy(dtype=np.float64)
    return Curve(label, samples(val["step"]), val[VAL_KEY].to_numpy(dtype=np.float64), samples(train["step"]),
                 pd.Series(loss).rolling(10, min_periods=1).mean().to_numpy(), wall)


def plot(curves: list[Curve], out: Path | str) -> Path:
    """Write the figure (module docstring) to ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import EngFormatter

    out = Path(out)
    timed = [c for c in curves if c.val_wall_s is not None]
    fig, axes = plt.subplots(1, 3 if timed else 2, figsize=(13.5 if timed else 9, 3.4))
    ax_val, ax_train = axes[0], axes[1]
    for c in curves:
        ax_val.plot(c.val_samples, c.val_min_fde, "o-", ms=3, label=f"{c.label} (last {c.val_min_fde[-1]:.2f} m)")
        if len(c.train_samples):
            ax_train.plot(c.train_samples, c.train_loss, label=c.label)
    for ax, title in ((ax_val, "val/minFDE (m)"), (ax_train, "training loss (running mean of 10)")):
        ax.set_xlabel("training samples seen")
        ax.xaxis.set_major_formatter(EngFormatter(sep=""))  # 20k, 1M: readable at any scale
        ax.set_title(title, fontsize=9)
        ax.grid(True, alpha=0.3)
    if timed:
        ax_time = axes[2]
        for c in timed:
            ax_time.plot(c.val_wall_s / 3600.0, c.val_min_fde, "o-", ms=3, label=c.label)
        ax_time.set_xlabel("training wall hours (validation excluded)")
        ax_time.set_title("val/minFDE (m) against compute", fontsize=9)
        ax_time.grid(True, alpha=0.3)
        ax_time.legend(fontsize=7)
    ax_val.legend(fontsize=7)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return out


def _run_arg(text: str) -> tuple[str, Path, int]:
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"--run {text!r}: expected LABEL=METRICS[:BATCH]")
    label, rest = text.split("=", 1)
    path, _, batch = rest.partition(":")
    try:
        return label, Path(path), int(batch) if batch else 32
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"--run {text!r}: BATCH must be an integer") from err


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", type=_run_arg, action="append", required=True, help="LABEL=METRICS[:BATCH] (a metrics.csv or a run directory)")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    curves = [read_curve(label, path, batch) for label, path, batch in args.run]
    plot(curves, args.out)
    for c in curves:
        best = int(np.argmin(c.val_min_fde))
        print(f"{c.label}: {len(c.val_samples)} validations up to {c.val_samples[-1]:,.0f} samples; "
              f"best val/minFDE {c.val_min_fde[best]:.3f} m at {c.val_samples[best]:,.0f}; "
              f"last {c.val_min_fde[-1]:.3f} m" + ("" if math.isfinite(c.val_min_fde[-1]) else " (non-finite)")
              + ("" if c.val_wall_s is None else f" after {c.val_wall_s[-1] / 3600.0:.2f} training hours"))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
