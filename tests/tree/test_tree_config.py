"""conf/planner/tree/*.yaml compose, instantiate into TreeConfig, take overrides, reject bad values."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from hydra.errors import InstantiationException
from hydra.utils import instantiate

from mind.tree.config import BranchRule, TreeConfig, tree_preset

CONF = Path(__file__).resolve().parents[2] / "conf"


def tree_cfg(name: str, overrides: list[str] | None = None) -> TreeConfig:
    with initialize_config_dir(config_dir=str(CONF / "planner" / "tree"), version_base="1.3"):
        return instantiate(compose(config_name=name, overrides=overrides or []))


@pytest.mark.parametrize(
    ("name", "rule"), [("aime", BranchRule.UNCERTAINTY), ("ss", BranchRule.NONE), ("bf_srch", BranchRule.FIXED)]
)
def test_each_preset_composes_into_its_branching_rule(name, rule):
    cfg = tree_cfg(name)
    assert isinstance(cfg, TreeConfig)
    assert cfg.name == name and cfg.branching is rule
    assert cfg == tree_preset(name)
    assert math.isclose(cfg.delta_rad, math.pi / 6)  # Table II compares the trees at one delta


def test_tree_preset_takes_overrides_and_names_a_missing_preset():
    cfg = tree_preset("ss", horizon_steps=30)
    assert cfg.horizon_steps == 30 and cfg.branching is BranchRule.NONE
    with pytest.raises(ValueError, match="tree.horizon_steps"):
        tree_preset("ss", horizon_steps=0)
    with pytest.raises(ValueError, match=r"(?s)'sideways'.*available.*aime"):
        tree_preset("sideways")


def test_command_line_overrides():
    cfg = tree_cfg("aime", ["beta=5.0", "max_depth=3", "route_deviation_m=null", "branching=fixed"])
    assert cfg.beta == 5.0 and cfg.max_depth == 3 and cfg.route_deviation_m is None
    assert cfg.branching is BranchRule.FIXED


@pytest.mark.parametrize(
    ("override", "key"),
    [
        ("beta=0.5", "tree.beta"),
        ("max_depth=0", "tree.max_depth"),
        ("prob_floor=1.5", "tree.prob_floor"),
        ("branching=sideways", "tree.branching"),
        ("chunk_size=0", "tree.chunk_size"),
        ("delta_rad=-1", "tree.delta_rad"),
        # wrong types are named before any range check compares them
        ("beta=abc", "tree.beta"),
        ("route_deviation_m=far", "tree.route_deviation_m"),
        ("max_depth=2.5", "tree.max_depth"),
        ("dt_s=true", "tree.dt_s"),
    ],
)
def test_bad_values_name_the_key(override, key):
    with pytest.raises((ValueError, InstantiationException), match=key):
        tree_cfg("aime", [override])


def test_planner_drafts_compose_the_tree_group():
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose(overrides=["+planner=aime"])
    tree = instantiate(cfg.planner.tree)
    assert tree.name == "aime" and tree.horizon_steps == 50


def test_canonical_ignores_settings_the_branching_rule_does_not_read() -> None:
    from dataclasses import replace

    from mind.tree.config import TreeConfig

    bf = TreeConfig(name="bf_srch", branching="fixed", branch_interval_steps=10, max_depth=5)
    assert replace(bf, beta=4.0).canonical() == bf.canonical()
    assert replace(bf, branch_interval_steps=5).canonical() != bf.canonical()
    aime = TreeConfig()
    assert replace(aime, branch_interval_steps=3).canonical() == aime.canonical()
    assert replace(aime, beta=4.0).canonical() != aime.canonical()
    ss = TreeConfig(name="ss", branching="none")
    assert replace(ss, beta=2.0, branch_interval_steps=7).canonical() == ss.canonical()
