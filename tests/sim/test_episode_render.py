"""Episode rendering: GIF (< 5 MB, all frames) and speed/acceleration PNG."""

from __future__ import annotations

import imageio.v2 as imageio
import numpy as np

from mind.core.interfaces import PlanOutput, PlanOverlay
from mind.metrics.driving import episode_metrics
from mind.sim import AgentsConfig, SimConfig, run_episode
from mind.viz.episode import EpisodeStyle, plot_speed_accel, render_episode_gif


class OverlayPlanner:
    """Constant control with a planned trajectory, a two-branch tree and two ellipses."""

    def plan(self, obs):
        x = obs.ego_state
        traj = np.repeat(x[None], 20, 0)
        traj[:, 0] += np.arange(20) * 0.6
        branches = (traj[:, :2] + [0.0, 1.0], traj[:, :2] - [0.0, 1.0])
        overlay = PlanOverlay(
            polylines=branches,
            polyline_weights=np.array([0.6, 0.4]),
            ellipse_centres=traj[[5, 15], :2],
            ellipse_covs=np.array([np.diag([1.0, 0.3]), [[2.0, 0.5], [0.5, 1.0]]]),
        )
        return PlanOutput(control=np.array([0.3, 0.0]), trajectory=traj, overlay=overlay)


def test_gif_and_png(handmade, tmp_path) -> None:
    cfg = SimConfig(episode_length_s=7.0)  # 3 s after the handover
    ep = run_episode(handmade, OverlayPlanner(), cfg, AgentsConfig())
    gif = render_episode_gif(ep, handmade.map, tmp_path / "ep.gif", EpisodeStyle(frame_stride=2))
    png = plot_speed_accel(ep, tmp_path / "ep.png")
    assert gif.stat().st_size < 5_000_000
    frames = imageio.mimread(gif)
    assert len(frames) == 16  # 31 recorded steps, every 2nd
    assert frames[0].shape[:2] == (320, 320)
    assert not np.array_equal(frames[0], frames[-1])  # the scene moves
    img = imageio.imread(png)
    assert img.ndim == 3 and img.shape[0] > 100
    m = episode_metrics(ep)
    assert np.isfinite(m.avg_speed_mps) and m.num_steps == 31
