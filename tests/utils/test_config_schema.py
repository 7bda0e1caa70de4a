"""Settings dataclasses as Hydra nodes (mind/utils/config_schema.py): the node of a dataclass, the
``schema`` group in a composition, command-line overrides of fields that no YAML states."""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from hydra.errors import ConfigCompositionException
from hydra.utils import instantiate
from omegaconf import MISSING, OmegaConf

from mind.tree.config import BranchRule, TreeConfig
from mind.utils.config_schema import SchemaSource, compose_file, resolve_dataclass, schema_node

REPO = Path(__file__).resolve().parents[2]
CONF = REPO / "conf"


class Colour(str, enum.Enum):
    RED = "red"


@dataclass(frozen=True)
class Inner:
    gain: float = 2.0


@dataclass(frozen=True)
class Outer:
    name: str
    colour: Colour = Colour.RED
    sizes: tuple[int, ...] = (1, 2)
    inner: Inner = field(default_factory=lambda: Inner(gain=3.0))
    limit: float | None = None


@dataclass(frozen=True)
class Odd:
    where: object = field(default_factory=object)


def test_schema_node_holds_every_field_at_its_default() -> None:
    node = schema_node(Outer)
    assert node == {
        "_target_": f"{__name__}.Outer",
        "name": MISSING,  # no default: Hydra's mandatory value
        "colour": "red",
        "sizes": [1, 2],
        "inner": {"_target_": f"{__name__}.Inner", "gain": 3.0},  # the factory's instance, not Inner()
        "limit": None,
    }


def test_a_default_without_a_config_form_names_its_field() -> None:
    with pytest.raises(TypeError, match="Odd.where"):
        schema_node(Odd)


def test_resolve_dataclass_names_what_is_wrong() -> None:
    assert resolve_dataclass("mind.tree.config.TreeConfig") is TreeConfig
    with pytest.raises(ValueError, match="cannot import"):
        resolve_dataclass("mind.tree.config.NoSuchConfig")
    with pytest.raises(ValueError, match="not a dataclass"):
        resolve_dataclass("mind.tree.config.tree_preset")
    with pytest.raises(ValueError, match="dotted path"):
        resolve_dataclass("TreeConfig")


def test_the_source_answers_only_for_the_schema_group() -> None:
    source = SchemaSource(provider="test", path="mind-schema://")
    assert source.is_group("schema") and not source.is_group("planner")
    assert source.is_config("schema/mind.tree.config.TreeConfig")
    assert not source.is_config("planner/aime") and not source.is_config("schema")
    loaded = source.load_config("schema/mind.tree.config.TreeConfig.yaml").config
    assert instantiate(loaded) == TreeConfig()


def _evaluate(*overrides: str):
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose(config_name="evaluate", overrides=[f"paths.root_dir={REPO}", "paths.output_dir=/tmp", *overrides])


def test_a_field_no_yaml_states_is_in_the_composed_config_and_overridable() -> None:
    cfg = _evaluate("planner=aime", "planner.tree.beta=5.0", "planner.tree.check_stride_steps=4")
    tree = instantiate(cfg.planner.tree)
    assert tree.beta == 5.0 and tree.check_stride_steps == 4 and tree.branching is BranchRule.UNCERTAINTY
    # the paper's setting: no branch cap (the branch-cap ablation states its own); MIND's tuned tree
    # knobs are the closed-loop layer's (planner/tree_closed_loop/aime.yaml), the rest the dataclass's
    tuned = OmegaConf.load(CONF / "planner" / "tree_closed_loop" / "aime.yaml")
    assert tree.max_branch_nodes is None and tree.delta_rad == tuned.delta_rad
    assert tree.check_stride_steps == 4 and tree.prob_floor == TreeConfig().prob_floor
    stated = OmegaConf.load(CONF / "planner" / "aime_cap.yaml").tree
    assert instantiate(_evaluate("planner=aime_cap").planner.tree).max_branch_nodes == stated.max_branch_nodes


def test_a_misspelt_key_still_fails_at_composition() -> None:
    with pytest.raises(ConfigCompositionException, match="planner.tree.betta"):
        _evaluate("planner=aime", "planner.tree.betta=5.0")


def test_compose_file_takes_overrides_and_names_the_file() -> None:
    path = CONF / "planner" / "tree" / "ss.yaml"
    assert instantiate(compose_file(path, ["max_depth=2"])).max_depth == 2
    with pytest.raises(ValueError, match="ss.yaml"):
        compose_file(path, ["no_such_key=1"])
    with pytest.raises(FileNotFoundError):
        compose_file(path.with_name("missing.yaml"))
