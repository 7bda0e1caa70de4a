"""Scenario pictures: map, track histories and futures, oriented boxes at the current step.

Library use::

    fig, ax = plt.subplots()
    plot_scenario(scenario, ax=ax)

Command line (Hydra, ``conf/viz.yaml``)::

    python -m mind.viz.scene path=../shared/av2_samples/<id> out=scene.png
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import hydra
import matplotlib
from hydra.utils import instantiate
from omegaconf import DictConfig

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.collections import LineCollection, PolyCollection  # noqa: E402

from mind.data.scenario import Scenario  # noqa: E402
from mind.types import ObjectType, box_sizes  # noqa: E402
from mind.utils.validate import check_numeric_fields  # noqa: E402

logger = logging.getLogger(__name__)

# colour per ObjectType value
_TYPE_COLOURS: dict[int, str] = {
    ObjectType.VEHICLE: "#1f77b4",
    ObjectType.PEDESTRIAN: "#2ca02c",
    ObjectType.MOTORCYCLIST: "#9467bd",
    ObjectType.CYCLIST: "#17becf",
    ObjectType.BUS: "#8c564b",
    ObjectType.STATIC: "#7f7f7f",
    ObjectType.BACKGROUND: "#bcbd22",
    ObjectType.CONSTRUCTION: "#ff7f0e",
    ObjectType.RIDERLESS_BICYCLE: "#17becf",
    ObjectType.UNKNOWN: "#7f7f7f",
}
EGO_COLOUR = "#d62728"
FOCAL_COLOUR = "#ff7f0e"


@dataclass(frozen=True)
class SceneStyle:
    """Picture settings.

    Attributes:
        figsize_in: figure width and height (inches).
        dpi: pixels per inch of the saved PNG.
        margin_m: view = bounding box of the ego path plus this margin (metres).
        min_view_m: smallest side of the square view (metres).
        track_linewidth: history line width (points).
        show_lane_ids: draw lane ids at centerline midpoints (for debugging maps).
    """

    figsize_in: float = 7.0
    dpi: int = 110
    margin_m: float = 25.0
    min_view_m: float = 60.0
    track_linewidth: float = 1.2
    show_lane_ids: bool = False

    def __post_init__(self) -> None:
        check_numeric_fields(self, "SceneStyle")  # types before the range checks below
        for key in ("figsize_in", "margin_m", "min_view_m", "track_linewidth"):
            if not getattr(self, key) > 0:
                raise ValueError(f"SceneStyle.{key}={getattr(self, key)} must be > 0")
        if not 20 <= self.dpi <= 600:
            raise ValueError(f"SceneStyle.dpi={self.dpi} must be in [20, 600]")



def _track_segments(positions: np.ndarray, valid: np.ndarray, start: int, stop: int):
    """Segments of ``[A, T, 2]`` tracks between consecutive valid steps in ``[start, stop)``.

    Returns ``(segments [S, 2, 2], agent [S])``.
    """
    p = positions[:, start:stop]
    v = valid[:, start:stop]
    ok = v[:, :-1] & v[:, 1:]
    agent, step = np.nonzero(ok)
    return np.stack([p[agent, step], p[agent, step + 1]], axis=1), agent


def box_corners(centres: np.ndarray, headings: np.ndarray, sizes: np.ndarray) -> np.ndarray:
    """Oriented-box corners.

    Args:
        centres: ``[N, 2]`` metres; headings: ``[N]`` radians; sizes: ``[N, 2]`` (length, width) metres.
    Returns:
        ``[N, 4, 2]`` corners counter-clockwise from front-left.
    """
    half = sizes / 2.0
    local = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], dtype=np.float64)[None] * half[:, None, :]
    c, s = np.cos(headings)[:, None], np.sin(headings)[:, None]
    x = local[..., 0] * c - local[..., 1] * s
    y = local[..., 0] * s + local[..., 1] * c
    return np.stack([x, y], axis=-1) + centres[:, None, :]


def plot_scenario(
    scenario: Scenario,
    ax: Axes | None = None,
    step: int | None = None,
    style: SceneStyle | None = None,
    title: str | None = None,
) -> Axes:
    """Draw one scenario on ``ax`` (a new figure if ``None``).

    Map: drivable areas (light fill), lane boundaries (thin grey), centerlines (dotted; intersection
    lanes darker), crosswalks (hatched). Tracks: history up to ``step`` solid, future faded and
    dashed, per object type colour; oriented boxes at ``step`` (default: current step); ego red,
    focal orange.

    Args:
        scenario: the scenario.
        ax: matplotlib axes to draw on.
        step: time index drawn as "now" (default ``scenario.current_step``).
        style: :class:`SceneStyle`.
        title: axes title (default: id, city, kind).
    Returns:
        The axes.
    """
    style = style or SceneStyle()
    if ax is None:
        _, ax = plt.subplots(figsize=(style.figsize_in, style.figsize_in), dpi=style.dpi)
    now = scenario.current_step if step is None else int(step)
    t, m = scenario.tracks, scenario.map
    lanes = m.lanes

    if len(m.drivable_areas):
        polys = [m.drivable_areas[i] for i in range(len(m.drivable_areas))]
        ax.add_collection(
            PolyCollection(polys, facecolors="#eeeeee", edgecolors="#d0d0d0", linewidths=0.5, zorder=0)
        )
    if len(m.crosswalks.ids):
        ax.add_collection(
            PolyCollection(
                m.crosswalks.polygons,
                facecolors="#f5f0dc",
                edgecolors="#c8b97a",
                hatch="///",
                linewidths=0.4,
                zorder=1,
            )
        )
    for bounds in (lanes.left_boundaries, lanes.right_boundaries):
        ax.add_collection(LineCollection(bounds.segments(), colors="#a0a0a0", linewidths=0.6, zorder=2))
    if lanes.num_lanes:
        seg = lanes.centerlines.segments()
        seg_lane = np.repeat(np.arange(lanes.num_lanes), np.maximum(lanes.centerlines.lengths - 1, 0))
        colours = np.where(lanes.is_intersection[seg_lane], "#b0a0c8", "#c8c8c8")
        ax.add_collection(
            LineCollection(seg, colors=list(colours), linewidths=0.6, linestyles=(0, (2, 2)), zorder=2)
        )
        if style.show_lane_ids:
            mid = lanes.centerlines.points[lanes.centerlines.offsets[:-1] + lanes.centerlines.lengths // 2]
            for (x, y), lid in zip(mid, lanes.lane_ids):
                ax.text(x, y, str(lid), fontsize=4, color="#606060", zorder=3)

    colours = np.array([_TYPE_COLOURS[int(o)] for o in range(len(ObjectType))], dtype=object)
    agent_colour = colours[t.object_types].copy()
    agent_colour[scenario.focal_index] = FOCAL_COLOUR
    agent_colour[scenario.ego_index] = EGO_COLOUR
    widths = np.full(t.num_agents, style.track_linewidth)
    widths[[scenario.focal_index, scenario.ego_index]] = 2.0 * style.track_linewidth

    hist, h_agent = _track_segments(t.positions, t.valid, 0, now + 1)
    fut, f_agent = _track_segments(t.positions, t.valid, now, t.num_steps)
    ax.add_collection(
        LineCollection(hist, colors=list(agent_colour[h_agent]), linewidths=widths[h_agent], zorder=4)
    )
    ax.add_collection(
        LineCollection(
            fut,
            colors=list(agent_colour[f_agent]),
            linewidths=widths[f_agent],
            linestyles="--",
            alpha=0.45,
            zorder=4,
        )
    )

    present = np.flatnonzero(t.valid[:, now])
    if len(present):
        corners = box_corners(
            t.positions[present, now], t.headings[present, now], box_sizes(t.object_types[present])
        )
        ax.add_collection(
            PolyCollection(
                corners,
                facecolors=list(agent_colour[present]),
                edgecolors="black",
                linewidths=0.4,
                alpha=0.85,
                zorder=5,
            )
        )

    ego = scenario.ego_index
    path = t.positions[ego][t.valid[ego]]
    lo, hi = path.min(axis=0) - style.margin_m, path.max(axis=0) + style.margin_m
    centre, half = (lo + hi) / 2.0, max(float((hi - lo).max()), style.min_view_m) / 2.0
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.tick_params(labelsize=7)
    ax.set_title(
        title or f"{scenario.scenario_id}  ({scenario.city}, {scenario.kind.value}, t={now * 0.1:.1f} s)",
        fontsize=8,
    )
    return ax


def save_scenario_png(scenario: Scenario, out: Path | str, style: SceneStyle | None = None, **kwargs) -> Path:
    """Render ``scenario`` with :func:`plot_scenario` into the PNG ``out`` (parents created)."""
    style = style or SceneStyle()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(style.figsize_in, style.figsize_in), dpi=style.dpi)
    try:
        plot_scenario(scenario, ax=ax, style=style, **kwargs)
        fig.tight_layout()
        fig.savefig(out, dpi=style.dpi)
    finally:
        plt.close(fig)
    logger.info("wrote %s (%.0f kB)", out, out.stat().st_size / 1e3)
    return out


@hydra.main(version_base="1.3", config_path="../../conf", config_name="viz")
def main(cfg: DictConfig) -> None:
    """CLI: ``path=<scenario folder> out=<file.png>`` (see ``conf/viz.yaml``)."""
    from mind.data.av2 import load_scenario

    style = instantiate(cfg.style)
    scenario = load_scenario(Path(cfg.path), kind=cfg.kind)
    save_scenario_png(scenario, cfg.out, style=style, step=cfg.step)


if __name__ == "__main__":
    main()
