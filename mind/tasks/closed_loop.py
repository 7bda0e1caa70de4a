"""Closed-loop task (paper §VII-A, Table III): one planner drives the ego through one episode.

``python evaluate.py task=closed_loop planner=<aime|nn_cp|ss|bf_srch|mb_cp> data=<av2|synthetic> scenario=S``

* ``data=av2 data.root=DIR scenario=<scenario_id>``: the scenario is looked up in every split under
  ``DIR`` (:class:`~mind.data.index.ScenarioIndex`; a flat folder such as ``../shared/av2_samples``
  works too) and simulated with ``sim.av2`` (``conf/sim/av2_demos.yaml`` by default: log replay,
  hand-over at 4.0 s with the demo's target speed). ``data.root`` defaults to the DataModule's
  ``data.av2.root``.
* ``data=synthetic scenario=<seed>``: a generated scene of kind ``data.kind`` (intersection when
  null) simulated with ``sim.synthetic`` (reactive agents, hand-over at 4.9 s).
* ``scenario=<alias>`` (``task.aliases``, e.g. Table III's ``scen1``..``scen3``): an AV2 scenario
  when ``data=av2`` and the root holds it, else its synthetic stand-in seed; an alias with
  ``suite: true`` runs ``task.num_episodes`` synthetic episodes (seeds ``seed .. seed + n - 1``) and
  reports their means; with ``max_handover_speed_mps`` it keeps the first ``n`` seeds from there
  whose ego is handed over at most that fast (:func:`slow_handover_seeds`); an alias with
  ``parts: [a, b]`` runs the episodes of each of those suite aliases in turn (``task.num_episodes``
  each) and reports their means over all of them (``tune_both``: the tuning seeds of both suites).

Writes ``metrics.json`` (via :func:`mind.tasks.runner.run_task`): every
:class:`~mind.metrics.driving.DrivingMetrics` value as ``sim/<name>`` (means over the episodes of a
suite), ``sim/collisions`` (share of episodes with a collision), median planning-stage times
(``sim/<stage>_ms``), ``sim/score`` (one scalar to tune a planner on, higher is better:
``sim/avg_speed_mps - task.score_collision_penalty * sim/collisions - sim/rms_acc_mps2``),
plus ``scenario``, ``planner``, ``source`` and ``scenario_ids``; ``episodes.csv`` holds one row per
episode (``scenario_id``, ``seed``, ``source``, ``kind`` and every driving metric). With
``render=true`` also ``episode.gif`` (map, agents, 2-sigma ellipses, scenario and trajectory trees)
and ``speed_accel.png`` (the first episode of a suite). ``sim/<name>_ci95_lo`` / ``_hi`` are 95 %
intervals of the collision shares (Wilson) and of avgSpd, rmsAcc, maxAbsAcc (bootstrap).

While the job runs, ``episodes.partial.jsonl`` (:class:`EpisodeLog`) gets one line per finished
episode; a killed job run again with the same config, code (revision and uncommitted changes) and
checkpoint simulates only the episodes after the last finished one (the log is removed when the job
completes).
"""

from __future__ import annotations

import copy
import functools
import inspect
import json
import logging
import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Final

import numpy as np
import pandas as pd
import torch
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf, open_dict

from mind.core.interfaces import Observation, Planner, PlanOutput
from mind.data.cache import config_hash
from mind.data.index import ScenarioIndex
from mind.data.scenario import Scenario
from mind.metrics.driving import episode_metrics
from mind.metrics.intervals import bootstrap_mean_interval, wilson_interval
from mind.planning.planners import STAGES
from mind.planning.safety import EmergencyBrakeConfig, EmergencyBrakeGuard
from mind.report.records import atomic_write_text
from mind.sim.env import SimConfig
from mind.sim.runner import Episode, run_episode
from mind.tasks.runner import run_inputs
from mind.tasks.suite import SimSuite
from mind.types import ScenarioKind

log = logging.getLogger(__name__)

REPO_ROOT = Path(__file__).resolve().parents[2]
CONF_DIR = REPO_ROOT / "conf"


# ------------------------------------------------------------------------------------------------
# what to simulate
# ------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class EpisodeSpec:
    """One episode to simulate.

    Attributes:
        source: ``"av2"`` or ``"synthetic"``.
        scenario_id: AV2 id (``source == "av2"``); seed: synthetic seed (and world seed).
        kind: synthetic scenario kind.
    """

    source: str
    scenario_id: str | None
    seed: int
    kind: ScenarioKind = ScenarioKind.INTERSECTION


@dataclass(frozen=True)
class StudyPlan:
    """What a closed-loop job runs: its label and episodes."""

    label: str
    episodes: tuple[EpisodeSpec, ...]


def _kind(value: Any) -> ScenarioKind:
    if value is None:
        return ScenarioKind.INTERSECTION
    try:
        return ScenarioKind(str(value))
    except ValueError as err:
        raise ValueError(f"data.kind={value!r} is not one of {[k.value for k in ScenarioKind]}") from err


def _seed_of(value: Any, key: str) -> int:
    try:
        return int(value)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{key}={value!r}: a synthetic scenario is given by an integer seed") from err


def resolve_study(cfg: DictConfig) -> StudyPlan:
    """Turn ``scenario`` / ``data`` / ``task`` settings into the episodes to run (module docstring).

    Raises:
        ValueError: no scenario given, or a value of the wrong kind (the message names the key).
    """
    scenario = cfg.get("scenario")
    if scenario is None:
        raise ValueError("scenario is not set: pass scenario=<AV2 id | synthetic seed | alias from task.aliases>")
    source = str(cfg.data.get("source", "synthetic"))
    if source not in ("av2", "synthetic"):
        raise ValueError(f"data.source={source!r} must be 'av2' or 'synthetic' for the closed-loop task")
    kind = _kind(cfg.data.get("kind"))
    label = str(scenario)
    aliases: Mapping[str, Any] = cfg.task.get("aliases") or {}
    if label in aliases:
        alias = aliases[label]
        if alias.get("parts") is not None:
            parts = [str(p) for p in alias.get("parts")]
            bad = [p for p in parts if p not in aliases or not aliases[p].get("suite", False)]
            if not parts or bad:
                raise ValueError(f"task.aliases.{label}.parts={parts}: each part must be a suite alias of "
                                 f"task.aliases (suite: true){f'; not: {bad}' if bad else ''}")
            return StudyPlan(label, tuple(e for p in parts for e in _suite_episodes(cfg, p, aliases[p], kind)))
        if alias.get("suite", False):
            return StudyPlan(label, _suite_episodes(cfg, label, alias, kind))
        av2_id = alias.get("av2")
        root = cfg.data.get("root")
        if source == "av2" and av2_id and root is not None and Path(str(root)).is_dir():
            try:
                ScenarioIndex(str(root)).find(str(av2_id))
                return StudyPlan(label, (EpisodeSpec("av2", str(av2_id), int(cfg.seed)),))
            except FileNotFoundError:
                log.warning("alias %s: AV2 scenario %s not under %s; using its synthetic stand-in", label, av2_id, root)
        elif source == "av2":
            log.warning("alias %s: AV2 root %s not found; using its synthetic stand-in", label, root)
        seed = _seed_of(alias.get("synthetic_seed"), f"task.aliases.{label}.synthetic_seed")
        return StudyPlan(label, (EpisodeSpec("synthetic", None, seed + int(cfg.seed), _kind(alias.get("kind", "intersection"))),))
    if source == "av2":
        return StudyPlan(label, (EpisodeSpec("av2", label, int(cfg.seed)),))
    return StudyPlan(label, (EpisodeSpec("synthetic", None, _seed_of(scenario, "scenario"), kind),))


def _suite_episodes(cfg: DictConfig, label: str, alias: Mapping[str, Any], kind: ScenarioKind) -> tuple[EpisodeSpec, ...]:
    """The ``task.num_episodes`` synthetic episodes of suite alias ``label`` (seeds from its
    ``first_seed`` + ``seed``; with ``max_handover_speed_mps`` the first such seeds whose ego is
    handed over at most that fast)."""
    n = int(cfg.task.num_episodes)
    if n < 1:
        raise ValueError(f"task.num_episodes={n} must be >= 1")
    first = int(alias.get("first_seed", 0)) + int(cfg.seed)
    skind = _kind(alias.get("kind", kind.value))
    max_speed = alias.get("max_handover_speed_mps")
    if max_speed is None:
        seeds = tuple(range(first, first + n))
    else:
        handover = instantiate(cfg.sim.synthetic.config).handover_step
        seeds = slow_handover_seeds(skind, first, n, float(max_speed), handover, f"task.aliases.{label}")
    return tuple(EpisodeSpec("synthetic", None, s, skind) for s in seeds)


# how many seeds a hand-over speed filter may scan per episode it keeps before it gives up
MAX_SEEDS_SCANNED_PER_EPISODE = 200


def handover_speed_mps(scenario: Scenario, handover_step: int) -> float:
    """The ego's logged speed (m/s) at ``handover_step`` (:attr:`~mind.sim.env.SimConfig.handover_step`)."""
    if not 0 <= handover_step < scenario.timestamps_ns.shape[0]:
        raise ValueError(f"{scenario.scenario_id}: hand-over step {handover_step} is outside its "
                         f"{scenario.timestamps_ns.shape[0]} steps")
    return float(np.linalg.norm(scenario.tracks.velocities[scenario.ego_index, handover_step]))


def slow_handover_seeds(
    kind: ScenarioKind, first_seed: int, n: int, max_speed_mps: float, handover_step: int, key: str
) -> tuple[int, ...]:
    """The first ``n`` synthetic seeds from ``first_seed`` whose ego is handed over at <= ``max_speed_mps``.

    A suite alias with ``max_handover_speed_mps`` (e.g. ``tune_slow``) keeps only episodes whose ego
    starts well below the target speed, as it does on the AV2 scenarios of Table III; generation is
    deterministic, so the kept seeds are the same on every machine.

    Raises:
        ValueError: fewer than ``n`` such seeds among the next ``n * MAX_SEEDS_SCANNED_PER_EPISODE``
            (the message names ``key``).
    """
    from mind.data.synthetic import generate_scenario

    if max_speed_mps <= 0:
        raise ValueError(f"{key}.max_handover_speed_mps={max_speed_mps} must be > 0")
    kept: list[int] = []
    for seed in range(first_seed, first_seed + n * MAX_SEEDS_SCANNED_PER_EPISODE):
        if handover_speed_mps(generate_scenario(kind, seed), handover_step) <= max_speed_mps:
            kept.append(seed)
            if len(kept) == n:
                log.info("%s: %d seeds from %d hand the ego over at <= %.1f m/s (%d scanned)", key, n,
                         first_seed, max_speed_mps, seed - first_seed + 1)
                return tuple(kept)
    raise ValueError(
        f"{key}: only {len(kept)} of {n * MAX_SEEDS_SCANNED_PER_EPISODE} seeds from {first_seed} hand the "
        f"ego over at <= {max_speed_mps} m/s; raise max_handover_speed_mps or lower task.num_episodes={n}"
    )


def load_episode_scenario(spec: EpisodeSpec, root: str | Path | None) -> Scenario:
    """The scenario of one episode (AV2 from ``root``, or generated)."""
    if spec.source == "av2":
        if root is None:
            raise ValueError("data.root is not set: point it at an AV2 folder (data.root=../shared/av2_samples)")
        return ScenarioIndex(str(root)).load_id(str(spec.scenario_id))
    from mind.data.synthetic import generate_scenario

    return generate_scenario(spec.kind, spec.seed)


# ------------------------------------------------------------------------------------------------
# planners
# ------------------------------------------------------------------------------------------------


class StageRecorder:
    """Wraps a planner and keeps every cycle's stage timings (seconds) by stage name."""

    def __init__(self, inner: Planner) -> None:
        self.inner = inner
        self.stage_s: dict[str, list[float]] = {name: [] for name in STAGES}

    def plan(self, obs: Observation) -> PlanOutput:
        out = self.inner.plan(obs)
        for t in out.timings:
            self.stage_s.setdefault(t.name, []).append(float(t.seconds))
        return out

    def reset(self) -> None:
        if hasattr(self.inner, "reset"):
            self.inner.reset()


def split_planner_guard(cfg: DictConfig) -> tuple[DictConfig, EmergencyBrakeConfig | None]:
    """``(planner node without its guard, the guard)`` of a composed config.

    The ``planner.guard`` node (:class:`~mind.planning.safety.EmergencyBrakeConfig`) configures a
    wrapper around the planner, not an argument of the planner's constructor, so it is
    instantiated here (while its interpolations can still see the planner node) and removed from
    a copy of the config. The guard is ``None`` when the node is absent or disabled.

    Raises:
        ValueError: the planner node has no ``_target_``, or the guard node builds something else.
    """
    if "_target_" not in cfg.planner:
        raise ValueError(f"planner={cfg.planner.get('name')!r}: the planner config has no _target_")
    if "guard" not in cfg.planner:
        return cfg.planner, None
    guard = instantiate(cfg.planner.guard)
    if not isinstance(guard, EmergencyBrakeConfig):
        raise ValueError(f"planner.guard must build an EmergencyBrakeConfig, got {type(guard).__name__}")
    cfg = copy.deepcopy(cfg)
    with open_dict(cfg.planner):
        cfg.planner.pop("guard")
    return cfg.planner, (guard if guard.enabled else None)


def planner_factory(cfg: DictConfig, predictor_loader: Callable[[], Any], ego_offset_m: float | None = None,
                    sim: SimConfig | None = None, overlay: bool | None = None) -> Callable[[], Planner]:
    """A function that builds a fresh planner from ``cfg.planner``.

    The ``planner`` node is a ``_partial_`` ``_target_``; the runtime arguments it takes among
    ``predictor`` (loaded once, lazily, by ``predictor_loader``) and ``features`` (``data.features``)
    are passed in. Planners without a ``predictor`` argument (MB+CP) never load a checkpoint.
    ``ego_offset_m`` (the simulator's ``ego_box_offset_m``), when given, replaces the planner's
    ``optim.ilqr.costs.ego_offset_m`` so its collision footprint sits where the simulator's ego box is.
    A ``planner.guard`` node (:class:`~mind.planning.safety.EmergencyBrakeConfig`) wraps the planner
    in the emergency braking guard when enabled (its ego box offset set the same way). ``sim``, when
    given, sets the planner's actuation bounds (``bridge.max_jerk_mps3`` / ``max_steer_rate_radps``)
    and the guard's jerk bound to the simulator's. ``overlay``, when given, sets ``bridge.overlay``
    (the drawing data of each plan: only a rendered episode needs it).
    """
    node, guard = split_planner_guard(cfg)
    if guard is not None and ego_offset_m is not None:
        guard = replace(guard, ego_offset_m=float(ego_offset_m))
    if guard is not None and sim is not None:
        guard = replace(guard, max_jerk_mps3=float(sim.max_jerk_mps3))
    overrides: dict[str, Any] = {}
    if ego_offset_m is not None and OmegaConf.select(node, "optim.ilqr.costs") is not None:
        overrides["optim"] = {"ilqr": {"costs": {"ego_offset_m": float(ego_offset_m)}}}
    if OmegaConf.select(node, "bridge") is not None:
        bridge: dict[str, Any] = {}
        if sim is not None:
            bridge.update(max_jerk_mps3=float(sim.max_jerk_mps3), max_steer_rate_radps=float(sim.max_steer_rate_radps))
        if overlay is not None:
            bridge["overlay"] = bool(overlay)
        if bridge:
            overrides["bridge"] = bridge
    part = instantiate(node, **overrides)
    if not isinstance(part, functools.partial):
        raise ValueError("planner: the planner config must set `_partial_: true` (it needs runtime arguments)")
    params = inspect.signature(part.func).parameters
    kwargs: dict[str, Any] = {}
    if "predictor" in params and "predictor" not in part.keywords:
        kwargs["predictor"] = predictor_loader()
    if "features" in params and "features" not in part.keywords:
        kwargs["features"] = instantiate(cfg.data.features)
    if guard is not None:
        return lambda: EmergencyBrakeGuard(part(**kwargs), guard)
    return lambda: part(**kwargs)


def _predictor_loader(cfg: DictConfig) -> Callable[[], Any]:
    @functools.cache
    def load() -> Any:
        predictor = instantiate(cfg.predictor)
        if isinstance(predictor, torch.nn.Module):
            predictor.eval()
        return predictor

    return load


# ------------------------------------------------------------------------------------------------
# running
# ------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class EpisodeOutcome:
    """A simulated episode with its metrics and stage timings."""

    spec: EpisodeSpec
    scenario: Scenario
    episode: Episode
    metrics: dict[str, float]
    stage_s: dict[str, list[float]]

    def record(self) -> EpisodeRecord:
        return EpisodeRecord(self.spec, self.scenario.scenario_id, dict(self.metrics),
                             {k: [float(v) for v in vals] for k, vals in self.stage_s.items()},
                             [float(v) for v in self.episode.plan_latency_s])


@dataclass(frozen=True)
class EpisodeRecord:
    """What a finished episode leaves for its job's summary: its spec, scenario id, driving metrics,
    stage times (s) and planning latencies (s). One JSON line each in ``episodes.partial.jsonl``
    (:class:`EpisodeLog`), so a killed job resumes after its last finished episode."""

    spec: EpisodeSpec
    scenario_id: str
    metrics: dict[str, float]
    stage_s: dict[str, list[float]]
    plan_latency_s: list[float]

    def to_json(self) -> dict[str, Any]:
        spec = {"source": self.spec.source, "scenario_id": self.spec.scenario_id, "seed": int(self.spec.seed),
                "kind": self.spec.kind.value}
        return {"spec": spec, "scenario_id": self.scenario_id, "metrics": self.metrics, "stage_s": self.stage_s,
                "plan_latency_s": self.plan_latency_s}

    @staticmethod
    def from_json(data: Mapping[str, Any]) -> EpisodeRecord:
        s = data["spec"]
        spec = EpisodeSpec(str(s["source"]), s["scenario_id"], int(s["seed"]), ScenarioKind(s["kind"]))
        return EpisodeRecord(spec, str(data["scenario_id"]), {k: float(v) for k, v in data["metrics"].items()},
                             {k: [float(x) for x in v] for k, v in data["stage_s"].items()},
                             [float(x) for x in data["plan_latency_s"]])


def read_episode_lines(lines: Sequence[str]) -> list[EpisodeRecord]:
    """The episode records of an episode log's lines after its header, up to the first line that does
    not parse (one cut by a kill)."""
    done = []
    for line in lines:
        try:
            done.append(EpisodeRecord.from_json(json.loads(line)))
        except (ValueError, KeyError, TypeError):
            break
    return done


class EpisodeLog:
    """The finished episodes of a job, one JSON line each, appended (and flushed to disk) as each
    episode ends. The first line holds a fingerprint of the job (:func:`job_fingerprint`: its resolved
    config, code and predictor checkpoint); a log with another fingerprint, or one whose episodes do not match the job's list
    in order, is started afresh."""

    def __init__(self, path: Path, fingerprint: str) -> None:
        self.path, self.fingerprint = Path(path), fingerprint

    def load(self, episodes: list[EpisodeSpec]) -> list[EpisodeRecord]:
        """The leading episodes of ``episodes`` already finished (empty when there is no usable log)."""
        if not self.path.is_file():
            return []
        lines = self.path.read_text().splitlines()
        try:
            head = json.loads(lines[0]) if lines else {}
            if head.get("fingerprint") != self.fingerprint:
                log.warning("%s: written by another config, code or checkpoint; the episodes run again", self.path)
                return []
            done = read_episode_lines(lines[1:])  # a line cut by the kill: that episode runs again
        except (ValueError, KeyError, TypeError, AttributeError) as err:
            log.warning("%s: unreadable (%s); the episodes run again", self.path, err)
            return []
        done = done[: len(episodes)]
        if any(r.spec != e for r, e in zip(done, episodes)):
            log.warning("%s: its episodes are not this job's; they run again", self.path)
            return []
        return done

    def start(self, done: list[EpisodeRecord]) -> None:
        """Rewrite the log with its header and ``done`` (drops a line cut by a kill)."""
        lines = [json.dumps({"fingerprint": self.fingerprint}), *(json.dumps(r.to_json()) for r in done)]
        atomic_write_text(self.path, "\n".join(lines) + "\n")

    def append(self, record: EpisodeRecord) -> None:
        with self.path.open("a") as f:
            f.write(json.dumps(record.to_json()) + "\n")
            f.flush()
            os.fsync(f.fileno())


def job_fingerprint(cfg: DictConfig) -> str:
    """Hash of what decides a closed-loop job's episodes: its resolved config, the code
    (:func:`~mind.report.records.code_fingerprint`: uncommitted edits count, commits of results,
    checkpoints or docs do not) and the predictor checkpoint's contents."""
    container = OmegaConf.to_container(cfg, resolve=True)
    container.pop("hydra", None)
    return config_hash({"config": container, **run_inputs(cfg)})


def simulate(spec: EpisodeSpec, scenario: Scenario, planner: Planner, suite: SimSuite, progress: bool = False,
             keep_overlays: bool = False) -> EpisodeOutcome:
    """Run one episode with a fresh planner state and score it."""
    sim_cfg, agents_cfg = suite.for_scenario(scenario.scenario_id)
    rec = StageRecorder(planner)
    rec.reset()
    episode = run_episode(scenario, rec, sim_cfg, agents_cfg, seed=spec.seed, progress=progress,
                          keep_overlays=keep_overlays)
    metrics = episode_metrics(episode, suite.metrics).as_dict()
    return EpisodeOutcome(spec, scenario, episode, metrics, rec.stage_s)


#: The job's finished episodes, one JSON line each (:class:`EpisodeLog`); removed when the job completes.
EPISODE_LOG: Final[str] = "episodes.partial.jsonl"
#: Per-episode means that get a bootstrap interval (``sim/<name>_ci95_lo`` / ``_hi``).
INTERVAL_MEANS: Final[tuple[str, ...]] = ("avg_speed_mps", "rms_acc_mps2", "max_abs_acc_mps2")


def summarise(outcomes: Sequence[EpisodeRecord], collision_penalty: float) -> dict[str, float]:
    """Mean of every driving metric over the episodes as ``sim/<name>``, plus ``sim/collisions``
    (share of episodes with a collision), 95 % intervals ``sim/<name>_ci95_lo`` / ``_hi`` of the
    collision shares (Wilson) and of :data:`INTERVAL_MEANS` (bootstrap), median stage times
    ``sim/<stage>_ms`` and ``sim/score`` = avgSpd - ``collision_penalty`` × collision share - rmsAcc
    (``task.score_collision_penalty``, the objective every tuning study maximises)."""
    keys = outcomes[0].metrics.keys()
    out: dict[str, float] = {}
    for k in keys:
        vals = np.array([o.metrics[k] for o in outcomes], dtype=np.float64)
        finite = vals[np.isfinite(vals)]
        out[f"sim/{k}"] = float(finite.mean()) if len(finite) else math.nan
    out["sim/collisions"] = float(np.mean([bool(o.metrics["collision"]) for o in outcomes]))
    # 95 % intervals: Wilson for the shares, percentile bootstrap for the means (mind.metrics.intervals)
    for key, share in (("collisions", "collision"), ("at_fault_collision", "at_fault_collision")):
        k = sum(bool(o.metrics[share]) for o in outcomes)
        out[f"sim/{key}_ci95_lo"], out[f"sim/{key}_ci95_hi"] = wilson_interval(k, len(outcomes))
    for key in INTERVAL_MEANS:
        vals = np.array([o.metrics[key] for o in outcomes], dtype=np.float64)
        out[f"sim/{key}_ci95_lo"], out[f"sim/{key}_ci95_hi"] = bootstrap_mean_interval(vals)
    for stage in STAGES:
        vals = np.concatenate([np.asarray(o.stage_s.get(stage, []), dtype=np.float64) for o in outcomes])
        out[f"sim/{stage}_ms"] = float(np.median(vals) * 1e3) if len(vals) else math.nan
    lat = np.concatenate([np.asarray(o.plan_latency_s, dtype=np.float64) for o in outcomes])
    out["sim/latency_median_s"] = float(np.median(lat)) if len(lat) else math.nan
    out["sim/latency_p95_s"] = float(np.percentile(lat, 95)) if len(lat) else math.nan
    out["sim/num_episodes"] = float(len(outcomes))
    out["sim/score"] = (out["sim/avg_speed_mps"] - collision_penalty * out["sim/collisions"]
                        - out["sim/rms_acc_mps2"])
    return out


def episode_table(outcomes: Sequence[EpisodeRecord]) -> pd.DataFrame:
    """One row per episode: ``scenario_id``, ``seed``, ``source``, ``kind`` and its driving metrics."""
    rows = [{"scenario_id": o.scenario_id, "seed": o.spec.seed, "source": o.spec.source,
             "kind": o.spec.kind.value, **o.metrics} for o in outcomes]
    return pd.DataFrame(rows)


def render_outcome(outcome: EpisodeOutcome, out_dir: Path, suite: SimSuite) -> list[Path]:
    """``episode.gif`` and ``speed_accel.png`` of an outcome (needs its plan overlays)."""
    from mind.viz.episode import plot_speed_accel, render_episode_gif

    out_dir.mkdir(parents=True, exist_ok=True)
    gif = render_episode_gif(outcome.episode, outcome.scenario.map, out_dir / "episode.gif")
    png = plot_speed_accel(outcome.episode, out_dir / "speed_accel.png", suite.metrics.comfort)
    return [gif, png]


def run_study(cfg: DictConfig, out_dir: Path, predictor: Any | None = None) -> dict[str, Any]:
    """Run the job described by ``cfg`` (module docstring); returns the metrics dict.

    Args:
        cfg: the composed ``evaluate.yaml`` config with ``task=closed_loop``.
        out_dir: where renders go.
        predictor: an already loaded predictor (skips ``cfg.predictor``).
    """
    torch.manual_seed(int(cfg.seed))
    threads = cfg.task.get("num_threads")
    if threads:
        torch.set_num_threads(int(threads))
    study = resolve_study(cfg)
    loader = (lambda: predictor) if predictor is not None else _predictor_loader(cfg)
    suites = {name: instantiate(cfg.sim[name]) for name in ("av2", "synthetic")}
    render = bool(cfg.get("render", False))
    root = cfg.data.get("root")
    episodes_log = EpisodeLog(out_dir / EPISODE_LOG, job_fingerprint(cfg))
    records = episodes_log.load(list(study.episodes))
    if records:
        log.info("resuming after %d of %d finished episodes (%s)", len(records), len(study.episodes), episodes_log.path)
    episodes_log.start(records)
    planners: dict[str, Planner] = {}  # one per simulation suite: its ego footprint offset
    for i, spec in enumerate(study.episodes):  # episodes are independent closed loops
        if i < len(records):
            continue
        scenario = load_episode_scenario(spec, root)
        suite = suites[spec.source]
        if spec.source not in planners:
            planners[spec.source] = planner_factory(cfg, loader, suite.config.ego_box_offset_m, suite.config,
                                                    overlay=render)()
        planner = planners[spec.source]
        keep = render and i == 0
        outcome = simulate(spec, scenario, planner, suite, progress=bool(cfg.task.get("progress", False)), keep_overlays=keep)
        records.append(outcome.record())
        episodes_log.append(records[-1])
        m = outcome.metrics
        log.info("%s %s (%s): avgSpd %.2f, maxAbsAcc %.2f, rmsAcc %.2f, collision %s, median plan %.0f ms",
                 cfg.planner.get("name"), scenario.scenario_id, spec.source, m["avg_speed_mps"], m["max_abs_acc_mps2"],
                 m["rms_acc_mps2"], bool(m["collision"]), 1e3 * m["latency_median_s"])
        if keep:
            render_outcome(outcome, out_dir, suite)
    atomic_write_text(out_dir / "episodes.csv", episode_table(records).to_csv(index=False))
    metrics: dict[str, Any] = summarise(records, float(cfg.task.score_collision_penalty))
    metrics["scenario"] = study.label
    metrics["planner"] = str(cfg.planner.get("name"))
    metrics["source"] = study.episodes[0].source
    metrics["scenario_ids"] = [r.scenario_id for r in records]
    episodes_log.path.unlink(missing_ok=True)  # the job is complete: episodes.csv and metrics hold it all
    return metrics


def run(cfg: DictConfig, out_dir: Path) -> dict[str, Any]:
    """Task entry point for :func:`mind.tasks.runner.run_task` (``task.runner``)."""
    return run_study(cfg, Path(out_dir))


# ------------------------------------------------------------------------------------------------
# the demo
# ------------------------------------------------------------------------------------------------


def compose_closed_loop(overrides: list[str], output_dir: str | Path | None = None) -> DictConfig:
    """``evaluate.yaml`` composed with ``task=closed_loop`` and ``overrides`` outside a Hydra app
    (``paths.root_dir`` is this checkout, ``paths.output_dir`` is ``output_dir`` or the cwd), resolved."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    if GlobalHydra.instance().is_initialized():
        GlobalHydra.instance().clear()
    with initialize_config_dir(version_base="1.3", config_dir=str(CONF_DIR), job_name="closed_loop"):
        paths = [f"paths.root_dir={REPO_ROOT}", f"paths.output_dir={Path(output_dir or Path.cwd()).resolve()}"]
        cfg = compose(config_name="evaluate", overrides=["task=closed_loop", *paths, *overrides])
    OmegaConf.resolve(cfg)
    return cfg


def run_demo_episode(ckpt_path: str | Path, out_dir: str | Path, seed: int = 0,
                     overrides: tuple[str, ...] = ()) -> dict[str, Any]:
    """One closed-loop MIND episode on a synthetic intersection, rendered into ``out_dir``.

    Writes ``episode.gif``, ``speed_accel.png`` and ``metrics.json`` into ``out_dir``.

    Args:
        ckpt_path: the scene-predictor checkpoint (the planners' ``checkpoints/mind_planner.ckpt``).
        out_dir: output folder (created).
        seed: synthetic scenario seed.
        overrides: extra Hydra overrides (e.g. ``("sim.synthetic.config.episode_length_s=7.0",)``).
    Returns:
        The metrics dict.
    Raises:
        FileNotFoundError: the checkpoint does not exist.
    """
    from mind.report.records import atomic_write_json

    ckpt = Path(ckpt_path)
    if not ckpt.is_file():
        raise FileNotFoundError(f"checkpoint {ckpt} does not exist (train it or pass another ckpt_path)")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    cfg = compose_closed_loop(
        ["planner=aime", "data=synthetic", f"scenario={int(seed)}", "render=true", f"ckpt_path={ckpt.resolve()}", *overrides],
        output_dir=out,
    )
    metrics = run_study(cfg, out)
    atomic_write_json(out / "metrics.json", metrics)
    return metrics
