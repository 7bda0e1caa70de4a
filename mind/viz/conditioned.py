"""Conditioned scenario predictions (paper Fig. 8): one scene, three route commands.

The history and the map stay the same; only the ego's route command changes. The three routes
come from the lane graph (:func:`mind.data.features.command_routes.command_routes`: which lane
chain each of left / straight / right follows at the first fork). :func:`render_fig8` predicts the
three commands in one batched call (``build_scene_inputs(..., route_override=...)``) and draws
one panel each: map, histories, the route, every mode's means of all agents (one colour per
mode, opacity by probability) with 2-sigma ellipses every second.

Library use (the prediction task calls it)::

    render_fig8(predictor, scenario, "results/figures/fig8_conditioned.png")

Command line (``key=value`` arguments, see :class:`ConditionedCliConfig`)::

    python -m mind.viz.conditioned ckpt_path=checkpoints/mind_cpu.ckpt out=results/figures/fig8_conditioned.png
    python -m mind.viz.conditioned ckpt_path=... scenario=../shared/av2_samples/<id> out=fig8.png
"""

from __future__ import annotations

import logging
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402
from matplotlib.collections import LineCollection, PolyCollection  # noqa: E402
from omegaconf import MISSING, OmegaConf  # noqa: E402

from mind.data.features import FeatureConfig, build_map_tokens, build_scene_inputs  # noqa: E402
from mind.data.features.command_routes import RouteSettings, command_routes  # noqa: E402
from mind.data.scenario import Scenario  # noqa: E402
from mind.tree.builder import Predictor  # noqa: E402
from mind.utils.torch_utils import module_device  # noqa: E402
from mind.utils.validate import check_numeric_fields  # noqa: E402
from mind.viz.scene import SceneStyle, plot_scenario  # noqa: E402
from mind.viz.trees import ellipse_polygons  # noqa: E402

logger = logging.getLogger(__name__)

COMMAND_LABELS: dict[str, str] = {"left": "Turning left", "straight": "Going straight", "right": "Turning right"}


@dataclass(frozen=True)
class ConditionedPrediction:
    """Predictions of one scene under several route commands (map frame).

    Attributes:
        commands: the command of each batch row.
        routes: the route polyline of each command, map frame.
        means: float64 ``[C, K, A, F, 2]`` (m). covs: float64 ``[C, K, A, F, 2, 2]`` (m^2).
        probs: float64 ``[C, K]``. agent_mask: bool ``[A]``.
    """

    commands: tuple[str, ...]
    routes: tuple[np.ndarray, ...]
    means: np.ndarray
    covs: np.ndarray
    probs: np.ndarray
    agent_mask: np.ndarray


def predict_conditioned(
    predictor: Predictor,
    scenario: Scenario,
    routes: dict[str, np.ndarray],
    features: FeatureConfig | None = None,
) -> ConditionedPrediction:
    """Predict ``scenario`` once per route command, in one batched call (``use_route=True``)."""
    features = features or FeatureConfig()
    commands = tuple(routes)
    tokens = build_map_tokens(scenario.map, features)
    inputs = build_scene_inputs(
        [scenario] * len(commands), features, route_override=[routes[c] for c in commands],
        map_tokens=[tokens] * len(commands),
    )
    if not bool(inputs.route_mask.all()):
        raise ValueError(f"{scenario.scenario_id}: a command route could not be turned into a route command")
    device = module_device(predictor)
    with torch.inference_mode():
        out = predictor(inputs.to(device), use_route=True)
        scene = out.to_scene_frame(inputs.agent_pose.to(out.means.device))
    origin = inputs.origin.double().numpy()  # [C, 3]
    c, s = np.cos(origin[:, 2]), np.sin(origin[:, 2])
    rot = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)  # [C, 2, 2]
    means = np.einsum("cij,ckafj->ckafi", rot, scene.means.cpu().double().numpy()) + origin[:, None, None, None, :2]
    r = rot[:, None, None, None]
    covs = r @ scene.covs.cpu().double().numpy() @ np.swapaxes(r, -1, -2)
    return ConditionedPrediction(
        commands=commands,
        routes=tuple(routes[c] for c in commands),
        means=means,
        covs=covs,
        probs=out.probs.cpu().double().numpy(),
        agent_mask=inputs.agent_mask[0].numpy().astype(bool),
    )


@dataclass(frozen=True)
class ConditionedStyle:
    """Settings of :func:`render_fig8` (panel size in inches, dpi, ellipse spacing in steps)."""

    panel_in: float = 4.8
    dpi: int = 110
    ellipse_every_steps: int = 10
    sigma_scale: float = 2.0
    margin_m: float = 12.0
    min_view_m: float = 50.0

    def __post_init__(self) -> None:
        check_numeric_fields(self, "ConditionedStyle")  # types before the range checks below
        for key in ("panel_in", "sigma_scale", "margin_m", "min_view_m"):
            if not getattr(self, key) > 0:
                raise ValueError(f"ConditionedStyle.{key}={getattr(self, key)} must be > 0")
        if self.ellipse_every_steps < 1:
            raise ValueError(f"ConditionedStyle.ellipse_every_steps={self.ellipse_every_steps} must be >= 1")
        if not 20 <= self.dpi <= 600:
            raise ValueError(f"ConditionedStyle.dpi={self.dpi} must be in [20, 600]")


def render_fig8(
    predictor: Predictor,
    scenario: Scenario,
    out_path: str | Path,
    features: FeatureConfig | None = None,
    route_settings: RouteSettings | None = None,
    style: ConditionedStyle | None = None,
) -> Path:
    """Draw Fig. 8 for ``scenario`` into the PNG ``out_path`` (see the module docstring).

    Args:
        predictor: ``forward(SceneInputs, use_route) -> JointPrediction`` (eval mode).
        scenario: an intersection scene whose ego lane reaches a fork.
        out_path: PNG path (parents created).
        features: the network's feature settings (default :class:`FeatureConfig`).
        route_settings: :class:`RouteSettings`.
        style: :class:`ConditionedStyle`.
    Returns:
        ``out_path``.
    """
    style = style or ConditionedStyle()
    pred = predict_conditioned(predictor, scenario, command_routes(scenario, route_settings), features)
    out = Path(out_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    n, k = len(pred.commands), pred.means.shape[1]
    mode_colours = plt.get_cmap("tab10")(np.arange(k) % 10)
    cur = scenario.current_step
    past = scenario.replace(tracks=scenario.tracks.slice_time(0, cur + 1))
    agents = np.flatnonzero(pred.agent_mask)
    steps = np.arange(style.ellipse_every_steps - 1, pred.means.shape[3], style.ellipse_every_steps)
    fig, axes = plt.subplots(1, n, figsize=(style.panel_in * n, style.panel_in), dpi=style.dpi, squeeze=False)
    try:
        for i, command in enumerate(pred.commands):
            ax = axes[0, i]
            plot_scenario(past, ax=ax, style=SceneStyle(margin_m=style.margin_m, min_view_m=style.min_view_m), title="")
            route = pred.routes[i]
            ax.plot(route[:, 0], route[:, 1], color="#084594", lw=7, alpha=0.35, solid_capstyle="round", zorder=3,
                    label="route command")
            ax.annotate("", xy=route[-1], xytext=route[max(len(route) - 4, 0)], zorder=4,
                        arrowprops=dict(arrowstyle="-|>", color="#084594", lw=2, alpha=0.8))
            probs = pred.probs[i]
            alpha = 0.25 + 0.75 * probs / max(probs.max(), 1e-12)
            kk, aa = np.meshgrid(np.arange(k), agents, indexing="ij")
            kk, aa = kk.reshape(-1), aa.reshape(-1)
            lines = pred.means[i][kk, aa]  # [S, F, 2]
            colours = mode_colours[kk].copy()
            colours[:, 3] = alpha[kk]
            widths = np.where(aa == 0, 2.2, 1.0)
            ax.add_collection(LineCollection(list(lines), colors=colours, linewidths=widths, zorder=6))
            centres = lines[:, steps].reshape(-1, 2)
            covs = pred.covs[i][kk, aa][:, steps].reshape(-1, 2, 2)
            face = np.repeat(colours, len(steps), axis=0)
            edge = face.copy()
            face[:, 3] *= 0.12
            edge[:, 3] *= 0.5
            ax.add_collection(PolyCollection(ellipse_polygons(centres, covs, style.sigma_scale), facecolors=face,
                                             edgecolors=edge, linewidths=0.5, zorder=5))
            # view: the route and the ego's predictions (other agents may leave it)
            drawn = np.concatenate([pred.means[i][:, 0].reshape(-1, 2), route])
            lo, hi = drawn.min(axis=0), drawn.max(axis=0)
            centre = (lo + hi) / 2.0
            half = max(float((hi - lo).max()) + 2 * style.margin_m, style.min_view_m) / 2.0
            ax.set_xlim(centre[0] - half, centre[0] + half)
            ax.set_ylim(centre[1] - half, centre[1] + half)
            ax.set_title(f"{COMMAND_LABELS.get(command, command)} (top mode p={probs.max():.2f})", fontsize=9)
        fig.suptitle(f"{scenario.scenario_id}: predictions conditioned on the route command", fontsize=10)
        fig.tight_layout()
        fig.savefig(out, dpi=style.dpi)
    finally:
        plt.close(fig)
    logger.info("wrote %s (%.0f kB)", out, out.stat().st_size / 1e3)
    return out


def find_fork_scenario(kind: str, first_seed: int, max_tries: int = 20, settings: RouteSettings | None = None,
                       generator_config: object = None) -> Scenario:
    """The first synthetic scene of ``kind`` from ``first_seed`` on whose ego lane reaches a fork.

    Raises:
        ValueError: none of ``max_tries`` seeds has one.
    """
    from mind.data.sources import generate_synthetic

    for seed in range(first_seed, first_seed + max_tries):
        scenario = generate_synthetic(kind, seed, generator_config)
        try:
            command_routes(scenario, settings)
        except ValueError:
            continue
        return scenario
    raise ValueError(f"no synthetic {kind} scene with a fork ahead of the ego in seeds [{first_seed}, "
                     f"{first_seed + max_tries})")


@dataclass
class ConditionedCliConfig:
    """Arguments of ``python -m mind.viz.conditioned key=value ...``.

    Attributes:
        ckpt_path: checkpoint of the network (``mind.model.lit_module.load_predictor``).
        out: PNG written.
        scenario: AV2-layout scenario folder; ``None`` uses a synthetic scene of ``kind``.
        kind: synthetic scene family.
        seed: first synthetic seed tried (default: the synthetic test split's first seed).
        features: feature settings (keys of :class:`FeatureConfig`).
        torch_threads: torch threads.
    """

    ckpt_path: str = MISSING
    out: str = "results/figures/fig8_conditioned.png"
    scenario: str | None = None
    kind: str = "intersection"
    seed: int = 2_000_000
    features: dict = field(default_factory=dict)
    torch_threads: int = 1


def main(argv: Sequence[str] | None = None) -> Path:
    """CLI entry point (see :class:`ConditionedCliConfig`)."""
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    args = list(sys.argv[1:] if argv is None else argv)
    try:
        cfg = OmegaConf.merge(OmegaConf.structured(ConditionedCliConfig), OmegaConf.from_dotlist(args))
        ckpt_path = str(cfg.ckpt_path)
    except Exception as err:
        raise SystemExit(f"mind.viz.conditioned: bad arguments {args}: {err}") from err
    from mind.model.lit_module import load_predictor

    torch.set_num_threads(int(cfg.torch_threads))
    features = FeatureConfig(**OmegaConf.to_container(cfg.features))
    predictor = load_predictor(ckpt_path)
    if cfg.scenario is not None:
        from mind.data.av2 import load_scenario

        scenario = load_scenario(Path(cfg.scenario))
    else:
        scenario = find_fork_scenario(str(cfg.kind), int(cfg.seed))
    return render_fig8(predictor, scenario, cfg.out, features=features)



if __name__ == "__main__":
    main()
