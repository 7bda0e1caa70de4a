"""What a planner's scenario trees knew of the agent its ego hit: closed-loop failure analysis.

    python -m mind.tasks.collision_coverage planner=aime scenario=tune_slow task.num_episodes=80 \\
        [--reference nn_cp] [--seconds 3] [--every 5] [--radius 2] [--out DIR]

Runs the episodes of a closed-loop job (the overrides are those of ``evaluate.py task=closed_loop``)
and, for every episode with a collision, takes the first agent whose box overlaps the ego's
(:func:`first_contact`, the same boxes as the collision metric). For the cycles of the last
``--seconds`` before the contact (one in ``--every``) it scores the scenario tree the planner built
at that cycle against what that agent then did up to the contact (:func:`tree_coverage`): the
lowest ADE over the tree's leaves, the probability-weighted ADE, the probability of the leaves whose
position at the contact lies within ``--radius`` metres of the agent's, the number of leaves and of
policies, and the lowest ADE and that probability within the sub-tree of the policy the planner
executed (its probabilities conditioned on that policy: the futures its plan hedged against).

With ``--reference`` a second planner (another ``planner=`` config, e.g. ``nn_cp``, the single-shot
tree of the same network) plans on the very same observations, without driving, and its trees are
scored the same way, so a planner's trees are compared on the situations in which it failed.

Writes ``collisions.csv`` (one row per scored cycle), ``episodes.csv`` (one row per episode: seed,
collision, hit agent) and ``summary.md`` (means over the scored cycles, per planner) into ``--out``
(default ``results/analysis/collisions_<planner>_<scenario>``). Run it on tuning seeds: a setting
chosen from what it shows on a reported episode is chosen on a test episode.
"""

from __future__ import annotations

import argparse
import logging
import math
import sys
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import torch
from hydra.utils import instantiate
from tqdm import tqdm

from mind.core.geometry import from_frame
from mind.core.interfaces import Observation, PlanOutput
from mind.metrics.driving import ego_box_overlaps
from mind.report.dashboard import markdown_table
from mind.report.records import GitInfo, atomic_write_text, git_info
from mind.sim.runner import Episode
from mind.tasks.closed_loop import (
    _predictor_loader,
    compose_closed_loop,
    load_episode_scenario,
    planner_factory,
    resolve_study,
    simulate,
)
from mind.tree.scenario_tree import ScenarioTree

log = logging.getLogger(__name__)

#: the columns of ``collisions.csv`` that :func:`summarise` averages
COVERAGE_FIELDS = ("min_ade_m", "prob_ade_m", "prob_within", "leaves", "policies", "executed_min_ade_m",
                   "executed_prob_within")


@dataclass(frozen=True)
class Contact:
    """The first ego contact of an episode: the agent's row in ``Episode`` tracks and the step."""

    track: int
    step: int


@dataclass(frozen=True)
class Coverage:
    """How a scenario tree covered one agent's path (:func:`tree_coverage`).

    Attributes:
        min_ade_m: lowest average displacement over the leaves (m).
        prob_ade_m: probability-weighted average displacement over the leaves (m).
        prob_within: probability of the leaves that end within the radius of the path's last point.
        leaves: number of leaves.
    """

    min_ade_m: float
    prob_ade_m: float
    prob_within: float
    leaves: int


def first_contact(episode: Episode) -> Contact | None:
    """The first step at which an agent's box overlaps the ego's, and that agent (the lowest row
    among several at that step); ``None`` without a contact. The collision metric's test
    (:func:`mind.metrics.driving.ego_box_overlaps`)."""
    overlap = ego_box_overlaps(episode.ego_states, episode.box_sizes[episode.ego_index], episode.ego_box_offset_m,
                               episode.agent_positions, episode.agent_headings, episode.agent_valid,
                               episode.box_sizes)
    overlap[episode.ego_index] = False
    rows, steps = np.nonzero(overlap)
    if not len(steps):
        return None
    first = steps == steps.min()
    return Contact(track=int(rows[first].min()), step=int(steps.min()))


def tree_coverage(tree: ScenarioTree, track_row: int, path_xy: np.ndarray, radius_m: float) -> Coverage | None:
    """Score ``tree``'s leaves against one agent's path.

    Args:
        tree: a scenario tree (root scene frame).
        track_row: the agent's row in the scenario's tracks (``tree.agent_track_index``).
        path_xy: float ``[T, 2]`` map-frame positions at the tree's steps ``1 .. T`` (0.1 s after
            the planning time on); only the first ``min(T, tree.horizon_steps)`` are scored.
        radius_m: distance at the last scored step within which a leaf counts as covering the path.
    Returns:
        :class:`Coverage`, or ``None`` when the agent is not in the tree or no step is scored.
    """
    col = np.flatnonzero(tree.agent_track_index == track_row)
    n = min(len(path_xy), tree.horizon_steps)
    if not len(col) or n < 1:
        return None
    traj = tree.trajectories(covariances=False)
    prob = tree.prob[traj.nodes]
    prob = prob / prob.sum()
    means = from_frame(traj.means[:, col[0], :n], tree.origin)  # root scene frame -> map [L, n, 2]
    err = np.linalg.norm(means - np.asarray(path_xy, dtype=np.float64)[None, :n], axis=-1)  # [L, n]
    ade = err.mean(axis=1)
    return Coverage(min_ade_m=float(ade.min()), prob_ade_m=float(prob @ ade),
                    prob_within=float(prob[err[:, -1] <= radius_m].sum()), leaves=len(prob))


def _last_cycle(planner: object) -> tuple[ScenarioTree, int | None] | None:
    """The scenario tree of a planner's last cycle (``.last``, which wrappers such as the emergency
    guard forward) and the index of the policy it executed (``None`` when it does not say)."""
    last = getattr(planner, "last", None)
    if last is None or getattr(last, "tree", None) is None:
        return None
    selection = getattr(last, "selection", None)
    return last.tree, None if selection is None else int(selection.best_tree)


class TreeKeeper:
    """Drives with ``planner`` and keeps each cycle's scenario tree and executed policy, with those of
    ``reference`` (which plans on the same observation without driving) beside them."""

    def __init__(self, planner: object, reference: object | None = None) -> None:
        self.planner, self.reference = planner, reference
        self.trees: list[tuple[ScenarioTree, int | None] | None] = []
        self.reference_trees: list[tuple[ScenarioTree, int | None] | None] = []

    def plan(self, obs: Observation) -> PlanOutput:
        out = self.planner.plan(obs)  # type: ignore[attr-defined]
        cycle = _last_cycle(self.planner)
        if cycle is None:
            raise ValueError(f"{type(self.planner).__name__} keeps no scenario tree of its last cycle (.last.tree)")
        self.trees.append(cycle)
        if self.reference is not None:
            self.reference.plan(obs)  # type: ignore[attr-defined]
            self.reference_trees.append(_last_cycle(self.reference))
        return out

    def reset(self) -> None:
        self.trees, self.reference_trees = [], []
        for p in (self.planner, self.reference):
            if p is not None and hasattr(p, "reset"):
                p.reset()


def episode_rows(episode: Episode, keeper: TreeKeeper, track_ids: Sequence[str], seconds: float, every: int,
                 radius_m: float, names: tuple[str, str | None]) -> tuple[Contact | None, list[dict]]:
    """The contact of one episode and one row per scored cycle and planner (module docstring).
    ``track_ids``: the scenario's track ids (the trees' rows); ``names``: the planner and the reference."""
    contact = first_contact(episode)
    if contact is None:
        return None, []
    row = list(track_ids).index(episode.track_ids[contact.track])
    lookback = int(round(seconds / episode.dt_s))
    # the episode step of each planning cycle (one cycle per simulated step unless the episode says otherwise)
    plan_steps = (np.searchsorted(episode.steps, [p.step for p in episode.plans]) if episode.plans
                  else np.arange(len(keeper.trees)))
    scored = set(range(max(0, contact.step - lookback), contact.step, every))
    rows = []
    for cycle in range(min(len(keeper.trees), len(plan_steps))):
        step = int(plan_steps[cycle])
        if step not in scored:
            continue
        path = episode.agent_positions[contact.track, step + 1: contact.step + 1]
        for name, trees in ((names[0], keeper.trees), (names[1], keeper.reference_trees)):
            if name is None or cycle >= len(trees) or trees[cycle] is None:
                continue
            tree, executed = trees[cycle]
            cov = tree_coverage(tree, row, path, radius_m)
            if cov is None:
                continue
            # the executed policy's own sub-tree (probabilities conditioned on it): what its plan hedged against
            own = None if executed is None else tree_coverage(tree.policy_tree(executed), row, path, radius_m)
            rows.append({"planner": name, "before_contact_s": round((contact.step - step) * episode.dt_s, 3),
                         "cycle": cycle, **asdict(cov), "policies": len(tree.policies()),
                         "executed_min_ade_m": math.nan if own is None else own.min_ade_m,
                         "executed_prob_within": math.nan if own is None else own.prob_within})
    return contact, rows


def summarise(cycles: pd.DataFrame) -> pd.DataFrame:
    """Means of :data:`COVERAGE_FIELDS` per planner over the scored cycles, with their count."""
    if cycles.empty:
        return pd.DataFrame(columns=["planner", "cycles", *COVERAGE_FIELDS])
    out = cycles.groupby("planner", sort=False)[[f for f in COVERAGE_FIELDS if f in cycles]].mean()
    out.insert(0, "cycles", cycles.groupby("planner", sort=False).size())
    return out.reset_index()


def run(overrides: Sequence[str], reference: str | None, seconds: float, every: int, radius_m: float,
        out_dir: Path) -> pd.DataFrame:
    """Run the job's episodes and write the analysis (module docstring); returns the per-cycle rows."""
    git = git_info()  # the checkout as the run starts (its own outputs may land inside it)
    cfg = compose_closed_loop(list(overrides), out_dir)
    threads = cfg.task.get("num_threads")
    if threads:
        torch.set_num_threads(int(threads))
    torch.manual_seed(int(cfg.seed))
    study = resolve_study(cfg)
    loader = _predictor_loader(cfg)
    ref_cfg = None
    if reference is not None:
        kept = [o for o in overrides if not o.startswith("planner")]
        ref_cfg = compose_closed_loop([*kept, f"planner={reference}"], out_dir)
    suites = {name: instantiate(cfg.sim[name]) for name in ("av2", "synthetic")}
    names = (str(cfg.planner.name), None if ref_cfg is None else str(ref_cfg.planner.name))
    keepers: dict[str, TreeKeeper] = {}
    cycles: list[dict] = []
    episodes: list[dict] = []
    for spec in tqdm(study.episodes, desc="episodes", unit="episode", file=sys.stderr):
        scenario = load_episode_scenario(spec, cfg.data.get("root"))
        suite = suites[spec.source]
        if spec.source not in keepers:
            offset, sim = suite.config.ego_box_offset_m, suite.config
            keepers[spec.source] = TreeKeeper(
                planner_factory(cfg, loader, offset, sim)(),
                None if ref_cfg is None else planner_factory(ref_cfg, loader, offset, sim)(),
            )
        keeper = keepers[spec.source]
        outcome = simulate(spec, scenario, keeper, suite)
        contact, rows = episode_rows(outcome.episode, keeper, scenario.tracks.track_ids, seconds, every, radius_m, names)
        episodes.append({"scenario_id": scenario.scenario_id, "seed": spec.seed,
                         "collision": bool(outcome.metrics["collision"]),
                         "hit_track": None if contact is None else str(outcome.episode.track_ids[contact.track]),
                         "hit_type": None if contact is None else int(outcome.episode.object_types[contact.track]),
                         "contact_s": None if contact is None else contact.step * outcome.episode.dt_s})
        cycles += [{"scenario_id": scenario.scenario_id, "seed": spec.seed, **r} for r in rows]
    frame = pd.DataFrame(cycles)
    command = (f"python -m mind.tasks.collision_coverage {' '.join(overrides)}"
               f"{'' if reference is None else f' --reference {reference}'} --seconds {seconds:g} --every {every} "
               f"--radius {radius_m:g}")
    write_analysis(out_dir, frame, pd.DataFrame(episodes), names[0], command, seconds, every, radius_m, git)
    return frame


def write_analysis(out_dir: Path, cycles: pd.DataFrame, episodes: pd.DataFrame, planner: str, command: str,
                   seconds: float, every: int, radius_m: float, git: GitInfo | None = None) -> None:
    """``collisions.csv``, ``episodes.csv`` and ``summary.md`` of an analysis into ``out_dir`` (module
    docstring). ``git``: the checkout the analysis ran from (default: as it is now, before writing)."""
    git = git_info() if git is None else git
    out_dir.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out_dir / "collisions.csv", cycles.to_csv(index=False))
    atomic_write_text(out_dir / "episodes.csv", episodes.to_csv(index=False))
    summary = summarise(cycles).round(2)
    hits = int(episodes["collision"].sum()) if len(episodes) else 0
    lines = [
        f"# What the scenario trees knew of the agent the ego hit: {planner}",
        "",
        f"- command: `{command}`",
        f"- git revision: `{git.revision}`{' (uncommitted changes)' if git.dirty else ''}",
        f"- episodes: {len(episodes)}, with a collision: {hits}",
        f"- scored: the cycles of the last {seconds:g} s before each first contact (one in {every}); per cycle "
        f"the tree's leaves against the hit agent's simulated path up to the contact; prob_within = probability "
        f"of the leaves ending within {radius_m:g} m of the agent at the contact; executed_*: the same within the "
        f"executed policy's sub-tree",
        "",
        markdown_table(summary) if len(summary) else "(no collision)",
        "",
    ]
    atomic_write_text(out_dir / "summary.md", "\n".join(lines))


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m mind.tasks.collision_coverage", description=__doc__.split("\n\n")[0])
    parser.add_argument("overrides", nargs="+", help="evaluate.py task=closed_loop overrides (planner=..., scenario=...)")
    parser.add_argument("--reference", default=None, help="a second planner config to plan on the same observations")
    parser.add_argument("--seconds", type=float, default=3.0, help="how long before the contact to score")
    parser.add_argument("--every", type=int, default=5, help="score one cycle in this many")
    parser.add_argument("--radius", type=float, default=2.0, help="metres at the contact within which a leaf covers")
    parser.add_argument("--out", type=Path, default=None, help="output dir")
    args = parser.parse_args(argv)
    if args.every < 1 or args.seconds <= 0 or args.radius <= 0:
        parser.error("--every must be >= 1 and --seconds, --radius > 0")
    opts = dict(o.split("=", 1) for o in args.overrides if "=" in o)
    out = args.out or Path("results/analysis") / f"collisions_{opts.get('planner', 'planner')}_{opts.get('scenario', 'scenario')}"
    logging.basicConfig(level=logging.WARNING)
    frame = run(args.overrides, args.reference, args.seconds, args.every, args.radius, out.resolve())
    print(summarise(frame).to_string(index=False))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
