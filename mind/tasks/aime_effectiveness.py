"""Table II task: effectiveness of AIME against single shot (SS) and brute-force search (BF-SRCH).

``python evaluate.py task=aime_effectiveness planner=<ss|aime|bf_srch> data.kind=<kind>`` builds,
for the first ``task.num_sequences`` test sequences of one scenario kind, the scenario tree of
the selected method (``planner.tree``) with the predictor of ``conf/predictor`` (instantiated
once) and scores it against the BF-SRCH reference of the same sequence (``task.reference``: the
BF-SRCH tree config with the method's horizon, delta and route setting):

* **coverage**: share of the reference's distinct interaction modalities (over its leaves) that
  the method's leaves also contain (:func:`coverage_of` on
  :func:`mind.tree.metrics.distinct_modalities`, as :func:`mind.tree.metrics.modality_coverage`);
* **number of leaves**, **wall time** of the tree build (s; ``x SS`` is formed by the report from
  the SS row, ``conf/report/table2.yaml``) and **network calls**.

``metrics.json`` holds the means over sequences (``tree/coverage``, ``tree/num_leaves``,
``tree/wall_time_s``, ``tree/network_calls`` and a few more, see :func:`summarise`) and
``scenes_evaluated``, ``scenes_skipped`` and ``skip_reasons`` (unreadable AV2 scenarios passed
over, by scenario id); ``sequences.csv`` one row per sequence.

Reference cache: BF-SRCH is expensive (``6^5 = 7776`` leaves). Its modality set is computed once
per sequence and stored in ``task.reference_cache_dir`` (one ``.npz`` per sequence, written
atomically) under a key made of the scenario id, a hash of the predictor's weights and
configuration (:func:`predictor_fingerprint`) and a hash of the reference tree config, the
feature config and the agent rule, so the SS, AIME and BF-SRCH jobs of a sweep share it and a
changed network or setting never reads a stale entry. The entry also keeps the reference
build's leaves, wall time and network calls; the BF-SRCH job, whose tree config is the
reference's, reports those (coverage 1) instead of building the same tree a second time
(``task.reuse_reference_build=false`` builds and times it again).

Which agents enter the modality tuple (:class:`ModalityAgentRule`). The paper's modality is the
tuple of homotopy classes of *all* moving agents. We count only the agents that interact with
the ego: moving agents (some mode of the root prediction moves them at least
``min_displacement_m``) that some mode of the root prediction brings within ``radius_m`` of the
ego at the same step, at most ``max_agents`` of them, nearest first. Why: with up to 64 agents
per scene, far-away agents' classes change between near-identical scenarios by tiny angle
changes that cross a quantisation boundary, so an exact match of the full tuple would measure
that noise (coverage of SS and AIME would collapse towards 0 for every method regardless of the
interactions explored). The rule depends only on the root observation and the network's root
prediction (identical for every method), is computed once per sequence and stored with the
reference, so SS, AIME and BF-SRCH are scored on the same columns. The other columns are set to
class 0 (:func:`mind.tree.metrics.distinct_modalities`). Trees themselves (AIME's merging) still
use every agent.

Timing: the predictor gets ``task.warmup_calls`` untimed calls before the first tree (the first
forward of a process pays one-off allocations); ``task.torch_threads`` fixes torch's threads.
"""

from __future__ import annotations

import hashlib
import io
import logging
import math
import re
from collections.abc import Iterator, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import torch
from hydra.utils import instantiate
from omegaconf import DictConfig
from tqdm import tqdm

from mind.data.cache import atomic_write_bytes, config_hash
from mind.data.features import FeatureConfig
from mind.data.scenario import Scenario, ScenarioError
from mind.report.records import atomic_write_text
from mind.tree.builder import Predictor, TreeResult, build_tree
from mind.tree.config import TreeConfig
from mind.tree.metrics import distinct_modalities
from mind.tree.observation import RootObservation, root_observation_from_scenario
from mind.types import ScenarioKind
from mind.utils.torch_utils import module_device
from mind.utils.validate import check_numeric_fields

log = logging.getLogger(__name__)

#: bump when the content or meaning of a reference cache entry changes
REFERENCE_CACHE_VERSION = 1


# ------------------------------------------------------------------------------------------------
# which agents count
# ------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ModalityAgentRule:
    """The agents whose homotopy classes form the interaction modality of coverage.

    An agent counts when it is a real agent other than the ego, it moves (some mode of the root
    prediction displaces it by at least ``min_displacement_m`` from its current position), and
    some mode brings it within ``radius_m`` of the ego's mean at the same step (the current step
    included). Of those, the ``max_agents`` nearest (smallest such distance; ties by column)
    count. See the module docstring for why this differs from the paper.

    Attributes:
        radius_m: same-step distance to the ego (m), > 0.
        max_agents: most agents counted (``None``: no cap), >= 1.
        min_displacement_m: displacement that makes an agent "moving" (m), >= 0.
    """

    radius_m: float = 15.0
    max_agents: int | None = 6
    min_displacement_m: float = 2.0

    def __post_init__(self) -> None:
        check_numeric_fields(self, "task.modality_agents")  # types before the range checks below
        if not (math.isfinite(self.radius_m) and self.radius_m > 0):
            raise ValueError(f"task.modality_agents.radius_m: must be > 0, got {self.radius_m}")
        if self.max_agents is not None and (
            isinstance(self.max_agents, bool) or not isinstance(self.max_agents, int) or self.max_agents < 1
        ):
            raise ValueError(f"task.modality_agents.max_agents: must be an integer >= 1 or null, got {self.max_agents!r}")
        if not (math.isfinite(self.min_displacement_m) and self.min_displacement_m >= 0):
            raise ValueError(
                f"task.modality_agents.min_displacement_m: must be >= 0, got {self.min_displacement_m}"
            )

    def select(self, means: np.ndarray, current_xy: np.ndarray, agent_mask: np.ndarray, ego_index: int = 0) -> np.ndarray:
        """The counted columns.

        Args:
            means: float ``[K, A, T, 2]`` root-prediction means (m), one common frame.
            current_xy: float ``[A, 2]`` current positions, same frame.
            agent_mask: bool ``[A]`` real agents.
            ego_index: the ego's column.
        Returns:
            bool ``[A]``.
        """
        means = np.asarray(means, dtype=np.float64)
        cur = np.asarray(current_xy, dtype=np.float64)
        k, a = means.shape[:2]
        if cur.shape != (a, 2) or np.shape(agent_mask) != (a,):
            raise ValueError(f"ModalityAgentRule.select: current_xy {cur.shape} / agent_mask {np.shape(agent_mask)} "
                             f"do not match {a} agents")
        path = np.concatenate([np.broadcast_to(cur[None, :, None], (k, a, 1, 2)), means], axis=2)  # [K, A, 1+T, 2]
        gap = np.linalg.norm(path - path[:, ego_index : ego_index + 1], axis=-1)  # [K, A, 1+T]
        nearest = gap.min(axis=(0, 2))  # [A]
        moved = np.linalg.norm(means - cur[None, :, None], axis=-1).max(axis=(0, 2))  # [A]
        ok = np.asarray(agent_mask, dtype=bool) & (nearest <= self.radius_m) & (moved >= self.min_displacement_m)
        ok[ego_index] = False
        if self.max_agents is not None and ok.sum() > self.max_agents:
            order = np.lexsort((np.arange(a), np.where(ok, nearest, np.inf)))
            keep = np.zeros(a, dtype=bool)
            keep[order[: self.max_agents]] = True
            ok &= keep
        return ok


def coverage_of(own: np.ndarray, reference: np.ndarray) -> float:
    """Share of the ``reference`` modality rows that also occur among ``own``'s, in [0, 1].

    Args:
        own: int ``[U, A]`` modality rows of the method (duplicates allowed).
        reference: int ``[V >= 1, A]`` distinct modality rows of the reference.
    Vectorised: both sets are matched with one ``np.unique`` over their rows.
    """
    own = np.asarray(own, dtype=np.int64)
    ref = np.asarray(reference, dtype=np.int64)
    if ref.ndim != 2 or len(ref) == 0:
        raise ValueError(f"coverage_of: the reference needs >= 1 modality row [V, A], got shape {ref.shape}")
    if own.ndim != 2 or own.shape[1] != ref.shape[1]:
        raise ValueError(f"coverage_of: own modalities {own.shape} do not match the reference's {ref.shape}")
    _, inv = np.unique(np.concatenate([ref, own]), axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    return float(np.isin(inv[: len(ref)], inv[len(ref) :]).mean())


def root_prediction(predictor: Predictor, root: RootObservation, use_route: bool) -> np.ndarray:
    """Means ``[K, A, T, 2]`` (float64, m) of the root prediction in the root scene frame (the tree frame)."""
    with torch.inference_mode():
        out = predictor(root.inputs.to(module_device(predictor)), use_route=use_route)
        scene = out.to_scene_frame(root.inputs.agent_pose.to(out.means.device))
    return scene.means[0].detach().cpu().double().numpy()


# ------------------------------------------------------------------------------------------------
# reference cache
# ------------------------------------------------------------------------------------------------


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


# ------------------------------------------------------------------------------------------------
# one sequence
# ------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SequenceResult:
    """Numbers of one sequence.

    Attributes:
        scenario_id, kind: the sequence.
        method: tree config name.
        coverage: share of the reference modalities found, in [0, 1].
        num_leaves, num_nodes, network_calls: the method's tree.
        wall_time_s: the method's build wall time (s).
        num_modalities: the method's distinct leaf modalities (counted columns).
        reference_modalities: the reference's distinct leaf modalities.
        agents_counted: columns in the modality tuple.
        reference_built: this job built the reference (cache miss).
        reference_wall_time_s: the reference build's wall time (s).
        reused_reference: the method's numbers are those of the cached reference build.
    """

    scenario_id: str
    kind: str
    method: str
    coverage: float
    num_leaves: int
    num_nodes: int
    network_calls: int
    wall_time_s: float
    num_modalities: int
    reference_modalities: int
    agents_counted: int
    reference_built: bool
    reference_wall_time_s: float
    reused_reference: bool


@dataclass(frozen=True)
class SequenceOutcome:
    """A sequence's numbers and, when this job built it, the method's tree."""

    result: SequenceResult
    tree: TreeResult | None
    root: RootObservation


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


def evaluate_sequence(
    predictor: Predictor,
    scenario: Scenario,
    method: TreeConfig,
    reference: TreeConfig,
    rule: ModalityAgentRule,
    features: FeatureConfig,
    cache: ReferenceCache,
    predictor_hash: str,
    reuse_reference_build: bool = True,
) -> SequenceOutcome:
    """Reference (cached) + the method's tree of one sequence, scored.

    Args:
        predictor: the network (eval mode), ``forward(SceneInputs, use_route) -> JointPrediction``.
        scenario: the sequence (its current step is the planning time).
        method: the method's tree config.
        reference: the BF-SRCH reference config (same horizon and delta as ``method``).
        rule: counted agents.
        features: the network's feature settings.
        cache: reference cache.
        predictor_hash: :func:`predictor_fingerprint` of ``predictor``.
        reuse_reference_build: report the cached reference build when ``method`` builds the reference's trees (equal :meth:`TreeConfig.canonical`).
    """
    root = root_observation_from_scenario(scenario, features)
    key = reference_key(scenario.scenario_id, predictor_hash, reference_settings_hash(reference, features, rule))
    entry, built = reference_for(predictor, scenario, root, reference, rule, cache, key)
    n_ref = int(len(entry.modalities))
    common = dict(
        scenario_id=scenario.scenario_id,
        kind=scenario.kind.value,
        method=method.name,
        reference_modalities=n_ref,
        agents_counted=int(entry.agents.sum()),
        reference_built=built,
        reference_wall_time_s=entry.wall_time_s,
    )
    if reuse_reference_build and method.canonical() == reference.canonical():
        result = SequenceResult(
            coverage=1.0, num_leaves=entry.num_leaves, num_nodes=entry.num_nodes,
            network_calls=entry.network_calls, wall_time_s=entry.wall_time_s, num_modalities=n_ref,
            reused_reference=True, **common,
        )
        return SequenceOutcome(result=result, tree=None, root=root)
    res = build_tree(predictor, root, method)
    own = distinct_modalities(res.tree, method.delta_rad, entry.agents)
    result = SequenceResult(
        coverage=coverage_of(own, entry.modalities),
        num_leaves=res.tree.num_leaves,
        num_nodes=res.tree.num_nodes,
        network_calls=res.stats.total_network_calls,
        wall_time_s=res.stats.total_wall_time_s,
        num_modalities=int(len(own)),
        reused_reference=False,
        **common,
    )
    return SequenceOutcome(result=result, tree=res, root=root)


# ------------------------------------------------------------------------------------------------
# sequences of a split
# ------------------------------------------------------------------------------------------------


def split_sequences(
    data_cfg: DictConfig,
    kind: str | None,
    num: int,
    split: str = "test",
    skipped: list[tuple[str, str]] | None = None,
) -> Iterator[Scenario]:
    """The first ``num`` sequences of ``kind`` (``None``: all kinds) of one split of the data config.

    Synthetic data: the ``split`` seeds of ``data.synthetic`` (``plan(split, kind)``), generated on
    the fly. AV2: the scenarios of ``data.av2.<split>_split`` under ``data.av2.root`` whose kind
    matches, in id order; unreadable scenarios are skipped with a warning and, when ``skipped`` is
    given, appended to it as ``(scenario id, reason)``. ``split`` is ``test`` for Table II and
    ``val`` to choose settings (e.g. ``planner.tree.beta``) apart from it.

    Raises:
        ValueError: the split holds fewer than ``num`` sequences of ``kind``.
    """
    source = str(data_cfg.get("source", "synthetic"))
    kind = None if kind is None else ScenarioKind.parse(kind).value
    if source == "synthetic":
        from mind.data.datamodule import generate_synthetic

        synthetic = instantiate(data_cfg.synthetic)
        plan = synthetic.plan(split, kind)
        if len(plan) < num:
            raise ValueError(
                f"task.num_sequences={num}: the synthetic {split} split has only {len(plan)} sequences of kind "
                f"{kind!r} (data.synthetic.num_{split})"
            )
        for k, seed in plan[:num]:
            yield generate_synthetic(k, seed, synthetic.generator)
        return
    if source != "av2":
        raise ValueError(f"data.source: expected 'synthetic' or 'av2', got {source!r}")
    from mind.data.av2 import load_scenario
    from mind.data.index import ScenarioIndex

    av2 = instantiate(data_cfg.av2)
    folder = getattr(av2, f"{split}_split")
    index = ScenarioIndex(av2.root, splits=[folder])
    found = 0
    for entry in index:
        try:
            scenario = load_scenario(entry.folder)
        except (ScenarioError, FileNotFoundError, ValueError) as err:
            log.warning("skipping %s: %s", entry.folder, err)
            if skipped is not None:
                skipped.append((entry.scenario_id, f"{entry.folder}: {err}"))
            continue
        if kind is not None and scenario.kind.value != kind:
            continue
        yield scenario
        found += 1
        if found == num:
            return
    raise ValueError(
        f"task.num_sequences={num}: {av2.root} split {folder!r} has only {found} readable sequences of "
        f"kind {kind!r}"
    )


# ------------------------------------------------------------------------------------------------
# the task
# ------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class EffectivenessSettings:
    """Scalar settings of the task (``cfg.task``), validated with messages naming the key."""

    num_sequences: int = 50
    kind: str | None = None
    split: str = "test"
    torch_threads: int | None = 1
    warmup_calls: int = 2
    reuse_reference_build: bool = True
    render_figure: bool = False
    figure_kind: str | None = None
    figure_method: str | None = None
    figure_sequence: int = 0
    figure_max_scenarios: int = 60

    def __post_init__(self) -> None:
        for key, low in (("num_sequences", 1), ("warmup_calls", 0), ("figure_sequence", 0), ("figure_max_scenarios", 1)):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise ValueError(f"task.{key.replace('figure_', 'figure.')}: must be an integer >= {low}, got {value!r}")
        if self.split not in ("train", "val", "test"):
            raise ValueError(f"task.split: must be 'train', 'val' or 'test', got {self.split!r}")
        t = self.torch_threads
        if t is not None and (isinstance(t, bool) or not isinstance(t, int) or t < 1):
            raise ValueError(f"task.torch_threads: must be an integer >= 1 or null, got {t!r}")
        for key in ("kind", "figure_kind"):
            value = getattr(self, key)
            if value is not None:
                object.__setattr__(self, key, ScenarioKind.parse(value).value)
        if self.render_figure and self.figure_sequence >= self.num_sequences:
            raise ValueError(
                f"task.figure.sequence={self.figure_sequence} must be < task.num_sequences={self.num_sequences}"
            )

    @staticmethod
    def from_task_config(task: DictConfig) -> EffectivenessSettings:
        figure = task.get("figure") or {}
        return EffectivenessSettings(
            num_sequences=task.get("num_sequences", 50),
            kind=task.get("kind"),
            split=str(task.get("split", "test")),
            torch_threads=task.get("torch_threads", 1),
            warmup_calls=task.get("warmup_calls", 2),
            reuse_reference_build=bool(task.get("reuse_reference_build", True)),
            render_figure=bool(task.get("render_figure", False)),
            figure_kind=figure.get("kind"),
            figure_method=figure.get("method"),
            figure_sequence=figure.get("sequence", 0),
            figure_max_scenarios=figure.get("max_scenarios", 60),
        )


def summarise(results: Sequence[SequenceResult]) -> dict[str, Any]:
    """Means over sequences, slash-named as ``conf/report/table2.yaml`` reads them."""
    frame = pd.DataFrame([asdict(r) for r in results])
    # coverage = found / reference_modalities per sequence; found is an integer count
    found = np.rint(frame["coverage"] * frame["reference_modalities"])
    return {
        "tree/coverage": float(frame["coverage"].mean()),
        # the reference modalities the method's leaves contain (coverage's numerator), its share
        # pooled over sequences, and the share of the method's own modalities that BF-SRCH also has
        "tree/modalities_found": float(found.mean()),
        "tree/pooled_coverage": float(found.sum() / max(float(frame["reference_modalities"].sum()), 1.0)),
        "tree/modality_precision": float((found / frame["num_modalities"].clip(lower=1)).mean()),
        "tree/num_leaves": float(frame["num_leaves"].mean()),
        "tree/wall_time_s": float(frame["wall_time_s"].mean()),
        "tree/network_calls": float(frame["network_calls"].mean()),
        "tree/num_nodes": float(frame["num_nodes"].mean()),
        "tree/num_modalities": float(frame["num_modalities"].mean()),
        "tree/reference_modalities": float(frame["reference_modalities"].mean()),
        "tree/agents_counted": float(frame["agents_counted"].mean()),
        # sequences without a counted agent have one (empty) modality: coverage 1 for every method
        "tree/no_interaction_share": float((frame["agents_counted"] == 0).mean()),
        "tree/reference_wall_time_s": float(frame["reference_wall_time_s"].mean()),
        "tree/references_built": int(frame["reference_built"].sum()),
        "tree/reused_reference": int(frame["reused_reference"].sum()),
        "tree/num_sequences": int(len(frame)),
        "method": str(frame["method"].iloc[0]),
        "kind": ",".join(sorted(frame["kind"].unique())),
    }


def warm_up(predictor: Predictor, root: RootObservation, calls: int, use_route: bool) -> None:
    """Untimed forward calls so that one-off allocations do not land in the first tree's time."""
    device = module_device(predictor)
    with torch.inference_mode():
        for _ in range(calls):
            predictor(root.inputs.to(device), use_route=use_route)


def run(cfg: DictConfig, out_dir: Path) -> dict[str, Any]:
    """Run the task (see the module docstring); returns the metrics written to ``metrics.json``."""
    settings = EffectivenessSettings.from_task_config(cfg.task)
    if settings.torch_threads is not None:
        torch.set_num_threads(settings.torch_threads)
    torch.manual_seed(int(cfg.get("seed", 0)))
    features: FeatureConfig = instantiate(cfg.data.features)
    method: TreeConfig = instantiate(cfg.planner.tree)
    reference: TreeConfig = instantiate(cfg.task.reference)
    for key in ("horizon_steps", "delta_rad", "dt_s"):
        if getattr(method, key) != getattr(reference, key):
            raise ValueError(
                f"task.reference.{key}={getattr(reference, key)} differs from planner.tree.{key}="
                f"{getattr(method, key)}: the reference must be grown with the method's {key}"
            )
    rule: ModalityAgentRule = instantiate(cfg.task.modality_agents)
    predictor = instantiate(cfg.predictor)
    if isinstance(predictor, torch.nn.Module):
        predictor.eval()
    predictor_hash = predictor_fingerprint(predictor)
    cache = ReferenceCache(cfg.task.reference_cache_dir)
    log.info(
        "%s on %d %s sequences (reference %s depth %d, horizon %d, predictor %s, cache %s)",
        method.name, settings.num_sequences, settings.kind or "test", reference.name, reference.max_depth,
        reference.horizon_steps, predictor_hash, cache.root,
    )

    results: list[SequenceResult] = []
    figure_data: tuple[Scenario, SequenceOutcome] | None = None
    skipped: list[tuple[str, str]] = []
    sequences = split_sequences(cfg.data, settings.kind, settings.num_sequences, settings.split, skipped)
    for i, scenario in enumerate(tqdm(sequences, total=settings.num_sequences, desc=f"{method.name} trees", unit="seq")):
        if i == 0 and settings.warmup_calls:
            warm_up(predictor, root_observation_from_scenario(scenario, features), settings.warmup_calls, method.use_route)
        outcome = evaluate_sequence(
            predictor, scenario, method, reference, rule, features, cache, predictor_hash,
            settings.reuse_reference_build,
        )
        results.append(outcome.result)
        if i == settings.figure_sequence and _wants_figure(settings, scenario, method):
            figure_data = (scenario, outcome)
    frame = pd.DataFrame([asdict(r) for r in results])
    atomic_write_text(out_dir / "sequences.csv", frame.to_csv(index=False))
    metrics = summarise(results)
    metrics["scenes_evaluated"] = len(results)
    metrics["scenes_skipped"] = len(skipped)
    metrics["skip_reasons"] = dict(skipped)
    if figure_data is not None:
        metrics["figure"] = str(_render_figure(cfg, settings, predictor, figure_data, method, reference, rule))
    log.info(
        "%s: coverage %.3f, leaves %.1f, %.3f s, %.1f network calls per tree (%d references built)",
        method.name, metrics["tree/coverage"], metrics["tree/num_leaves"], metrics["tree/wall_time_s"],
        metrics["tree/network_calls"], metrics["tree/references_built"],
    )
    return metrics


def _wants_figure(settings: EffectivenessSettings, scenario: Scenario, method: TreeConfig) -> bool:
    if not settings.render_figure:
        return False
    if settings.figure_kind is not None and scenario.kind.value != settings.figure_kind:
        return False
    return settings.figure_method is None or settings.figure_method == method.name


def _render_figure(
    cfg: DictConfig,
    settings: EffectivenessSettings,
    predictor: Predictor,
    figure_data: tuple[Scenario, SequenceOutcome],
    method: TreeConfig,
    reference: TreeConfig,
    rule: ModalityAgentRule,
) -> Path:
    """Fig. 9 of the figure sequence: SS, AIME (from ``task.figure.trees``) and the reference BF-SRCH."""
    from mind.viz.trees import render_fig9

    scenario, outcome = figure_data
    root = outcome.root
    configs: dict[str, TreeConfig] = {
        name: instantiate(node) for name, node in cfg.task.figure.trees.items()
    }
    configs[method.name] = method  # the job's own method exactly as configured (planner.tree)
    configs["bf_srch"] = reference
    means = root_prediction(predictor, root, reference.use_route)
    agents = rule.select(means, root.inputs.agent_pose[0, :, :2].double().numpy(),
                         root.inputs.agent_mask[0].numpy().astype(bool))
    trees = {}
    for name, tree_cfg in configs.items():
        if outcome.tree is not None and tree_cfg == method:
            trees[name] = outcome.tree.tree
        else:
            trees[name] = build_tree(predictor, root, tree_cfg).tree
    ref_mods = distinct_modalities(trees["bf_srch"], reference.delta_rad, agents)
    coverage = {name: coverage_of(distinct_modalities(t, reference.delta_rad, agents), ref_mods)
                for name, t in trees.items()}
    return render_fig9(
        scenario, trees, Path(cfg.task.figure.out), coverage=coverage, agents=agents,
        max_scenarios=settings.figure_max_scenarios,
    )

