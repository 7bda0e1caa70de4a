"""Table II task: effectiveness of AIME against single shot (SS) and brute-force search (BF-SRCH).

``python evaluate.py task=aime_effectiveness planner=<ss|aime|bf_srch> data.kind=<kind>`` builds,
for the first ``task.num_sequences`` test sequences of one scenario kind
(:func:`mind.tasks.sequences.split_sequences`), the scenario tree of the selected method
(``planner.tree``) with the predictor of ``conf/predictor`` (instantiated once) and scores it
against the BF-SRCH reference of the same sequence (``task.reference``: the BF-SRCH tree config
with the method's horizon, delta and route setting):

* **coverage**: share of the reference's distinct interaction modalities (over its leaves) that
  the method's leaves also contain, on the agents that interact with the ego
  (:mod:`mind.tree.coverage`: :func:`~mind.tree.coverage.coverage_of`,
  :class:`~mind.tree.coverage.ModalityAgentRule`, and why the rule differs from the paper);
* **number of leaves**, **wall time** of the tree build (s; ``x SS`` is formed by the report from
  the SS row, ``conf/report/table2.yaml``) and **network calls**.

``metrics.json`` holds the means over sequences (``tree/coverage``, ``tree/num_leaves``,
``tree/wall_time_s``, ``tree/network_calls`` and a few more, see :func:`summarise`) and
``scenes_evaluated``, ``scenes_skipped`` and ``skip_reasons`` (unreadable AV2 scenarios passed
over, by scenario id); ``sequences.csv`` one row per sequence.

The reference is built once per sequence and cached for every job of a sweep
(:mod:`mind.tasks.reference_cache`). The BF-SRCH job, whose tree config is the reference's,
reports the cached build's leaves, wall time and network calls (coverage 1) instead of building
the same tree a second time (``task.reuse_reference_build=false`` builds and times it again).
``task.render_figure=true`` draws Fig. 9 of one sequence (:mod:`mind.viz.coverage_trees`).

Timing: the predictor gets ``task.warmup_calls`` untimed calls before the first tree (the first
forward of a process pays one-off allocations); ``task.torch_threads`` fixes torch's threads.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import torch
from hydra.utils import instantiate
from omegaconf import DictConfig
from tqdm import tqdm

from mind.data.features import FeatureConfig
from mind.data.scenario import Scenario
from mind.report.records import atomic_write_text
from mind.tasks.reference_cache import (
    ReferenceCache,
    predictor_fingerprint,
    reference_for,
    reference_key,
    reference_settings_hash,
)
from mind.tasks.sequences import split_sequences
from mind.tree.builder import Predictor, TreeResult, build_tree
from mind.tree.config import TreeConfig
from mind.tree.coverage import ModalityAgentRule, coverage_of
from mind.tree.metrics import distinct_modalities
from mind.tree.observation import RootObservation, root_observation_from_scenario
from mind.types import ScenarioKind
from mind.utils.torch_utils import module_device
from mind.utils.validate import check_number

log = logging.getLogger(__name__)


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
            check_number(f"task.{key.replace('figure_', 'figure.')}", getattr(self, key), integer=True, ge=low)
        if self.split not in ("train", "val", "test"):
            raise ValueError(f"task.split: must be 'train', 'val' or 'test', got {self.split!r}")
        check_number("task.torch_threads", self.torch_threads, integer=True, optional=True, ge=1)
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
    from mind.viz.coverage_trees import render_coverage_trees

    scenario, outcome = figure_data
    configs: dict[str, TreeConfig] = {
        name: instantiate(node) for name, node in cfg.task.figure.trees.items()
    }
    configs[method.name] = method  # the job's own method exactly as configured (planner.tree)
    configs["bf_srch"] = reference
    reuse = (method, outcome.tree.tree) if outcome.tree is not None else None
    return render_coverage_trees(
        predictor, scenario, outcome.root, configs, rule, Path(cfg.task.figure.out), reference_name="bf_srch",
        reuse=reuse, max_scenarios=settings.figure_max_scenarios,
    )
