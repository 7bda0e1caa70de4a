"""Node storage of the scenario-tree builder: nodes accumulated depth by depth (parents first) and
the final :class:`~mind.tree.scenario_tree.ScenarioTree` of the nodes on a path to an end node."""

from __future__ import annotations

import numpy as np

from mind.tree.config import TreeConfig
from mind.tree.scenario_tree import ScenarioTree, renormalize_probabilities


class NodeStore:
    """Accumulates nodes depth by depth; global indices follow insertion order (parents first)."""

    def __init__(self) -> None:
        self._parts: list[dict[str, np.ndarray]] = []
        self._count = 0

    def add(
        self,
        parent: np.ndarray,
        depth: int,
        t_start: np.ndarray,
        t_end: np.ndarray,
        weight: np.ndarray,
        mode: np.ndarray,
        means: np.ndarray,
        covs: np.ndarray,
    ) -> np.ndarray:
        n = int(len(parent))
        self._parts.append(
            dict(
                parent=np.asarray(parent, dtype=np.int64),
                depth=np.full(n, depth, dtype=np.int64),
                t_start=np.asarray(t_start, dtype=np.int64),
                t_end=np.asarray(t_end, dtype=np.int64),
                weight=np.asarray(weight, dtype=np.float64),
                mode=np.asarray(mode, dtype=np.int64),
                means=np.asarray(means, dtype=np.float32),
                covs=np.asarray(covs, dtype=np.float32),
            )
        )
        index = np.arange(self._count, self._count + n, dtype=np.int64)
        self._count += n
        return index

    def finish(self, horizon: int) -> dict[str, np.ndarray]:
        parts = [p for p in self._parts if len(p["parent"])]
        span = max(p["means"].shape[2] for p in parts)
        span = max(span, 1)
        out = {k: np.concatenate([p[k] for p in parts]) for k in ("parent", "depth", "t_start", "t_end", "weight", "mode")}
        out["means"] = np.concatenate([pad_time(p["means"], span) for p in parts])
        out["covs"] = np.concatenate([pad_time(p["covs"], span) for p in parts])
        return out


def pad_time(x: np.ndarray, span: int) -> np.ndarray:
    pad = span - x.shape[2]
    if pad == 0:
        return x
    widths = [(0, 0)] * x.ndim
    widths[2] = (0, pad)
    return np.pad(x, widths)


def assemble_tree(
    arrays: dict[str, np.ndarray],
    is_end: np.ndarray,
    root_pose: np.ndarray,
    agent_mask: np.ndarray,
    track_index: np.ndarray,
    origin: np.ndarray,
    cfg: TreeConfig,
) -> ScenarioTree:
    """Keep the nodes on a path to an end node, re-index, renormalise probabilities."""
    parent, depth = arrays["parent"], arrays["depth"]
    alive = is_end.copy()
    alive[0] = True
    for d in range(int(depth.max()), 0, -1):  # propagate "has an end node below" upwards, per depth
        at = np.flatnonzero((depth == d) & alive)
        alive[parent[at]] = True
    idx = np.flatnonzero(alive)
    new_index = np.cumsum(alive) - 1
    new_parent = np.where(parent[idx] >= 0, new_index[np.maximum(parent[idx], 0)], -1)
    prob = renormalize_probabilities(new_parent, arrays["weight"][idx], depth[idx])
    t_start, t_end = arrays["t_start"][idx], arrays["t_end"][idx]
    span = max(int((t_end - t_start).max()), 1)
    tree = ScenarioTree(
        parent=new_parent.astype(np.int64),
        depth=depth[idx],
        t_start=t_start,
        t_end=t_end,
        prob=prob,
        means=np.ascontiguousarray(arrays["means"][idx, :, :span]),
        covs=np.ascontiguousarray(arrays["covs"][idx, :, :span]),
        mode=arrays["mode"][idx],
        root_pose=root_pose,
        agent_mask=agent_mask,
        agent_track_index=track_index,
        origin=origin,
        dt_s=cfg.dt_s,
    )
    return tree
