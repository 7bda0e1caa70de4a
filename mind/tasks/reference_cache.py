"""The BF-SRCH reference of a Table II sequence, built once and cached across the jobs of a sweep.

BF-SRCH is expensive (``6^5 = 7776`` leaves). Its modality set is computed once per sequence
(:func:`reference_for`) and stored in ``task.reference_cache_dir`` (one ``.npz`` per sequence,
written atomically; :class:`ReferenceCache`) under a key made of the scenario id, a hash of the
predictor's weights and configuration (:func:`predictor_fingerprint`) and a hash of the reference
tree config, the feature config and the agent rule (:func:`reference_settings_hash`), so the SS,
AIME and BF-SRCH jobs of a sweep share it and a changed network or setting never reads a stale
entry. The entry also keeps the counted agent columns (:class:`~mind.tree.coverage.ModalityAgentRule`,
computed once per sequence, so every method is scored on the same columns) and the reference
build's leaves, wall time and network calls.
"""

from __future__ import annotations

import hashlib
import io
import logging
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from mind.data.cache import atomic_write_bytes, config_hash
from mind.data.features import FeatureConfig
from mind.data.scenario import Scenario
from mind.tree.builder import Predictor, build_tree
from mind.tree.config import TreeConfig
from mind.tree.coverage import ModalityAgentRule, root_prediction
from mind.tree.metrics import distinct_modalities
from mind.tree.observation import RootObservation

log = logging.getLogger(__name__)

#: bump when the content or meaning of a reference cache entry changes
REFERENCE_CACHE_VERSION = 1


@dataclass(frozen=True)
class ReferenceEntry:
    """The BF-SRCH reference of one sequence (what the SS / AIME jobs need from it).

    Attributes:
        scenario_id: the sequence.
        modalities: int64 ``[U, A]`` distinct leaf modalities (columns outside ``agents`` are 0).
        agents: bool ``[A]`` the counted columns (:class:`ModalityAgentRule`).
        agent_track_index: int64 ``[A]`` tree columns -> scenario track rows (the root's columns).
        num_leaves: reference leaves. num_nodes: reference nodes (root included).
        wall_time_s: reference build wall time (s). network_calls: its network calls.
        nodes_predicted: pseudo-observations it predicted.
    """

    scenario_id: str
    modalities: np.ndarray
    agents: np.ndarray
    agent_track_index: np.ndarray
    num_leaves: int
    num_nodes: int
    wall_time_s: float
    network_calls: int
    nodes_predicted: int

    def to_bytes(self) -> bytes:
        buf = io.BytesIO()
        np.savez(
            buf,
            version=np.int64(REFERENCE_CACHE_VERSION),
            scenario_id=np.str_(self.scenario_id),
            modalities=np.asarray(self.modalities, dtype=np.int64),
            agents=np.asarray(self.agents, dtype=bool),
            agent_track_index=np.asarray(self.agent_track_index, dtype=np.int64),
            counts=np.array([self.num_leaves, self.num_nodes, self.network_calls, self.nodes_predicted], dtype=np.int64),
            wall_time_s=np.float64(self.wall_time_s),
        )
        return buf.getvalue()

    @staticmethod
    def from_file(path: Path) -> ReferenceEntry:
        with np.load(path, allow_pickle=False) as z:
            if int(z["version"]) != REFERENCE_CACHE_VERSION:
                raise ValueError(f"version {int(z['version'])}, expected {REFERENCE_CACHE_VERSION}")
            counts = z["counts"]
            return ReferenceEntry(
                scenario_id=str(z["scenario_id"]),
                modalities=z["modalities"],
                agents=z["agents"],
                agent_track_index=z["agent_track_index"],
                num_leaves=int(counts[0]),
                num_nodes=int(counts[1]),
                network_calls=int(counts[2]),
                nodes_predicted=int(counts[3]),
                wall_time_s=float(z["wall_time_s"]),
            )


class ReferenceCache:
    """One ``<key>.npz`` per sequence under ``root`` (created on first write; writes are atomic).

    A file that cannot be read is reported and treated as missing (the reference is rebuilt and
    the file replaced).
    """

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)

    def path(self, key: str) -> Path:
        return self.root / f"{key}.npz"

    def load(self, key: str) -> ReferenceEntry | None:
        path = self.path(key)
        if not path.is_file():
            return None
        try:
            return ReferenceEntry.from_file(path)
        except Exception as err:  # truncated / foreign / old file: rebuild it
            log.warning("reference cache %s unreadable (%s); rebuilding it", path, err)
            return None

    def save(self, key: str, entry: ReferenceEntry) -> Path:
        path = self.path(key)
        atomic_write_bytes(path, entry.to_bytes())
        return path


def predictor_fingerprint(predictor: torch.nn.Module) -> str:
    """Hex digest of a predictor: class, ``config`` attribute and every state-dict tensor (names, bytes).

    Two predictors with the same digest give the same outputs (same weights, same settings), so
    it stands for the checkpoint's content hash, also for predictors built without a file.
    """
    h = hashlib.sha256()
    h.update(f"{type(predictor).__module__}.{type(predictor).__qualname__}".encode())
    h.update(repr(getattr(predictor, "config", None)).encode())
    state = predictor.state_dict() if isinstance(predictor, torch.nn.Module) else {}
    for name in sorted(state):
        tensor = state[name].detach().cpu().contiguous()
        h.update(f"{name}:{tensor.dtype}:{tuple(tensor.shape)}".encode())
        h.update(tensor.view(torch.uint8).numpy().tobytes() if tensor.numel() else b"")
    return h.hexdigest()[:16]


def reference_key(scenario_id: str, predictor_hash: str, settings_hash: str) -> str:
    """File stem of a cache entry: readable scenario id, predictor hash and settings hash."""
    safe = re.sub(r"[^A-Za-z0-9_.-]+", "_", scenario_id)[:80]
    return f"{safe}-{predictor_hash}-{settings_hash}"


def reference_settings_hash(reference: TreeConfig, features: FeatureConfig, rule: ModalityAgentRule) -> str:
    """Hash of everything besides the scenario and the predictor that a reference entry depends on."""
    return config_hash(
        {"version": REFERENCE_CACHE_VERSION, "tree": reference, "features": features, "rule": rule}
    )


def reference_for(
    predictor: Predictor,
    scenario: Scenario,
    root: RootObservation,
    reference: TreeConfig,
    rule: ModalityAgentRule,
    cache: ReferenceCache,
    key: str,
) -> tuple[ReferenceEntry, bool]:
    """The cached reference of ``scenario``, built and stored on a miss. Returns ``(entry, built)``."""
    entry = cache.load(key)
    track_index = root.inputs.agent_track_index[0].numpy().astype(np.int64)
    if entry is not None:
        if entry.scenario_id != scenario.scenario_id or not np.array_equal(entry.agent_track_index, track_index):
            log.warning("reference cache %s belongs to another root observation; rebuilding it", cache.path(key))
        else:
            return entry, False
    means = root_prediction(predictor, root, reference.use_route)
    agents = rule.select(
        means,
        root.inputs.agent_pose[0, :, :2].double().numpy(),
        root.inputs.agent_mask[0].numpy().astype(bool),
    )
    built = build_tree(predictor, root, reference)
    entry = ReferenceEntry(
        scenario_id=scenario.scenario_id,
        modalities=distinct_modalities(built.tree, reference.delta_rad, agents),
        agents=agents,
        agent_track_index=track_index,
        num_leaves=built.tree.num_leaves,
        num_nodes=built.tree.num_nodes,
        wall_time_s=built.stats.total_wall_time_s,
        network_calls=built.stats.total_network_calls,
        nodes_predicted=int(sum(built.stats.nodes_predicted)),
    )
    cache.save(key, entry)
    log.debug("%s: reference built in %.2f s (%d leaves)", scenario.scenario_id, entry.wall_time_s, entry.num_leaves)
    return entry, True
