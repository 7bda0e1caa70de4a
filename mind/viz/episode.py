"""Episode rendering: animated GIF of a closed-loop episode and a speed / acceleration plot.

Frames show the map (drivable areas, lane boundaries, centerlines, crosswalks), the ego route,
agents as oriented boxes (ego highlighted, with its trail), the planned ego trajectory of the
latest planning cycle, and the cycle's optional :class:`~mind.sim.env.PlanOverlay` (polylines,
e.g. the trajectory tree or predictions, and 2-sigma ellipses of positional Gaussians). The view
follows the ego. Frames are drawn once on a fixed figure (artists updated in place), every
``frame_stride``-th step, at a small pixel size, and written with imageio's Pillow GIF writer so
that a 10 s episode stays well below 5 MB.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import imageio.v2 as imageio  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import EllipseCollection, LineCollection, PolyCollection  # noqa: E402

from mind.core.geometry import box_corners  # noqa: E402
from mind.core.interfaces import PlanOverlay  # noqa: E402
from mind.core.state import S  # noqa: E402
from mind.data.scenario import ScenarioMap  # noqa: E402
from mind.metrics.driving import ComfortBounds  # noqa: E402
from mind.sim.runner import Episode  # noqa: E402
from mind.utils.validate import check_numeric_fields  # noqa: E402

logger = logging.getLogger(__name__)

EGO_FACE = "#1f5fd6"
AGENT_FACE = "#e07a7a"
PLAN_COLOUR = "#00b4d8"
OVERLAY_COLOUR = "#7fb8ff"


@dataclass(frozen=True)
class EpisodeStyle:
    """Rendering settings.

    Attributes:
        figsize_in: square figure side (inches); dpi: pixels per inch (GIF size = figsize * dpi).
        view_m: side of the square view centred on the ego (m).
        frame_stride: render every n-th simulated step.
        fps: GIF frames per second.
        trail_steps: ego trail length in steps.
    """

    figsize_in: float = 4.0
    dpi: int = 80
    view_m: float = 70.0
    frame_stride: int = 2
    fps: float = 5.0
    trail_steps: int = 30

    def __post_init__(self) -> None:
        check_numeric_fields(self, "EpisodeStyle")  # types before the range checks below
        for key in ("figsize_in", "view_m", "fps"):
            if not getattr(self, key) > 0:
                raise ValueError(f"EpisodeStyle.{key}={getattr(self, key)} must be > 0")
        if not 20 <= self.dpi <= 300:
            raise ValueError(f"EpisodeStyle.dpi={self.dpi} must be in [20, 300]")
        for key in ("frame_stride", "trail_steps"):
            if not isinstance(getattr(self, key), int) or getattr(self, key) < 1:
                raise ValueError(f"EpisodeStyle.{key}={getattr(self, key)!r} must be an int >= 1")



def draw_map(ax: plt.Axes, scenario_map: ScenarioMap) -> None:
    """Drivable areas, lane boundaries, centerlines and crosswalks."""
    if len(scenario_map.drivable_areas):
        polys = scenario_map.drivable_areas.to_list()
        ax.add_collection(PolyCollection(polys, facecolors="#efefef", edgecolors="#d8d8d8", linewidths=0.4, zorder=0))
    cw = scenario_map.crosswalks
    if len(cw.ids):
        ax.add_collection(PolyCollection(cw.polygons, facecolors="#f3edd6", edgecolors="#c8b97a", linewidths=0.4, zorder=1))
    lanes = scenario_map.lanes
    for bounds in (lanes.left_boundaries, lanes.right_boundaries):
        ax.add_collection(LineCollection(bounds.segments(), colors="#a8a8a8", linewidths=0.5, zorder=2))
    ax.add_collection(LineCollection(lanes.centerlines.segments(), colors="#d0d0d0", linewidths=0.4, linestyles=":", zorder=2))


def _ellipse_params(covs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """2-sigma ellipse full widths, heights (m) and angles (deg) of covariances ``[E, 2, 2]``."""
    vals, vecs = np.linalg.eigh(covs)
    vals = np.maximum(vals, 0.0)
    widths = 2 * 2.0 * np.sqrt(vals[:, 1])
    heights = 2 * 2.0 * np.sqrt(vals[:, 0])
    angles = np.degrees(np.arctan2(vecs[:, 1, 1], vecs[:, 0, 1]))
    return widths, heights, angles


def _plan_at(episode: Episode, step: int):
    """Latest plan record at or before ``step`` (None if none)."""
    steps = np.array([p.step for p in episode.plans], dtype=np.int64)
    k = np.searchsorted(steps, step, side="right") - 1
    return episode.plans[k] if k >= 0 else None


def render_episode_gif(
    episode: Episode,
    scenario_map: ScenarioMap,
    out: Path | str,
    style: EpisodeStyle | None = None,
) -> Path:
    """Write an animated GIF of ``episode`` to ``out`` (parents created); returns the path."""
    style = style or EpisodeStyle()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(style.figsize_in, style.figsize_in), dpi=style.dpi)
    fig.subplots_adjust(left=0, right=1, bottom=0, top=1)
    ax.set_axis_off()
    ax.set_aspect("equal")
    draw_map(ax, scenario_map)
    ax.plot(*episode.route.points.T, color="#6fbf73", linewidth=1.0, alpha=0.6, zorder=3)
    agents = PolyCollection([], facecolors=AGENT_FACE, edgecolors="#8a2b2b", linewidths=0.4, zorder=5)
    ego_box = PolyCollection([], facecolors=EGO_FACE, edgecolors="black", linewidths=0.6, zorder=7)
    overlay_lines = LineCollection([], colors=OVERLAY_COLOUR, linewidths=0.8, zorder=4)
    ellipses = None
    ax.add_collection(agents)
    ax.add_collection(ego_box)
    ax.add_collection(overlay_lines)
    (trail,) = ax.plot([], [], color=EGO_FACE, linewidth=1.2, alpha=0.7, zorder=6)
    (plan_line,) = ax.plot([], [], color=PLAN_COLOUR, linewidth=1.6, zorder=6)
    label = ax.text(0.02, 0.97, "", transform=ax.transAxes, fontsize=7, va="top", zorder=9,
                    bbox={"facecolor": "white", "alpha": 0.7, "edgecolor": "none"})
    e = episode.ego_index
    others = np.arange(len(episode.track_ids)) != e
    ego_u = np.stack([np.cos(episode.ego_states[:, S.YAW]), np.sin(episode.ego_states[:, S.YAW])], -1)
    ego_centre = episode.ego_states[:, :2] + episode.ego_box_offset_m * ego_u
    frames = []
    half = style.view_m / 2.0
    try:
        for k in range(0, len(episode.steps), style.frame_stride):
            vis = others & episode.agent_valid[:, k]
            agents.set_verts(box_corners(episode.agent_positions[vis, k], episode.agent_headings[vis, k], episode.box_sizes[vis]))
            ego_box.set_verts(box_corners(ego_centre[k : k + 1], episode.ego_states[k : k + 1, S.YAW], episode.box_sizes[e : e + 1]))
            lo = max(0, k - style.trail_steps)
            trail.set_data(episode.ego_states[lo : k + 1, S.X], episode.ego_states[lo : k + 1, S.Y])
            rec = _plan_at(episode, int(episode.steps[k]))
            traj = rec.trajectory if rec is not None and rec.trajectory is not None else np.zeros((0, 6))
            plan_line.set_data(traj[:, S.X], traj[:, S.Y])
            ov: PlanOverlay | None = rec.overlay if rec is not None else None
            overlay_lines.set_segments(list(ov.polylines) if ov is not None else [])
            if ellipses is not None:
                ellipses.remove()
                ellipses = None
            if ov is not None and len(ov.ellipse_centres):
                w, h, ang = _ellipse_params(np.asarray(ov.ellipse_covs))
                ellipses = EllipseCollection(
                    w, h, ang, units="xy", offsets=np.asarray(ov.ellipse_centres), offset_transform=ax.transData,
                    facecolors="none", edgecolors=OVERLAY_COLOUR, linewidths=0.6, zorder=4,
                )
                ax.add_collection(ellipses)
            cx, cy = ego_centre[k]
            ax.set_xlim(cx - half, cx + half)
            ax.set_ylim(cy - half, cy + half)
            braking = rec is not None and rec.emergency_brake
            label.set_text(
                f"t={episode.time_s[k]:.1f} s  v={episode.ego_states[k, S.V]:.1f} m/s  a={episode.ego_states[k, S.ACC]:+.1f}"
                + ("  EMERGENCY BRAKE" if braking else "")
            )
            label.set_color("#c62828" if braking else "black")
            fig.canvas.draw()
            frames.append(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy())
    finally:
        plt.close(fig)
    imageio.mimsave(out, frames, format="GIF", duration=1000.0 / style.fps, loop=0)
    logger.info("wrote %s (%d frames, %.0f kB)", out, len(frames), out.stat().st_size / 1e3)
    return out


def plot_speed_accel(
    episode: Episode, out: Path | str, comfort: ComfortBounds | None = None, dpi: int = 100
) -> Path:
    """Write a PNG with the ego speed (and target speed), acceleration (with nuPlan comfort bounds)
    and jerk over the episode."""
    comfort = comfort or ComfortBounds()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    t = episode.time_s
    x = episode.ego_states
    fig, axes = plt.subplots(3, 1, figsize=(6, 5), dpi=dpi, sharex=True)
    try:
        axes[0].plot(t, x[:, S.V], color=EGO_FACE)
        axes[0].axhline(episode.target_speed_mps, color="grey", linestyle="--", linewidth=0.8, label="target")
        axes[0].set_ylabel("speed [m/s]")
        axes[0].legend(fontsize=7, loc="lower right")
        axes[1].plot(t, x[:, S.ACC], color="#d62728")
        for b in (comfort.min_lon_accel_mps2, comfort.max_lon_accel_mps2):
            axes[1].axhline(b, color="grey", linestyle=":", linewidth=0.8)
        axes[1].set_ylabel("accel [m/s²]")
        jerk = np.diff(x[:, S.ACC]) / episode.dt_s
        axes[2].step(t[1:], jerk, where="post", color="#2ca02c")
        for b in (-comfort.max_abs_lon_jerk_mps3, comfort.max_abs_lon_jerk_mps3):
            axes[2].axhline(b, color="grey", linestyle=":", linewidth=0.8)
        axes[2].set_ylabel("jerk [m/s³]")
        axes[2].set_xlabel("time [s]")
        axes[0].set_title(f"{episode.scenario_id}", fontsize=8)
        braked = [p for p in episode.plans if p.emergency_brake]
        period = (episode.plans[1].step - episode.plans[0].step) * episode.dt_s if len(episode.plans) > 1 else episode.dt_s
        for i, rec in enumerate(braked):  # cycles in which the emergency guard braked
            t0 = (rec.step - episode.steps[0]) * episode.dt_s + t[0]
            for a in axes:
                a.axvspan(t0, t0 + period, color="#c62828", alpha=0.15, linewidth=0,
                          label="emergency brake" if (a is axes[0] and i == 0) else None)
        if braked:
            axes[0].legend(fontsize=7, loc="lower right")
        for a in axes:
            a.grid(alpha=0.3)
            a.tick_params(labelsize=7)
        fig.tight_layout()
        fig.savefig(out, dpi=dpi)
    finally:
        plt.close(fig)
    logger.info("wrote %s", out)
    return out
