"""The README's recipe for a planner variant, followed once: its config files and one registry line.

The variant (MIND with its own, shallower scenario-tree preset) lives in a tmp config dir added to
Hydra's search path, as a user's own configs would; nothing of conf/ or of the code is edited. It
must compose, instantiate, plan a closed-loop cycle, and appear under its labels in Table III, in
Table II and in Fig. 9.
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib.figure
import numpy as np
import pytest
import torch
from hydra.utils import instantiate
from omegaconf import OmegaConf

from mind.data.features import FeatureConfig
from mind.data.synthetic import generate_scenario
from mind.model.network import NetworkConfig, ScenePredictor
from mind.report.labels import PLANNERS, PlannerLabels
from mind.report.table_spec import load_table_spec
from mind.report.tables import write_table
from mind.sim.agent_config import AgentsConfig
from mind.sim.env import SimConfig, SimEnv
from mind.tasks.closed_loop import compose_closed_loop, planner_factory
from mind.tree import build_tree, root_observation_from_scenario
from mind.viz.trees import TreeFigureStyle, render_fig9

NAME = "aime_recipe"
# step 1: conf/planner/<name>.yaml, extending an existing planner by what differs
PLANNER_YAML = f"""
defaults:
  - aime
  - override tree: {NAME}
  # the tree as its file states it (planner=aime's closed-loop tree knobs would apply on top)
  - override tree_closed_loop@tree: none
  - _self_

name: {NAME}
"""
# step 2 (a variant with its own scenario tree): conf/planner/tree/<name>.yaml, extending a preset
TREE_YAML = f"""
defaults:
  - aime
  - _self_

name: {NAME}
max_depth: 2
"""
# step 3: one line in mind/report/labels.py
LABELS = PlannerLabels(planner="MIND (recipe)", tree="AIME (recipe)")


@pytest.fixture
def variant(tmp_path: Path, monkeypatch) -> list[str]:
    """The variant's files in a config dir of its own and its registry line; the overrides that select it."""
    conf = tmp_path / "my_conf"
    (conf / "planner" / "tree").mkdir(parents=True)
    (conf / "planner" / f"{NAME}.yaml").write_text(PLANNER_YAML)
    (conf / "planner" / "tree" / f"{NAME}.yaml").write_text(TREE_YAML)
    monkeypatch.setitem(PLANNERS, NAME, LABELS)
    return [f"hydra.searchpath=[file://{conf}]", f"planner={NAME}"]


def test_the_variant_composes_instantiates_and_plans_a_cycle(variant: list[str]) -> None:
    cfg = compose_closed_loop([*variant, "predictor=constant_velocity", "planner.optim.ilqr.solver.max_iterations=3"])
    base = compose_closed_loop(["planner=aime", "predictor=constant_velocity"])
    assert cfg.planner.name == NAME and cfg.planner.tree.name == NAME and cfg.planner.tree.max_depth == 2
    # everything it does not state is the planner it extends
    mine, theirs = OmegaConf.to_container(cfg.planner), OmegaConf.to_container(base.planner)
    for node in (mine, theirs):
        node.pop("name"), node["tree"].pop("name")
        for key in ("max_depth", "beta", "delta_rad"):  # the variant's tree: its preset's values
            node["tree"].pop(key)
        node["optim"]["ilqr"]["solver"].pop("max_iterations")
    assert mine == theirs
    planner = planner_factory(cfg, lambda: instantiate(cfg.predictor), ego_offset_m=0.0)()
    env = SimEnv(generate_scenario("intersection", 3), SimConfig(ego_box_offset_m=0.0), AgentsConfig())
    out = planner.plan(env.observe(env.reset()))
    assert out.control.shape == (2,) and np.all(np.isfinite(out.control))


def _sweep_with(root: Path, planner: str, overrides: list[str], metrics: dict) -> Path:
    job = root / ",".join(overrides)
    (job / ".hydra").mkdir(parents=True)
    (job / ".hydra" / "overrides.yaml").write_text(OmegaConf.to_yaml([*overrides, f"planner={planner}"]))
    (job / "metrics.json").write_text(json.dumps(metrics))
    (job / "record.json").write_text(json.dumps({"status": "complete", "metrics": metrics}))
    return root


def test_the_variant_gets_its_labels_in_the_tables(variant: list[str], tmp_path: Path) -> None:
    sweep3 = _sweep_with(tmp_path / "t3", NAME, ["scenario=suite"], {"sim": {"avg_speed_mps": 7.0}})
    md3 = write_table(load_table_spec("table3_ablations"), sweep3, tmp_path / "out").markdown.read_text()
    assert "| Synthetic suite | MIND (recipe) | 7.00 |" in md3
    main = write_table(load_table_spec("table3"), sweep3, tmp_path / "out").markdown.read_text()
    assert "MIND (recipe)" not in main  # the main rows are the paper's planners only
    sweep2 = _sweep_with(tmp_path / "t2", NAME, ["data.kind=street"], {"tree": {"num_leaves": 12.0}})
    md2 = write_table(load_table_spec("table2"), sweep2, tmp_path / "out").markdown.read_text()
    assert "| Street | AIME (recipe) |" in md2


def test_the_variant_gets_its_label_in_fig9(variant: list[str], tmp_path: Path, monkeypatch) -> None:
    cfg = compose_closed_loop([*variant, "predictor=constant_velocity"])
    tree_cfg = instantiate(cfg.planner.tree)
    torch.manual_seed(0)
    net = ScenePredictor(NetworkConfig(d_model=16, d_edge=8, num_heads=2, num_fusion_layers=1, d_ffn=32,
                                       num_neighbors=0, num_modes=3, agent_channels=(8, 16), lane_hidden=16)).eval()
    scenario = generate_scenario("intersection", 3)
    tree = build_tree(net, root_observation_from_scenario(scenario, FeatureConfig(max_agents=16, max_lanes=64)),
                      tree_cfg).tree
    titles: list[str] = []
    save = matplotlib.figure.Figure.savefig

    def record_titles(fig, *args, **kwargs):
        titles.extend(ax.get_title() for ax in fig.axes)
        return save(fig, *args, **kwargs)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", record_titles)
    render_fig9(scenario, {tree_cfg.name: tree}, tmp_path / "fig9.png", style=TreeFigureStyle(panel_in=2.0, dpi=40))
    assert titles and all(t.startswith("AIME (recipe): ") for t in titles)
