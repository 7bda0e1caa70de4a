"""Training: overfitting, checkpoints (weights_only, architecture checks), exact kill-and-resume."""

from __future__ import annotations

from pathlib import Path

import lightning as L
import pytest
import torch
from lightning.pytorch.callbacks import Callback
from model_configs import tiny_module_kwargs, tiny_net
from scene_factory import RandomSceneDataModule, make_scene_inputs

from mind.model.lit_module import (
    CheckpointError,
    CheckpointMismatchError,
    RollingLastCheckpoint,
    ScenePredictionModule,
    ScheduleConfig,
    load_predictor,
    render_prediction,
)
from mind.model.losses import LossConfig, prediction_loss
from mind.model.network import ScenePredictor


def _trainer(tmp: Path, max_steps: int, callbacks: list[Callback], every_n: int = 3) -> L.Trainer:
    return L.Trainer(
        default_root_dir=tmp, max_steps=max_steps, accelerator="cpu", logger=False, enable_progress_bar=False,
        enable_model_summary=False, num_sanity_val_steps=0, limit_val_batches=1,
        callbacks=[RollingLastCheckpoint(dirpath=tmp / "ckpt", save_top_k=0, save_last=True,
                                         every_n_train_steps=every_n), *callbacks],
    )


class _Killed(RuntimeError):
    pass


class _Kill(Callback):
    """Simulates a killed job: raises once ``global_step`` reaches ``step``."""

    def __init__(self, step: int) -> None:
        self.step = step

    def on_train_batch_end(self, trainer: L.Trainer, *args) -> None:
        if trainer.global_step >= self.step:
            raise _Killed(f"killed at step {trainer.global_step}")


def _fit(tmp: Path, max_steps: int, kill: int | None = None, ckpt: Path | None = None) -> ScenePredictionModule:
    L.seed_everything(0, verbose=False)
    module = ScenePredictionModule(**tiny_module_kwargs(num_fusion_layers=1))
    trainer = _trainer(tmp, max_steps, [_Kill(kill)] if kill else [])
    try:
        trainer.fit(module, datamodule=RandomSceneDataModule(num_train=8, batch_size=2), ckpt_path=ckpt)
    except _Killed:
        assert kill is not None
    return module


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> tuple[ScenePredictionModule, Path]:
    tmp = tmp_path_factory.mktemp("trained")
    return _fit(tmp, max_steps=5), tmp / "ckpt" / "last.ckpt"


def test_tiny_model_overfits_one_batch() -> None:
    torch.manual_seed(0)
    net = ScenePredictor(tiny_net(num_fusion_layers=1)["config"])
    x = make_scene_inputs(batch=2, agents=4, lanes=4, seed=0)
    cfg = LossConfig(nll_weight=0.0, reg_weight=1.0, cls_weight=1.0)
    opt = torch.optim.Adam(net.parameters(), lr=3e-3)
    losses = []
    for _ in range(150):
        terms = prediction_loss(net(x), x, cfg)
        opt.zero_grad()
        terms.total.backward()
        opt.step()
        losses.append(terms.total.item())
    assert losses[-1] <= 0.1 * losses[0], (losses[0], losses[-1])
    assert terms.cls.item() == 0.0  # the winner leads every other mode by the margin


def test_checkpoint_reloads_to_identical_outputs_with_weights_only(trained) -> None:
    module, ckpt = trained
    raw = torch.load(ckpt, weights_only=True)  # plain hyper-parameters only
    assert raw["global_step"] == 5 and raw["hyper_parameters"]["net"] == tiny_net(num_fusion_layers=1)
    net = load_predictor(ckpt)
    x = make_scene_inputs(batch=2, agents=5, lanes=6, seed=11)
    module.eval()
    with torch.no_grad():
        ref, out = module.net(x), net(x)
    torch.testing.assert_close(out.means, ref.means, atol=0, rtol=0)
    torch.testing.assert_close(out.covs, ref.covs, atol=0, rtol=0)
    torch.testing.assert_close(out.logits, ref.logits, atol=0, rtol=0)


def test_checkpoint_of_other_architecture_gives_clear_error(trained, tmp_path: Path) -> None:
    _, ckpt = trained
    with pytest.raises(CheckpointMismatchError, match=r"last\.ckpt.*another architecture.*d_model"):
        load_predictor(ckpt, expected_net=tiny_net(d_model=32))
    other = ScenePredictionModule(**tiny_module_kwargs(num_fusion_layers=2))
    trainer = _trainer(tmp_path, 6, [])
    with pytest.raises(CheckpointMismatchError, match=r"last\.ckpt.*fusion\.layers\.1"):
        trainer.fit(other, datamodule=RandomSceneDataModule(num_train=8, batch_size=2), ckpt_path=ckpt)
    bad = tmp_path / "broken.ckpt"
    bad.write_bytes(ckpt.read_bytes()[:100])
    with pytest.raises(CheckpointError, match="broken.ckpt"):
        load_predictor(bad)
    with pytest.raises(FileNotFoundError, match="missing.ckpt"):
        load_predictor(tmp_path / "missing.ckpt")


@pytest.mark.parametrize(
    ("kill", "saved_step", "loader_state"),
    [pytest.param(7, 6, {"epoch": 1, "consumed": 2}, id="mid-epoch"),
     pytest.param(5, 4, {"epoch": 0, "consumed": 4}, id="epoch-end")],
)
def test_kill_and_resume_matches_uninterrupted_run(
    tmp_path: Path, kill: int, saved_step: int, loader_state: dict[str, int]
) -> None:
    # 4 batches per epoch; last.ckpt every 3 steps and at epoch ends (steps 3, 4, 6, 8, 9): a kill
    # raised at step 7 leaves it at step 6 (middle of epoch 1), one at step 5 at step 4 (end of epoch 0).
    straight = _fit(tmp_path / "a", max_steps=10)
    _fit(tmp_path / "b", max_steps=10, kill=kill)
    ckpt = tmp_path / "b" / "ckpt" / "last.ckpt"
    state = torch.load(ckpt, weights_only=True)
    assert state["global_step"] == saved_step
    assert state["loops"]["fit_loop"]["state_dict"]["combined_loader"] == [loader_state]
    resumed = _fit(tmp_path / "b", max_steps=10, ckpt=ckpt)
    for (name, p_a), p_b in zip(straight.named_parameters(), resumed.parameters()):
        assert torch.equal(p_b, p_a), name  # bit-identical
    changed = max((p - q).abs().max().item() for p, q in zip(straight.parameters(), _untrained().parameters()))
    assert changed > 1e-4  # training did move the weights


def _untrained() -> ScenePredictionModule:
    L.seed_everything(0, verbose=False)
    return ScenePredictionModule(**tiny_module_kwargs(num_fusion_layers=1))


def test_warmup_cosine_schedule() -> None:
    sched = ScheduleConfig(warmup_steps=10, warmup_start_factor=0.0, min_lr_factor=0.1)
    assert sched.factor(0, 110) == 0.0
    assert sched.factor(5, 110) == pytest.approx(0.5)
    assert sched.factor(10, 110) == pytest.approx(1.0)
    assert sched.factor(60, 110) == pytest.approx(0.55)
    assert sched.factor(110, 110) == pytest.approx(0.1)
    with pytest.raises(ValueError, match="warmup_steps"):
        ScheduleConfig(warmup_steps=-1)


def test_render_prediction_draws_an_image(trained) -> None:
    module, _ = trained
    x = make_scene_inputs(batch=1, agents=4, lanes=4, seed=2)
    with torch.no_grad():
        img = render_prediction(x, module.net.eval()(x))
    assert img.dtype.name == "uint8" and img.ndim == 3 and img.shape[2] == 3
    assert (img < 200).any() and (img == 255).any()  # something drawn on a white background


@pytest.mark.slow
def test_compiled_predictor_equals_the_eager_one(trained) -> None:
    """``load_predictor(compile=True)``: the same network class and weights, outputs equal to float
    rounding over two shape families (batch 2 and batch 3 with other agent and lane counts)."""
    _, ckpt = trained
    eager, compiled = load_predictor(ckpt), load_predictor(ckpt, compile=True)
    assert isinstance(compiled, type(eager))
    for x in (make_scene_inputs(batch=2, agents=5, lanes=6, seed=11), make_scene_inputs(batch=3, agents=7, lanes=9, seed=12)):
        with torch.inference_mode():
            ref, out = eager(x), compiled(x)
        torch.testing.assert_close(out.means, ref.means, atol=1e-4, rtol=1e-4)
        torch.testing.assert_close(out.logits, ref.logits, atol=1e-4, rtol=1e-4)
