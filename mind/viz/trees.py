"""Scenario-tree pictures (paper Fig. 9): predictions with 2-sigma ellipses and tree topologies.

:func:`render_fig9` draws, for one sequence, one column per method (SS, AIME, BF-SRCH): on top
the map with the agents' histories and every drawn scenario's predicted means of all agents,
with 2-sigma ellipses every ``ellipse_every_steps`` steps, one colour per scenario (leaf); below
the tree topology (x: time in s of each node's end, y: leaves in depth-first order, internal
nodes at the mean of their leaves), its leaves in the same colours. Large trees (BF-SRCH: 7776
leaves) show their ``max_scenarios`` most probable scenarios on the map; the topology shows all
nodes (undrawn leaves grey).

Library use (the ``aime_effectiveness`` task calls it with ``task.render_figure=true``)::

    render_fig9(scenario, {"ss": ss_tree, "aime": aime_tree, "bf_srch": bf_tree}, "fig9_trees.png")
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.collections import LineCollection, PolyCollection  # noqa: E402

from mind.core.geometry import rotate_covs  # noqa: E402
from mind.data.scenario import Scenario  # noqa: E402
from mind.report.labels import tree_label  # noqa: E402
from mind.tree.scenario_tree import ScenarioTree  # noqa: E402
from mind.utils.validate import check_numeric_fields  # noqa: E402
from mind.viz.scene import SceneStyle, plot_scenario  # noqa: E402

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class TreeFigureStyle:
    """Settings of :func:`render_fig9`.

    Attributes:
        panel_in: width and height of one panel (inches).
        dpi: pixels per inch of the PNG.
        ellipse_every_steps: draw ellipses at every this many steps (10 = each second).
        sigma_scale: ellipse half-axes in standard deviations (2 = 2-sigma).
        ellipse_points: vertices per ellipse.
        max_scenarios: most probable scenarios drawn per prediction panel.
        margin_m: view = bounding box of the drawn means plus this margin (m).
        min_view_m: smallest side of the square view (m).
        colormap: matplotlib colormap of the scenario colours.
    """

    panel_in: float = 4.6
    dpi: int = 110
    ellipse_every_steps: int = 10
    sigma_scale: float = 2.0
    ellipse_points: int = 24
    max_scenarios: int = 60
    margin_m: float = 12.0
    min_view_m: float = 50.0
    colormap: str = "turbo"

    def __post_init__(self) -> None:
        check_numeric_fields(self, "TreeFigureStyle")  # types before the range checks below
        for key in ("panel_in", "sigma_scale", "margin_m", "min_view_m"):
            if not getattr(self, key) > 0:
                raise ValueError(f"TreeFigureStyle.{key}={getattr(self, key)} must be > 0")
        for key, low in (("ellipse_every_steps", 1), ("ellipse_points", 4), ("max_scenarios", 1)):
            if int(getattr(self, key)) < low:
                raise ValueError(f"TreeFigureStyle.{key}={getattr(self, key)} must be >= {low}")
        if not 20 <= self.dpi <= 600:
            raise ValueError(f"TreeFigureStyle.dpi={self.dpi} must be in [20, 600]")
        if self.colormap not in matplotlib.colormaps:
            raise ValueError(f"TreeFigureStyle.colormap={self.colormap!r} is not a matplotlib colormap")


def ellipse_polygons(means: np.ndarray, covs: np.ndarray, scale: float = 2.0, points: int = 24) -> np.ndarray:
    """Outlines of the ``scale``-sigma ellipses of 2-D Gaussians.

    Args:
        means: float ``[N, 2]`` (m).
        covs: float ``[N, 2, 2]`` SPD (m^2).
        scale: half-axes in standard deviations.
        points: vertices per outline.
    Returns:
        float64 ``[N, points, 2]``.
    """
    means = np.asarray(means, dtype=np.float64)
    covs = np.asarray(covs, dtype=np.float64)
    sym = 0.5 * (covs + np.swapaxes(covs, -1, -2))
    vals, vecs = np.linalg.eigh(sym)  # [N, 2], [N, 2, 2] (columns are eigenvectors)
    radii = scale * np.sqrt(np.clip(vals, 0.0, None))  # [N, 2]
    u = np.linspace(0.0, 2 * np.pi, points, endpoint=False)
    circle = np.stack([np.cos(u), np.sin(u)], -1)  # [P, 2]
    axes = vecs * radii[:, None, :]  # column j scaled by radius j
    return means[:, None, :] + np.einsum("nij,pj->npi", axes, circle)


def tree_layout(tree: ScenarioTree) -> tuple[np.ndarray, np.ndarray]:
    """Node coordinates of a topology plot.

    Returns:
        ``x`` float64 ``[N]``: the time (s) at each node's end (root 0); ``y`` float64 ``[N]``:
        leaves numbered 0..L-1 in depth-first order (siblings by index), every other node at
        the mean of the leaves below it.
    """
    leaves = tree.leaves()
    n = tree.num_nodes
    x = tree.t_end.astype(np.float64) * tree.dt_s
    y = np.zeros(n)
    if len(leaves) == 0:
        return x, y
    paths = tree.paths(leaves)  # [L, D+1], root first, -1 padded
    order = np.lexsort(paths.T[::-1])  # lexicographic by path = depth-first order
    leaf_y = np.empty(len(leaves))
    leaf_y[order] = np.arange(len(leaves), dtype=np.float64)
    flat = paths.reshape(-1)
    vals = np.repeat(leaf_y, paths.shape[1])
    ok = flat >= 0
    total = np.bincount(flat[ok], weights=vals[ok], minlength=n)
    count = np.bincount(flat[ok], minlength=n)
    y = np.where(count > 0, total / np.maximum(count, 1), 0.0)
    return x, y


def scenario_colours(num: int, colormap: str = "turbo") -> np.ndarray:
    """``[num, 4]`` RGBA colours, spread over the colormap (neighbouring ranks far apart in hue)."""
    if num <= 0:
        return np.zeros((0, 4))
    cmap = matplotlib.colormaps[colormap]
    golden = (np.arange(num) * 0.618033988749895) % 1.0
    return cmap(0.08 + 0.84 * golden)


def drawn_leaves(tree: ScenarioTree, max_scenarios: int) -> np.ndarray:
    """The ``max_scenarios`` most probable leaves (int64, most probable first; ties by index)."""
    leaves = tree.leaves()
    order = np.lexsort((leaves, -tree.prob[leaves]))
    return leaves[order[:max_scenarios]]


def _to_map(points: np.ndarray, origin: np.ndarray) -> np.ndarray:
    c, s = np.cos(origin[2]), np.sin(origin[2])
    rot = np.array([[c, -s], [s, c]])
    return points @ rot.T + origin[:2]


def plot_tree_predictions(
    ax: Axes,
    scenario: Scenario,
    tree: ScenarioTree,
    leaves: np.ndarray,
    colours: np.ndarray,
    style: TreeFigureStyle,
    agents: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Map, histories, and the mean paths + 2-sigma ellipses of ``leaves`` (one colour each).

    Args:
        ax: axes.
        scenario: the sequence (the tree was grown at its current step).
        tree: the tree (root scene frame; drawn in the map frame through ``tree.origin``).
        leaves: int64 ``[L']`` leaves to draw; ``colours`` ``[L', 4]`` their colours.
        style: figure settings.
        agents: bool ``[A]`` columns drawn with a thicker line (the counted agents); ``None``: none.
    Returns:
        The drawn means' bounding box ``(lo [2], hi [2])`` in the map frame.
    """
    cur = scenario.current_step
    past = scenario.replace(tracks=scenario.tracks.slice_time(0, cur + 1))
    plot_scenario(past, ax=ax, style=SceneStyle(margin_m=style.margin_m, min_view_m=style.min_view_m), title="")
    tr = tree.trajectories(leaves)
    real = tree.agent_mask
    means = _to_map(tr.means.astype(np.float64), tree.origin)  # [L', A, T, 2]
    covs = rotate_covs(tr.covs.astype(np.float64), float(tree.origin[2]))  # [L', A, T, 2, 2]
    lw = np.where(np.zeros(tree.num_agents, dtype=bool) if agents is None else np.asarray(agents, dtype=bool), 1.6, 0.8)
    lw[0] = 2.0
    steps = int(tr.valid.shape[1])
    start = _to_map(tree.root_pose[:, :2], tree.origin)  # [A, 2]
    # lines: one per (leaf, real agent), prefixed by the current position
    leaf_i, agent_i = np.nonzero(np.broadcast_to(real[None, :], (len(leaves), tree.num_agents)))
    path = np.concatenate([start[agent_i][:, None, :], means[leaf_i, agent_i]], axis=1)  # [S, 1+T, 2]
    ax.add_collection(
        LineCollection(list(path), colors=colours[leaf_i], linewidths=lw[agent_i], alpha=0.9, zorder=6)
    )
    # ellipses every `ellipse_every_steps` steps (step k+1 is entry k)
    ks = np.arange(style.ellipse_every_steps - 1, steps, style.ellipse_every_steps)
    if len(ks):
        centres = means[leaf_i, agent_i][:, ks]  # [S, E, 2]
        cov_e = covs[leaf_i, agent_i][:, ks]  # [S, E, 2, 2]
        ok = tr.valid[leaf_i][:, ks]  # [S, E]
        polys = ellipse_polygons(centres[ok], cov_e[ok], style.sigma_scale, style.ellipse_points)
        face = np.repeat(colours[leaf_i][:, None], len(ks), axis=1)[ok].copy()
        edge = face.copy()
        face[:, 3] = 0.10
        edge[:, 3] = 0.55
        ax.add_collection(PolyCollection(polys, facecolors=face, edgecolors=edge, linewidths=0.5, zorder=5))
    drawn = path.reshape(-1, 2)
    lo, hi = drawn.min(axis=0), drawn.max(axis=0)
    centre = (lo + hi) / 2.0
    half = max(float((hi - lo).max()) + 2 * style.margin_m, style.min_view_m) / 2.0
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    return lo, hi


def plot_tree_topology(ax: Axes, tree: ScenarioTree, leaves: np.ndarray, colours: np.ndarray) -> None:
    """Edges parent -> child at (time, depth-first position); the paths to the drawn ``leaves`` in
    their ``colours`` on top, other leaves grey."""
    x, y = tree_layout(tree)
    child = np.arange(1, tree.num_nodes)
    par = tree.parent[child]
    # elbow edges: from the parent's end, along the child's row from the branch time to its end
    seg = np.stack(
        [np.stack([x[par], y[par]], -1), np.stack([x[par], y[child]], -1), np.stack([x[child], y[child]], -1)],
        axis=1,
    )  # [N-1, 3, 2] (edge of node c is row c - 1)
    large = tree.num_nodes >= 400
    # a large tree's thousands of edges overlap: a faint background, the drawn paths on top
    ax.add_collection(LineCollection(list(seg), colors="0.55", linewidths=0.15 if large else 0.9,
                                     alpha=0.06 if large else 1.0, zorder=1))
    if large and len(leaves):
        paths = tree.paths(leaves)  # [L', D+1]
        on = paths[:, 1:] >= 1
        rows = np.nonzero(on)
        ax.add_collection(LineCollection(list(seg[paths[:, 1:][on] - 1]), colors=colours[rows[0]], linewidths=0.9,
                                         zorder=2))
    all_leaves = tree.leaves()
    if large:  # node markers only at the drawn leaves
        ax.scatter(x[leaves], y[leaves], s=6, color=colours, zorder=3, linewidths=0)
    else:
        other = np.setdiff1d(all_leaves, leaves)
        if len(other):
            ax.scatter(x[other], y[other], s=14, color="0.7", zorder=2, linewidths=0)
        ax.scatter(x[leaves], y[leaves], s=28, color=colours, zorder=3, linewidths=0)
        inner = np.setdiff1d(np.arange(tree.num_nodes), all_leaves)
        ax.scatter(x[inner], y[inner], s=14, color="k", zorder=3, linewidths=0)
    ax.set_xlim(-0.2, x.max() + 0.3)
    ax.set_ylim(-1, max(len(all_leaves), 1))
    ax.set_xlabel("time [s]")
    ax.set_yticks([])
    ax.tick_params(labelsize=7)


def render_fig9(
    scenario: Scenario,
    trees: Mapping[str, ScenarioTree],
    out_path: str | Path,
    coverage: Mapping[str, float] | None = None,
    agents: np.ndarray | None = None,
    max_scenarios: int | None = None,
    style: TreeFigureStyle | None = None,
) -> Path:
    """Draw Fig. 9 (one column per tree, in the order of ``trees``) into the PNG ``out_path``.

    Args:
        scenario: the sequence the trees were grown from (at its current step).
        trees: method name -> tree; a registered planner variant's name (``ss``, ``aime``,
            ``bf_srch``: :mod:`mind.report.labels`) is shown by its tree label, any other as it is.
        out_path: PNG path (parents created).
        coverage: method -> modality coverage in [0, 1], shown in the titles.
        agents: bool ``[A]`` counted agent columns (thicker lines).
        max_scenarios: overrides ``style.max_scenarios``.
        style: :class:`TreeFigureStyle`.
    Returns:
        ``out_path``.
    """
    if not trees:
        raise ValueError("render_fig9: no trees given")
    style = style or TreeFigureStyle()
    limit = style.max_scenarios if max_scenarios is None else int(max_scenarios)
    out = Path(out_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    n = len(trees)
    fig, axes = plt.subplots(
        2, n, figsize=(style.panel_in * n, style.panel_in * 1.75), dpi=style.dpi,
        gridspec_kw={"height_ratios": [1.0, 0.75]}, squeeze=False,
    )
    try:
        for col, (name, tree) in enumerate(trees.items()):
            leaves = drawn_leaves(tree, limit)
            colours = scenario_colours(len(leaves), style.colormap)
            plot_tree_predictions(axes[0, col], scenario, tree, leaves, colours, style, agents)
            label = tree_label(name, default=name)
            shown = "" if len(leaves) == tree.num_leaves else f" ({len(leaves)} most probable shown)"
            cov = "" if coverage is None or name not in coverage else f"\nmodality coverage {100 * coverage[name]:.1f}%"
            axes[0, col].set_title(f"{label}: {tree.num_leaves} scenarios{shown}{cov}", fontsize=9)
            plot_tree_topology(axes[1, col], tree, leaves, colours)
            axes[1, col].set_title(f"{label}: {tree.num_nodes} nodes, depth {tree.max_depth}", fontsize=9)
        fig.suptitle(f"{scenario.scenario_id} ({scenario.kind.value}): predictions, 2-sigma ellipses, scenario trees",
                     fontsize=10)
        fig.tight_layout()
        fig.savefig(out, dpi=style.dpi)
    finally:
        plt.close(fig)
    logger.info("wrote %s (%.0f kB)", out, out.stat().st_size / 1e3)
    return out
