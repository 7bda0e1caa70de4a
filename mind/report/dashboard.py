"""Evaluation runs on dashboards: ``python evaluate.py ... logger=<wandb|tensorboard|csv>``.

``evaluate.py`` calls :func:`log_evaluation` after :func:`mind.tasks.runner.run_task`. The loggers
are the ``logger`` group of ``train.py`` (``conf/logger/{csv,tensorboard,wandb}.yaml``: Lightning
loggers, built here with ``hydra.utils.instantiate``); ``evaluate.yaml`` selects none by default
and ``metrics.json`` plus the task's CSV files are written in every case. Several at once:
``logger=[wandb,tensorboard]``. What each logger gets:

* every number of ``metrics.json`` as a scalar, nested keys joined with ``/``
  (``overall/avg_min_fde6``, ``sim/avg_speed_mps``), and the resolved config as hyper-parameters;
* the task's per-scenario table (``scenarios.csv`` of the prediction task, ``sequences.csv`` of
  ``aime_effectiveness``, ``episodes.csv`` of ``closed_loop``) as ``table/<stem>``: a
  ``wandb.Table``, a markdown text on TensorBoard;
* rendered media of the run dir (its top level and ``figures/``): GIFs as ``wandb.Video``, PNGs as
  ``wandb.Image`` and TensorBoard images, under ``media/<stem>``.

wandb runs are offline unless ``logger.wandb.offline=false`` (``wandb sync <run dir>/wandb/offline-run-*``
uploads them). Unless the config names them, a run's wandb ``group`` is its sweep dir (every job of
``python evaluate.py -m experiment=table3 ...`` in group ``multirun/table3``) or ``task_name`` for a
single run, its ``name`` the job's overrides (``hydra.job.override_dirname``) and its ``job_type``
the task. A logger that fails is reported with a warning; the evaluation job still succeeds.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf

log = logging.getLogger(__name__)

# per-scenario tables the evaluation tasks write into their run dir
TABLE_FILES: tuple[str, ...] = ("scenarios.csv", "sequences.csv", "episodes.csv")
# folders of the run dir searched for rendered media
MEDIA_DIRS: tuple[str, ...] = (".", "figures")
# rows of a table shown as TensorBoard text (the CSV file has them all)
MAX_TEXT_ROWS = 200
_MAX_WANDB_NAME = 128


@dataclass(frozen=True)
class RunArtifacts:
    """What a finished evaluation run hands to the loggers.

    Attributes:
        scalars: flattened numeric metrics (``a/b`` keys, floats; booleans as 0 / 1).
        tables: per-scenario CSV files of the run dir, by file stem.
        images: PNG files (rendered figures).
        videos: GIF files (rendered episodes).
    """

    scalars: dict[str, float]
    tables: dict[str, Path]
    images: tuple[Path, ...]
    videos: tuple[Path, ...]


@dataclass(frozen=True)
class RunIdentity:
    """How a run is labelled on a dashboard (wandb ``group`` / ``name`` / ``job_type``)."""

    group: str
    name: str
    job_type: str


def flatten_metrics(metrics: Mapping[str, Any], prefix: str = "") -> dict[str, float]:
    """Numeric leaves of a nested metrics dict, keys joined with ``/``; strings and lists are dropped.

    ``{"overall": {"avg_min_fde6": 1.2}, "predictor": "cv"}`` -> ``{"overall/avg_min_fde6": 1.2}``.
    """
    out: dict[str, float] = {}
    for key, value in metrics.items():
        name = f"{prefix}/{key}" if prefix else str(key)
        if isinstance(value, Mapping):
            out.update(flatten_metrics(value, name))
        elif isinstance(value, bool | int | float | np.integer | np.floating | np.bool_):
            out[name] = float(value)
    return out


def collect_artifacts(metrics: Mapping[str, Any], out_dir: Path) -> RunArtifacts:
    """The scalars of ``metrics`` and the tables / media found in ``out_dir`` (module docstring)."""
    tables = {Path(f).stem: out_dir / f for f in TABLE_FILES if (out_dir / f).is_file()}
    images: list[Path] = []
    videos: list[Path] = []
    for sub in MEDIA_DIRS:
        folder = out_dir / sub
        if folder.is_dir():
            images.extend(sorted(folder.glob("*.png")))
            videos.extend(sorted(folder.glob("*.gif")))
    return RunArtifacts(flatten_metrics(metrics), tables, tuple(images), tuple(videos))


def _job_overrides(overrides: list[str], exclude: list[str]) -> str:
    """``key=value`` overrides of a job, sorted, without ``exclude`` keys, ``logger`` and ``hydra.*``."""
    kept = []
    for item in overrides:
        key = item.split("=", 1)[0].lstrip("+~")
        if key not in exclude and key != "logger" and not key.startswith("hydra"):
            kept.append(item)
    return ",".join(sorted(kept))


def run_identity(cfg: DictConfig) -> RunIdentity:
    """Group, name and job type of the current Hydra job (module docstring)."""
    task = str(OmegaConf.select(cfg, "task.name", default="evaluate"))
    group = str(cfg.get("task_name", "evaluate"))
    name = task
    if HydraConfig.initialized():
        hc = HydraConfig.get()
        if hc.mode == RunMode.MULTIRUN:
            group = str(hc.sweep.dir)
        name = _job_overrides(list(hc.overrides.task), list(hc.job.config.override_dirname.exclude_keys))
        if not name:
            name = f"{task}-{hc.job.num}" if hc.mode == RunMode.MULTIRUN else task
    return RunIdentity(group[-_MAX_WANDB_NAME:], name[:_MAX_WANDB_NAME], task)


def _media_key(path: Path) -> str:
    return f"media/{path.stem}"


def _log_wandb(logger: Any, art: RunArtifacts) -> None:
    import wandb

    run = logger.experiment
    payload: dict[str, Any] = {k: v for k, v in art.scalars.items() if not math.isinf(v)}
    for stem, path in art.tables.items():
        payload[f"table/{stem}"] = wandb.Table(dataframe=pd.read_csv(path))
    for path in art.images:
        payload[_media_key(path)] = wandb.Image(str(path), caption=path.name)
    for path in art.videos:
        payload[_media_key(path)] = wandb.Video(str(path), caption=path.name, format="gif")
    run.log(payload)


def markdown_table(frame: pd.DataFrame, max_rows: int = MAX_TEXT_ROWS) -> str:
    """A markdown table of the first ``max_rows`` rows of ``frame`` (TensorBoard renders it as text)."""
    head = frame.head(max_rows)
    lines = ["| " + " | ".join(map(str, head.columns)) + " |", "|" + "---|" * len(head.columns)]
    lines += ["| " + " | ".join(map(str, row)) + " |" for row in head.itertuples(index=False)]
    if len(frame) > max_rows:
        lines.append(f"\n({len(frame) - max_rows} more rows in the CSV file)")
    return "\n".join(lines)


def _log_tensorboard(logger: Any, art: RunArtifacts) -> None:
    import imageio.v3 as iio

    writer = logger.experiment
    for stem, path in art.tables.items():
        writer.add_text(f"table/{stem}", markdown_table(pd.read_csv(path)), 0)
    for path in art.images:
        image = np.asarray(iio.imread(path))
        if image.ndim == 2:
            image = image[..., None]
        writer.add_image(_media_key(path), image[..., :3], 0, dataformats="HWC")


def _build_logger(name: str, node: DictConfig, ident: RunIdentity) -> Any:
    target = str(node.get("_target_", ""))
    kwargs: dict[str, Any] = {}
    if target.endswith("WandbLogger"):
        if not node.get("group"):
            kwargs["group"] = ident.group
        if not node.get("name"):
            kwargs["name"] = ident.name
        if not node.get("job_type"):
            kwargs["job_type"] = ident.job_type
    return instantiate(node, **kwargs)


def _finish(logger: Any, status: str) -> None:
    try:
        logger.finalize(status)
    finally:
        if type(logger).__name__ == "WandbLogger":
            import wandb

            if wandb.run is not None:
                wandb.finish(exit_code=0 if status == "success" else 1)


def log_evaluation(cfg: DictConfig, metrics: Mapping[str, Any] | None, out_dir: str | Path | None = None) -> list[str]:
    """Send a finished evaluation run to the loggers of ``cfg.logger`` (module docstring).

    Args:
        cfg: the composed ``evaluate.yaml`` config.
        metrics: what the task returned (``None`` for a failed job: nothing is logged).
        out_dir: the run dir (Hydra's output dir by default).
    Returns:
        The names of the loggers written (a failing one is left out, with a warning).
    """
    nodes = cfg.get("logger") or {}
    if metrics is None or not nodes:
        return []
    try:
        run_dir = Path(out_dir) if out_dir is not None else Path(HydraConfig.get().runtime.output_dir)
        art = collect_artifacts(metrics, run_dir)
        ident = run_identity(cfg)
        params = OmegaConf.to_container(cfg, resolve=True)
    except Exception as err:  # a dashboard never fails the evaluation
        log.warning("dashboard logging skipped: %s", err, exc_info=True)
        return []
    written: list[str] = []
    for name, node in nodes.items():
        if node is None:
            continue
        logger = None
        try:
            logger = _build_logger(str(name), node, ident)
            logger.log_hyperparams(params)
            kind = type(logger).__name__
            if kind == "WandbLogger":
                _log_wandb(logger, art)  # scalars, tables and media in one history step
            else:
                logger.log_metrics({k: v for k, v in art.scalars.items() if not math.isinf(v)}, step=0)
            if kind == "TensorBoardLogger":
                _log_tensorboard(logger, art)
            _finish(logger, "success")
            written.append(str(name))
        except Exception as err:  # a dashboard never fails the evaluation
            log.warning("logger %s failed, the run's results stay in %s: %s", name, run_dir, err, exc_info=True)
            if logger is not None:
                try:
                    _finish(logger, "failed")
                except Exception:  # noqa: BLE001 - already reported
                    log.debug("logger %s did not close", name, exc_info=True)
    if written:
        log.info("logged %d scalars, %d tables, %d images, %d videos to %s", len(art.scalars), len(art.tables),
                 len(art.images), len(art.videos), ", ".join(written))
    return written
