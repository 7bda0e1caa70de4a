"""Collation of scene batches: concatenation along ``B`` with padding, and trimming of padding.

Padding (collation and the builders agree): zeros, masks False, ``agent_track_index = -1``,
``agent_type = ObjectType.UNKNOWN`` (:data:`~mind.data.features.config.PAD_AGENT_TYPE`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Final

import torch

from mind.data.batch import RPE_DIM, SceneInputs
from mind.data.features.config import PAD_AGENT_TYPE

_AGENT_FIELDS: Final[dict[str, float | int | bool]] = {
    "agent_hist": 0.0,
    "agent_type": PAD_AGENT_TYPE,
    "agent_pose": 0.0,
    "agent_mask": False,
    "agent_track_index": -1,
    "fut_pos": 0.0,
    "fut_valid": False,
    "scored_mask": False,
}
_LANE_FIELDS: Final[dict[str, float | bool]] = {
    "lane_points": 0.0,
    "lane_attr": 0.0,
    "lane_pose": 0.0,
    "lane_mask": False,
}


def _pad_dim1(x: torch.Tensor, length: int, fill) -> torch.Tensor:
    if x.shape[1] == length:
        return x
    out = torch.full((x.shape[0], length, *x.shape[2:]), fill, dtype=x.dtype)
    out[:, : x.shape[1]] = x
    return out


def collate_scene_inputs(items: Sequence[SceneInputs]) -> SceneInputs:
    """Concatenate scene batches along ``B``, padding agents and map tokens to the largest.

    The RPE is padded block-wise (agent-agent, agent-lane, lane-agent, lane-lane), so a real
    entry keeps its value and every pair with a padding token is zero. The batch is checked with
    :meth:`SceneInputs.validate` (shapes and dtypes only).
    """
    if not items:
        raise ValueError("collate_scene_inputs: empty list")
    a = max(x.num_agents for x in items)
    lanes = max(x.num_lanes for x in items)
    out: dict[str, torch.Tensor] = {}
    for name, fill in {**_AGENT_FIELDS, **_LANE_FIELDS}.items():
        length = a if name in _AGENT_FIELDS else lanes
        out[name] = torch.cat([_pad_dim1(getattr(x, name), length, fill) for x in items], dim=0)
    rpes = []
    for x in items:  # loop over the collated batches only
        rpe = torch.zeros((x.batch_size, a + lanes, a + lanes, RPE_DIM), dtype=x.rpe.dtype)
        ai, li = x.num_agents, x.num_lanes
        rpe[:, :ai, :ai] = x.rpe[:, :ai, :ai]
        rpe[:, :ai, a : a + li] = x.rpe[:, :ai, ai:]
        rpe[:, a : a + li, :ai] = x.rpe[:, ai:, :ai]
        rpe[:, a : a + li, a : a + li] = x.rpe[:, ai:, ai:]
        rpes.append(rpe)
    out["rpe"] = torch.cat(rpes, dim=0)
    for name in ("route_points", "route_mask", "origin", "kind"):
        out[name] = torch.cat([getattr(x, name) for x in items], dim=0)
    return SceneInputs(**out).validate()


def trim_scene_inputs(inputs: SceneInputs) -> SceneInputs:
    """Drop trailing padding slots (agents and map tokens masked out in every scene)."""
    a = int(inputs.agent_mask.any(0).nonzero().max()) + 1 if inputs.agent_mask.any() else 0
    lanes = int(inputs.lane_mask.any(0).nonzero().max()) + 1 if inputs.lane_mask.any() else 0
    changes = {name: getattr(inputs, name)[:, :a] for name in _AGENT_FIELDS}
    changes.update({name: getattr(inputs, name)[:, :lanes] for name in _LANE_FIELDS})
    na = inputs.num_agents
    keep = torch.cat([torch.arange(a), na + torch.arange(lanes)])
    changes["rpe"] = inputs.rpe[:, keep][:, :, keep]
    return inputs.replace(**changes)
