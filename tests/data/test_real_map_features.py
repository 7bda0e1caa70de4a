"""A real-data check: the network inputs of a generated real-map scene and of the real AV2 scene on
the same map follow the same conventions and ranges (frames, units, heading wrap, velocity source,
category and object-type codes, lane attributes).

The real scenes are read only to compare conventions (they are the test set; nothing is fitted to
them). The generated scene goes through the AV2 files (export, then :func:`mind.data.av2.load_scenario`),
as training reads it. Tolerances, stated once:

* frames: poses and origins agree to ``FRAME_ATOL`` (float32 features);
* velocity source: a track's velocity is the rate of its position, in m/s, along its heading:
  median ``|finite-difference speed - track speed|`` below ``SPEED_AGREE_MPS`` (AV2's tracker:
  0.3-0.4 m/s on the samples; the generator: exact) and median cosine between velocity and
  heading above ``HEADING_AGREE_COS`` for vehicles faster than ``MOVING_MPS``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from mind.data.av2 import load_scenario
from mind.data.features import FeatureConfig, build_scene_inputs
from mind.data.features.map_tokens import build_map_tokens
from mind.data.synthetic import export_av2
from mind.data.synthetic.real_map_output import generate_real_map_scenario
from mind.types import DT_S, NUM_OBSERVED_STEPS, ObjectType, ScenarioKind, TrackCategory

SAMPLE_IDS = (
    "08a8b0c9-f93f-4ade-bcaa-e5348aeca381",
    "24520ce8-038f-4e5e-a455-8c06877504ab",
    "624a047f-598b-4d2f-ba4b-27e6699896dc",
    "f4eaa49a-74a1-4829-81b2-052a650878c3",
)
FRAME_ATOL = 1e-4  # m, rad
SPEED_AGREE_MPS = 0.5
HEADING_AGREE_COS = 0.99
MOVING_MPS = 2.0
SAME_MAP_RADIUS_M = 200.0  # both egos stand on the same local map (its extent is ~100-200 m)
LANE_WIDTH_RANGE_M = (1.0, 10.0)  # metres: bike lanes ~1.4 m, wide urban lanes ~7.5 m on the samples


@pytest.fixture(scope="module", params=SAMPLE_IDS)
def pair(request, av2_samples_dir: Path, tmp_path_factory):
    folder = av2_samples_dir / request.param
    real = load_scenario(folder)
    out = tmp_path_factory.mktemp("real_map_features")
    gen = load_scenario(export_av2(generate_real_map_scenario(folder, 0), out))
    cfg = FeatureConfig()
    return cfg, {"real": (real, build_scene_inputs([real], cfg)), "generated": (gen, build_scene_inputs([gen], cfg))}


def _tracks_velocity_source(sc) -> tuple[float, float]:
    t = sc.tracks
    speed = np.linalg.norm(t.velocities, axis=-1)
    fd = np.linalg.norm(np.diff(t.positions, axis=1), axis=-1) / DT_S
    both = t.valid[:, 1:] & t.valid[:, :-1]
    moving = both & (speed[:, 1:] > MOVING_MPS) & (t.object_types == ObjectType.VEHICLE)[:, None]
    err = np.abs(fd - 0.5 * (speed[:, 1:] + speed[:, :-1]))[moving]
    vel_heading = np.arctan2(t.velocities[..., 1], t.velocities[..., 0])
    cos = np.cos(vel_heading - t.headings)[:, 1:][moving]
    return float(np.median(err)), float(np.median(cos))


@pytest.mark.parametrize("which", ["real", "generated"])
def test_frames_units_wrap_and_codes(pair, which):
    cfg, scenes = pair
    sc, x = scenes[which]
    t = sc.tracks
    cur = sc.current_step
    assert cur == NUM_OBSERVED_STEPS - 1 and np.allclose(np.diff(sc.timestamps_ns) * 1e-9, DT_S)
    assert x.agent_hist.shape[2] == cfg.history_steps
    # frame: the scene frame is the ego's pose now (ego at the origin heading +x)
    tok = x.agent_track_index[0]
    ego_tok = int(torch.nonzero(tok == sc.ego_index)[0, 0])
    assert torch.allclose(x.agent_pose[0, ego_tok], torch.zeros(3), atol=FRAME_ATOL)
    ego_now = np.array([*t.positions[sc.ego_index, cur], t.headings[sc.ego_index, cur]])
    np.testing.assert_allclose(x.origin[0].numpy(), ego_now, atol=FRAME_ATOL)
    # agent histories in each agent's own frame: at the current step (0, 0, cos 1, sin 0, ., ., valid)
    real_agents = x.agent_mask[0]
    now = x.agent_hist[0, real_agents, -1]
    assert torch.allclose(now[:, [0, 1, 3]], torch.zeros(len(now), 3), atol=FRAME_ATOL)
    assert torch.allclose(now[:, [2, 6]], torch.ones(len(now), 2), atol=FRAME_ATOL)
    hist = x.agent_hist[0, real_agents]
    seen = hist[..., 6] > 0.5
    assert set(hist[..., 6].unique().tolist()) <= {0.0, 1.0}
    assert torch.allclose(hist[..., 2].square() + hist[..., 3].square(), seen.float(), atol=1e-4)
    assert (hist[~seen] == 0).all()
    # heading wrap in [-pi, pi)
    for yaw in (x.agent_pose[0, real_agents, 2], x.lane_pose[0, x.lane_mask[0], 2]):
        assert (yaw >= -np.pi).all() and (yaw < np.pi).all()
    assert (t.headings[t.valid] >= -np.pi).all() and (t.headings[t.valid] < np.pi).all()
    # velocity source: the track's velocity (not finite differences) rotated into the agent frame
    idx = tok[real_agents].numpy()
    yaw_now = t.headings[idx, cur]
    v = t.velocities[idx, cur]
    local = np.stack([np.cos(yaw_now) * v[:, 0] + np.sin(yaw_now) * v[:, 1],
                      -np.sin(yaw_now) * v[:, 0] + np.cos(yaw_now) * v[:, 1]], -1)
    np.testing.assert_allclose(now[:, 4:6].numpy(), local, atol=1e-3)
    err, cos = _tracks_velocity_source(sc)
    assert err < SPEED_AGREE_MPS and cos > HEADING_AGREE_COS
    # units: metres and m/s within the feature radii
    assert x.agent_pose[0, real_agents, :2].norm(dim=-1).max() <= cfg.agent_radius_m + FRAME_ATOL
    assert hist[..., 4:6].norm(dim=-1).max() < 40.0
    # codes: object types and categories are AV2's; the ego is an unscored vehicle; one focal track
    assert set(x.agent_type[0, real_agents].tolist()) <= {int(o) for o in ObjectType}
    assert t.object_types[sc.ego_index] == ObjectType.VEHICLE
    assert t.categories[sc.ego_index] == TrackCategory.UNSCORED_TRACK
    assert int(np.sum(t.categories == TrackCategory.FOCAL_TRACK)) == 1
    scored_cats = t.categories[idx[x.scored_mask[0, real_agents].numpy()]]
    assert set(scored_cats.tolist()) <= {int(TrackCategory.SCORED_TRACK), int(TrackCategory.FOCAL_TRACK)}
    assert 0 <= int(x.kind[0]) < len(ScenarioKind)
    # lane attributes: flags in {0, 1}, widths in metres, crosswalk tokens flagged
    attr = x.lane_attr[0, x.lane_mask[0]]
    flags = attr[:, [0, 1, 2, 4, 5, 6, 7]]
    assert set(flags.unique().tolist()) <= {0.0, 1.0}
    lo, hi = LANE_WIDTH_RANGE_M
    lanes = attr[:, 7] == 0
    assert (attr[lanes, 3] >= lo).all() and (attr[lanes, 3] <= hi).all()
    assert torch.allclose(attr[lanes][:, [4, 5, 6]].sum(-1), torch.ones(int(lanes.sum())))


def test_same_map_same_frame_and_same_lane_tokens(pair):
    cfg, scenes = pair
    (real, xr), (gen, xg) = scenes["real"], scenes["generated"]
    # the generated scene lives in the real map's frame (city coordinates), not a local one
    assert np.linalg.norm(xr.origin[0, :2].numpy() - xg.origin[0, :2].numpy()) < SAME_MAP_RADIUS_M
    # through the AV2 files, the map's tokens (geometry and attributes) are the real map's
    tr, tg = build_map_tokens(real.map, cfg), build_map_tokens(gen.map, cfg)
    np.testing.assert_allclose(tg.attr, tr.attr, atol=1e-6)
    np.testing.assert_allclose(tg.samples, tr.samples, atol=1e-6)
    # both scenes carry the same feature channels with the same dtypes
    # (field, first dimension past the batch and token counts)
    for name, dim in (("agent_hist", 2), ("agent_type", 2), ("lane_points", 2), ("lane_attr", 2), ("rpe", 3),
                      ("route_points", 1), ("fut_pos", 2)):
        a, b = getattr(xr, name), getattr(xg, name)
        assert a.dtype == b.dtype and a.shape[dim:] == b.shape[dim:], name
