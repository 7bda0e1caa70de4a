"""Lightning training of the scene predictor, checkpoint checks and :func:`load_predictor`.

Hyper-parameters are stored as plain Python containers (``dict``/``list``/``str``/numbers),
so every checkpoint loads with ``torch.load(..., weights_only=True)``. A checkpoint whose
network does not match the requested one (different keys or tensor shapes) raises
:class:`CheckpointMismatchError` naming the file and the offending keys.
"""

from __future__ import annotations

import logging
import math
import random
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import lightning as L
import numpy as np
import torch
from hydra.utils import instantiate
from lightning.pytorch.callbacks import ModelCheckpoint
from lightning.pytorch.utilities.exceptions import SIGTERMException
from omegaconf import DictConfig, ListConfig, OmegaConf
from torchmetrics import MeanMetric

from mind.data.batch import SceneInputs
from mind.model.losses import LossConfig, LossTerms, forecast_metrics, prediction_loss
from mind.model.network import ACTION_PARAMS, ScenePredictor
from mind.model.outputs import JointPrediction
from mind.types import NUM_FUTURE_STEPS
from mind.utils.validate import check_numeric_fields

log = logging.getLogger(__name__)


class CheckpointError(ValueError):
    """A checkpoint file cannot be used; the message names the file and the reason."""


class CheckpointMismatchError(CheckpointError):
    """A checkpoint holds a network of another architecture than the one requested."""


@dataclass(frozen=True)
class ScheduleConfig:
    """Linear warm-up then cosine decay of the learning rate, stepped every optimiser step.

    Attributes:
        warmup_steps: steps of linear warm-up.
        warmup_start_factor: lr factor at step 0.
        min_lr_factor: lr factor at the end of the cosine.
        total_steps: steps of the whole schedule; ``None`` = the trainer's
            ``estimated_stepping_batches``.
    """

    warmup_steps: int = 100
    warmup_start_factor: float = 0.01
    min_lr_factor: float = 0.01
    total_steps: int | None = None

    def __post_init__(self) -> None:
        check_numeric_fields(self, "model.scheduler")  # types before the range checks below
        if self.warmup_steps < 0:
            raise ValueError(f"scheduler config key 'warmup_steps' must be >= 0, got {self.warmup_steps}")
        for name in ("warmup_start_factor", "min_lr_factor"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"scheduler config key {name!r} must be in [0, 1], got {getattr(self, name)}")
        if self.total_steps is not None and self.total_steps < 1:
            raise ValueError(f"scheduler config key 'total_steps' must be >= 1 or null, got {self.total_steps}")

    def factor(self, step: int, total_steps: int) -> float:
        """Learning-rate multiplier at optimiser step ``step`` of ``total_steps``."""
        if step < self.warmup_steps:
            return self.warmup_start_factor + (1.0 - self.warmup_start_factor) * step / self.warmup_steps
        span = max(total_steps - self.warmup_steps, 1)
        progress = min((step - self.warmup_steps) / span, 1.0)
        return self.min_lr_factor + (1.0 - self.min_lr_factor) * 0.5 * (1.0 + math.cos(math.pi * progress))


def to_plain(value: Any) -> Any:
    """OmegaConf containers (resolved) -> plain dicts/lists; tuples -> lists; others unchanged."""
    if isinstance(value, DictConfig | ListConfig):
        return OmegaConf.to_container(value, resolve=True)
    if isinstance(value, Mapping):
        return {str(k): to_plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [to_plain(v) for v in value]
    return value


def _shape_mismatches(
    expected: Mapping[str, torch.Tensor], found: Mapping[str, torch.Tensor], limit: int = 8
) -> list[str]:
    """Human-readable differences between two state dicts (missing/unexpected keys, shapes)."""
    issues = [f"missing {k}" for k in expected if k not in found]
    issues += [f"unexpected {k}" for k in found if k not in expected]
    issues += [
        f"{k}: checkpoint {tuple(found[k].shape)} vs model {tuple(v.shape)}"
        for k, v in expected.items()
        if k in found and tuple(found[k].shape) != tuple(v.shape)
    ]
    if len(issues) > limit:
        issues = issues[:limit] + [f"... and {len(issues) - limit} more"]
    return issues


def _config_diff(stored: Mapping[str, Any], requested: Mapping[str, Any]) -> dict[str, tuple[Any, Any]]:
    stored_cfg = dict(stored.get("config", stored))
    requested_cfg = dict(requested.get("config", requested))
    keys = sorted(set(stored_cfg) | set(requested_cfg))
    return {k: (stored_cfg.get(k), requested_cfg.get(k)) for k in keys if stored_cfg.get(k) != requested_cfg.get(k)}


class ScenePredictionModule(L.LightningModule):
    """Trains :class:`ScenePredictor` with WTA + max-margin losses.

    Args:
        net: ``_target_`` config of the network (built with ``hydra.utils.instantiate``).
        loss: ``_target_`` config of a :class:`LossConfig`.
        optimizer: ``_target_`` config of a torch optimiser with ``_partial_: true``.
        scheduler: ``_target_`` config of a :class:`ScheduleConfig`.
        use_route: condition the ego on its route command during training/validation.
        route_dropout: per-scene probability of hiding the route command in training, so the
            same network also predicts unconditioned (``use_route=False``). Its random draw is
            seeded by the global step, so a resumed run draws the same masks.
        num_plot_scenes: validation scenes drawn to TensorBoard/wandb per validation epoch.
    """

    def __init__(
        self,
        net: Mapping[str, Any],
        loss: Mapping[str, Any],
        optimizer: Mapping[str, Any],
        scheduler: Mapping[str, Any],
        use_route: bool = True,
        route_dropout: float = 0.0,
        num_plot_scenes: int = 1,
    ) -> None:
        super().__init__()
        if not 0.0 <= route_dropout <= 1.0:
            raise ValueError(f"model config key 'route_dropout' must be in [0, 1], got {route_dropout}")
        hparams = {
            "net": to_plain(net),
            "loss": to_plain(loss),
            "optimizer": to_plain(optimizer),
            "scheduler": to_plain(scheduler),
            "use_route": bool(use_route),
            "route_dropout": float(route_dropout),
            "num_plot_scenes": int(num_plot_scenes),
        }
        self.save_hyperparameters(hparams)
        self.net: ScenePredictor = instantiate(hparams["net"])
        self.loss_config: LossConfig = instantiate(hparams["loss"])
        self.schedule: ScheduleConfig = instantiate(hparams["scheduler"])
        if not isinstance(self.loss_config, LossConfig):
            raise ValueError(f"model config key 'loss' must build a LossConfig, got {type(self.loss_config)}")
        if not isinstance(self.schedule, ScheduleConfig):
            raise ValueError(f"model config key 'scheduler' must build a ScheduleConfig, got {type(self.schedule)}")
        self.val_ade, self.val_fde, self.val_marginal_ade = MeanMetric(), MeanMetric(), MeanMetric()
        self._plot_batch: tuple[SceneInputs, JointPrediction] | None = None
        self._rng_to_restore: dict[str, Any] | None = None

    # -- steps ------------------------------------------------------------------------------
    def forward(self, inputs: SceneInputs, use_route: bool | None = None, num_steps: int | None = None) -> JointPrediction:
        return self.net(inputs, use_route=self.hparams.use_route if use_route is None else use_route, num_steps=num_steps)

    def _drop_routes(self, batch: SceneInputs) -> SceneInputs:
        p = self.hparams.route_dropout
        if p <= 0.0:
            return batch
        gen = torch.Generator().manual_seed(int(self.global_step))
        keep = torch.rand(batch.batch_size, generator=gen) >= p
        return batch.replace(route_mask=batch.route_mask & keep.to(batch.route_mask.device))

    def _log_terms(self, stage: str, terms: LossTerms, batch_size: int) -> None:
        """``train/*`` per step, ``val/*`` per epoch (averaged over batches and processes)."""
        train = stage == "train"
        for name, value in (("loss", terms.total), ("loss_nll", terms.nll), ("loss_reg", terms.reg),
                            ("loss_cls", terms.cls)):
            self.log(f"{stage}/{name}", value.detach(), on_step=train, on_epoch=not train, batch_size=batch_size,
                     sync_dist=not train, prog_bar=name == "loss")

    def training_step(self, batch: SceneInputs, batch_idx: int) -> torch.Tensor:
        batch = self._drop_routes(batch)
        pred = self(batch)
        terms = prediction_loss(pred, batch, self.loss_config)
        self._log_terms("train", terms, batch.batch_size)
        return terms.total

    def validation_step(self, batch: SceneInputs, batch_idx: int) -> None:
        pred = self(batch)
        terms = prediction_loss(pred, batch, self.loss_config)
        self._log_terms("val", terms, batch.batch_size)
        metrics = forecast_metrics(pred, batch)
        w = metrics.valid.to(pred.means.dtype)
        self.val_ade.update(metrics.min_ade, w)
        self.val_fde.update(metrics.min_fde, w)
        self.val_marginal_ade.update(metrics.marginal_min_ade, w)
        self.log("val/minADE", self.val_ade, on_epoch=True, prog_bar=True)
        self.log("val/minFDE", self.val_fde, on_epoch=True, prog_bar=True)
        self.log("val/marginal_minADE", self.val_marginal_ade, on_epoch=True)
        if batch_idx == 0 and self._plot_loggers() and not self.trainer.sanity_checking:
            n = min(self.hparams.num_plot_scenes, batch.batch_size)
            cpu = pred.to("cpu")
            self._plot_batch = (
                batch.index(slice(0, n)).to("cpu"),
                JointPrediction(means=cpu.means[:n], covs=cpu.covs[:n], logits=cpu.logits[:n]),
            )

    def _plot_loggers(self) -> list[Any]:
        from lightning.pytorch.loggers import TensorBoardLogger, WandbLogger

        if self.hparams.num_plot_scenes <= 0 or self._trainer is None or not self.trainer.is_global_zero:
            return []
        return [lg for lg in self.loggers if isinstance(lg, TensorBoardLogger | WandbLogger)]

    def on_validation_epoch_end(self) -> None:
        if self._plot_batch is None:
            return
        from lightning.pytorch.loggers import TensorBoardLogger

        inputs, pred = self._plot_batch
        self._plot_batch = None
        images = [render_prediction(inputs.index(slice(i, i + 1)), pred, i) for i in range(inputs.batch_size)]
        for lg in self._plot_loggers():
            for i, img in enumerate(images):
                if isinstance(lg, TensorBoardLogger):
                    lg.experiment.add_image(f"val/prediction_{i}", img, self.global_step, dataformats="HWC")
                else:
                    lg.log_image(key=f"val/prediction_{i}", images=[img], step=self.global_step)

    # -- optimisation -----------------------------------------------------------------------
    def configure_optimizers(self) -> dict[str, Any]:
        optimizer = instantiate(self.hparams.optimizer)(params=self.parameters())
        total = self.schedule.total_steps or int(self.trainer.estimated_stepping_batches)
        schedule = self.schedule
        scheduler = torch.optim.lr_scheduler.LambdaLR(optimizer, lambda step: schedule.factor(step, total))
        return {"optimizer": optimizer, "lr_scheduler": {"scheduler": scheduler, "interval": "step"}}

    # -- checkpoints ------------------------------------------------------------------------
    def on_save_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        """Store the global RNG states (torch, CUDA, numpy, Python) for an exact resume (dropout)."""
        checkpoint["rng_states"] = collect_rng_states()

    def on_load_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        """Refuse a checkpoint of another architecture before Lightning loads its weights.

        The stored RNG states are put back just before the first training step after the
        resume (:meth:`on_train_batch_start`), so nothing the trainer draws while setting up
        shifts the dropout stream.
        """
        source = getattr(self._trainer, "ckpt_path", None) if self._trainer is not None else None
        check_state_dict(self.state_dict(), checkpoint.get("state_dict", {}), source or "<checkpoint>",
                         checkpoint.get("hyper_parameters", {}).get("net"), self.hparams.net)
        self._rng_to_restore = checkpoint.get("rng_states")
        if self._rng_to_restore is None and self._trainer is not None:
            log.warning("checkpoint %s holds no RNG states: the resumed run draws other dropout masks", source)

    def on_train_batch_start(self, batch: SceneInputs, batch_idx: int) -> None:
        if self._rng_to_restore is not None:
            restore_rng_states(self._rng_to_restore)
            self._rng_to_restore = None


class RollingLastCheckpoint(ModelCheckpoint):
    """Keeps ``last.ckpt`` fresh: every ``every_n_train_steps`` steps, at every epoch end and at an interrupt.

    Lightning's ``ModelCheckpoint`` triggers on steps or on epochs, not both; a killed run
    resumes from this file (``ckpt_path=.../last.ckpt``) at most ``every_n_train_steps`` steps
    back, mid-epoch included (exactly, when the train loader implements ``state_dict``). On
    SIGTERM (and SIGINT, which :mod:`mind.tasks.runner` hands to the same handler) Lightning
    stops after the current batch by raising ``SIGTERMException``; ``last.ckpt`` is then written
    at that step, so the resumed run loses nothing. Other exceptions can stop training in the
    middle of a step and leave ``last.ckpt`` as it was.
    """

    def on_train_epoch_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        super().on_train_epoch_end(trainer, pl_module)
        if self.save_last and not self._should_skip_saving_checkpoint(trainer):
            self._save_last_checkpoint(trainer, self._monitor_candidates(trainer))

    def on_exception(self, trainer: L.Trainer, pl_module: L.LightningModule, exception: BaseException) -> None:
        super().on_exception(trainer, pl_module, exception)
        if not isinstance(exception, SIGTERMException) or not self.save_last:
            return
        if self._should_skip_saving_checkpoint(trainer):  # e.g. already written at this step
            log.info("interrupted at global step %d; %s is up to date", trainer.global_step, self.last_model_path)
            return
        self._save_last_checkpoint(trainer, self._monitor_candidates(trainer))
        log.info("interrupted at global step %d: wrote %s", trainer.global_step, self.last_model_path)


class TrainingClock(L.Callback):
    """Logs ``train/wall_s``: the wall seconds spent training so far, validation excluded.

    The clock runs from the start of each training epoch (and the end of each validation) to
    every training batch's end, so data loading counts and validation does not; its total is
    saved in the checkpoint and continues after a resume. Runs that share a machine at one
    thread each thus log roughly their own core-seconds: the compute axis of
    :mod:`mind.report.learning_curve`.
    """

    def __init__(self) -> None:
        self.elapsed_s = 0.0
        self._mark: float | None = None

    def _start(self) -> None:
        self._mark = time.perf_counter()

    def on_train_epoch_start(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        self._start()

    def on_validation_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        self._start()

    def on_train_batch_end(self, trainer: L.Trainer, pl_module: L.LightningModule, outputs: Any, batch: Any,
                           batch_idx: int) -> None:
        now = time.perf_counter()
        if self._mark is not None:
            self.elapsed_s += now - self._mark
        self._mark = now
        pl_module.log("train/wall_s", self.elapsed_s, on_step=True, on_epoch=False, batch_size=1)

    def state_dict(self) -> dict[str, Any]:
        return {"elapsed_s": self.elapsed_s}

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        self.elapsed_s = float(state_dict["elapsed_s"])


def collect_rng_states() -> dict[str, Any]:
    """Global RNG states of torch (CPU and every CUDA device), numpy and Python ``random``.

    Plain containers and tensors only, so a checkpoint holding them still loads with
    ``torch.load(..., weights_only=True)``.
    """
    name, keys, pos, has_gauss, cached_gaussian = np.random.get_state(legacy=True)
    return {
        "torch": torch.get_rng_state(),
        "cuda": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else [],
        "numpy": {"name": str(name), "keys": torch.from_numpy(np.asarray(keys, dtype=np.int64)), "pos": int(pos),
                  "has_gauss": int(has_gauss), "cached_gaussian": float(cached_gaussian)},
        "python": random.getstate(),
    }


def restore_rng_states(states: Mapping[str, Any]) -> None:
    """Inverse of :func:`collect_rng_states`; CUDA states are restored only on as many devices."""
    torch.set_rng_state(states["torch"])
    cuda = list(states.get("cuda") or [])
    if cuda and torch.cuda.is_available():
        if len(cuda) == torch.cuda.device_count():
            torch.cuda.set_rng_state_all(cuda)
        else:
            log.warning("checkpoint RNG states are for %d CUDA devices, %d visible: CUDA RNG not restored",
                        len(cuda), torch.cuda.device_count())
    npy = states["numpy"]
    np.random.set_state((npy["name"], npy["keys"].numpy().astype(np.uint32), npy["pos"], npy["has_gauss"],
                         npy["cached_gaussian"]))
    version, internal, gauss_next = states["python"]
    random.setstate((version, tuple(internal), gauss_next))


def check_state_dict(
    expected: Mapping[str, torch.Tensor],
    found: Mapping[str, torch.Tensor],
    source: str | Path,
    stored_net: Mapping[str, Any] | None = None,
    requested_net: Mapping[str, Any] | None = None,
) -> None:
    """Raise :class:`CheckpointMismatchError` if ``found`` cannot load into ``expected``.

    The message names ``source``, the mismatching keys/shapes and, when both configs are
    known, the differing network config keys (stored vs requested).
    """
    issues = _shape_mismatches(expected, found)
    diff = _config_diff(stored_net, requested_net) if stored_net and requested_net else {}
    if issues:
        cfg = f"; network config differs (checkpoint vs requested): {diff}" if diff else ""
        raise CheckpointMismatchError(
            f"checkpoint {source} holds a network of another architecture: {'; '.join(issues)}{cfg}"
        )
    if diff:
        log.warning("checkpoint %s: network config differs but weights fit: %s", source, diff)


def load_checkpoint_file(ckpt_path: str | Path, map_location: str | torch.device = "cpu") -> dict[str, Any]:
    """``torch.load(weights_only=True)`` with clear errors naming the file."""
    path = Path(ckpt_path)
    if not path.is_file():
        raise FileNotFoundError(f"checkpoint {path} does not exist")
    try:
        ckpt = torch.load(path, map_location=map_location, weights_only=True)
    except Exception as err:  # corrupt, truncated or unsafe pickle
        raise CheckpointError(f"checkpoint {path} cannot be read with weights_only=True: {err}") from err
    if not isinstance(ckpt, dict) or "state_dict" not in ckpt:
        raise CheckpointError(f"checkpoint {path} has no 'state_dict' (not a Lightning checkpoint)")
    net_cfg = ckpt.get("hyper_parameters", {}).get("net")
    if not isinstance(net_cfg, Mapping):
        raise CheckpointError(f"checkpoint {path} has no 'hyper_parameters.net' network config")
    stored = net_cfg.get("config")
    if isinstance(stored, Mapping) and "trajectory" not in stored:
        # Checkpoints written before the decoder became a choice decode free per-step actions: their
        # trajectory head has one output group per future step (the kinematic head has fewer).
        biases = [v for k, v in ckpt["state_dict"].items() if k.startswith("net.traj_head.") and k.endswith(".bias")]
        steps = int(stored.get("num_future_steps", NUM_FUTURE_STEPS))
        if biases and biases[-1].shape[0] == steps * ACTION_PARAMS:
            ckpt["hyper_parameters"]["net"] = {**net_cfg, "config": {**stored, "trajectory": "actions"}}
    return ckpt


def load_predictor(
    ckpt_path: str | Path,
    map_location: str | torch.device = "cpu",
    expected_net: Mapping[str, Any] | None = None,
    compile: bool = False,
) -> ScenePredictor:
    """Build the network stored in a training checkpoint, load its weights, set eval mode.

    Args:
        ckpt_path: a ``.ckpt`` written by :class:`ScenePredictionModule` training.
        map_location: device for the weights.
        expected_net: optional network ``_target_`` config the caller requires; a checkpoint
            whose weights do not fit it raises :class:`CheckpointMismatchError`.
        compile: compile the network's forward in place (``nn.Module.compile``, inductor, dynamic
            shapes): the first calls of each new shape family compile (about a minute on two CPU
            cores), later ones run faster (``benchmarks/bench_closed_loop.py --compile``); the
            outputs equal the eager ones to float rounding.
    """
    ckpt = load_checkpoint_file(ckpt_path, map_location)
    stored = ckpt["hyper_parameters"]["net"]
    state = {k[len("net."):]: v for k, v in ckpt["state_dict"].items() if k.startswith("net.")}
    net_cfg = to_plain(expected_net) if expected_net is not None else stored
    net: ScenePredictor = instantiate(net_cfg)
    check_state_dict(net.state_dict(), state, ckpt_path, stored, net_cfg)
    net.load_state_dict(state)
    net = net.to(map_location).eval()
    if compile:
        net.compile(dynamic=True)
    return net


def render_prediction(inputs: SceneInputs, pred: JointPrediction, index: int = 0) -> np.ndarray:
    """Draw one scene: lanes, agent histories, ground truth and the K modes (scene frame).

    Args:
        inputs: a single scene (batch 1).
        pred: predictions whose scene ``index`` belongs to ``inputs``.
    Returns:
        uint8 RGB image ``[H, W, 3]``.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    one = JointPrediction(means=pred.means[index : index + 1], covs=pred.covs[index : index + 1],
                          logits=pred.logits[index : index + 1])
    scene = one.to_scene_frame(inputs.agent_pose)
    means = scene.means[0].detach().numpy()  # [K, A, F, 2]
    probs = one.probs[0].detach().numpy()
    agent_mask = inputs.agent_mask[0].numpy()

    def to_scene(pts: torch.Tensor, pose: torch.Tensor) -> np.ndarray:
        c, s = torch.cos(pose[..., 2]), torch.sin(pose[..., 2])
        x = c[..., None] * pts[..., 0] - s[..., None] * pts[..., 1] + pose[..., None, 0]
        y = s[..., None] * pts[..., 0] + c[..., None] * pts[..., 1] + pose[..., None, 1]
        return torch.stack([x, y], -1).numpy()

    lanes = to_scene(inputs.lane_points[0, ..., :2], inputs.lane_pose[0])  # [L, P, 2]
    hist = to_scene(inputs.agent_hist[0, ..., :2], inputs.agent_pose[0])  # [A, H, 2]
    hist_valid = inputs.agent_hist[0, ..., 6].numpy() > 0.5
    gt = to_scene(inputs.fut_pos[0], inputs.agent_pose[0])
    gt_valid = inputs.fut_valid[0].numpy()
    fig, ax = plt.subplots(figsize=(5, 5), dpi=80)
    for lane in lanes[inputs.lane_mask[0].numpy()]:
        ax.plot(lane[:, 0], lane[:, 1], color="0.8", lw=1)
    colors = plt.cm.tab10(np.arange(means.shape[0]) % 10)
    order = np.argsort(probs)
    for k in order:
        for a in np.flatnonzero(agent_mask):
            ax.plot(means[k, a, :, 0], means[k, a, :, 1], color=colors[k], lw=1.2,
                    alpha=0.3 + 0.7 * float(probs[k] / probs.max()))
    for a in np.flatnonzero(agent_mask):
        ax.plot(hist[a, hist_valid[a], 0], hist[a, hist_valid[a], 1], color="k", lw=1.5)
        ax.plot(gt[a, gt_valid[a], 0], gt[a, gt_valid[a], 1], color="k", lw=1, ls="--")
    ax.scatter(hist[0, -1, 0], hist[0, -1, 1], color="tab:blue", s=30, zorder=5)
    ax.set_aspect("equal")
    ax.set_title(f"modes (max prob {probs.max():.2f})", fontsize=9)
    fig.tight_layout()
    fig.canvas.draw()
    img = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    plt.close(fig)
    return img
