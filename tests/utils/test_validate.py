"""Numeric type checks of config values: the message names the key, before any range check runs."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from omegaconf import OmegaConf

from mind.data.features.command_routes import RouteSettings
from mind.data.scenario_kind import KindRule
from mind.data.sources import SyntheticSource
from mind.metrics.driving import ComfortBounds, DrivingMetricsConfig
from mind.model.baselines import ConstantVelocityConfig
from mind.model.lit_module import ScheduleConfig
from mind.model.losses import LossConfig
from mind.model.network import NetworkConfig
from mind.planning.costs.config import CostWeights, KinematicLimits
from mind.planning.dynamics import BicycleConfig
from mind.planning.ilqr.config import FallbackConfig, SolverConfig
from mind.planning.model_based.config import ModelBasedConfig
from mind.planning.planners.bridge import BridgeConfig
from mind.planning.planners.network import InputBudget
from mind.planning.reward import RewardConfig
from mind.planning.safety import EmergencyBrakeConfig
from mind.sim.agent_config import IDMConfig
from mind.sim.env import SimConfig
from mind.sim.route import MatchConfig
from mind.tree.config import TreeConfig
from mind.tree.coverage import ModalityAgentRule
from mind.utils.validate import check_number, check_numeric_fields, numeric_fields
from mind.viz.conditioned import ConditionedStyle
from mind.viz.episode import EpisodeStyle
from mind.viz.scene import SceneStyle
from mind.viz.trees import TreeFigureStyle


@pytest.mark.parametrize(
    ("value", "kwargs", "message"),
    [
        ("abc", {}, r"^cfg\.x: must be a number, got 'abc' \(str\)$"),
        (True, {}, r"^cfg\.x: must be a number, got True \(bool\)$"),
        (None, {}, r"^cfg\.x: must be a number, got None"),
        (2.5, {"integer": True}, r"^cfg\.x: must be an integer, got 2\.5 \(float\)$"),
        ("1", {"integer": True, "optional": True}, r"^cfg\.x: must be an integer or null, got '1'"),
        (0.0, {"gt": 0.0}, r"^cfg\.x: must be > 0\.0, got 0\.0$"),
        (-1, {"ge": 0}, r"^cfg\.x: must be >= 0, got -1$"),
        (1.0, {"lt": 1.0}, r"^cfg\.x: must be < 1\.0, got 1\.0$"),
        (math.inf, {"finite": True}, r"^cfg\.x: must be finite, got inf$"),
    ],
    ids=["str", "bool", "none", "float-for-int", "str-for-optional-int", "gt", "ge", "lt", "finite"],
)
def test_check_number_refuses_with_the_key(value, kwargs, message) -> None:
    with pytest.raises(ValueError, match=message):
        check_number("cfg.x", value, **kwargs)


@pytest.mark.parametrize(
    ("value", "kwargs"),
    [(3, {}), (2.5, {"gt": 0, "le": 2.5}), (np.int64(4), {"integer": True}), (np.float32(0.5), {}), (None, {"optional": True, "gt": 1})],
    ids=["int-as-number", "bounds-inclusive", "numpy-int", "numpy-float", "none-optional"],
)
def test_check_number_accepts(value, kwargs) -> None:
    check_number("cfg.x", value, **kwargs)


@dataclasses.dataclass(frozen=True)
class _Example:
    rate_hz: float = 10.0
    steps: int = 3
    limit_m: float | None = None
    sizes_m: tuple[float, ...] = (1.0, 2.0)
    name: str = "x"
    flag: bool = True


def test_numeric_fields_reads_the_annotations() -> None:
    found = {f.name: (f.integer, f.optional, f.sequence) for f in numeric_fields(_Example)}
    assert found == {
        "rate_hz": (False, False, False),
        "steps": (True, False, False),
        "limit_m": (False, True, False),
        "sizes_m": (False, False, True),
    }


def test_check_numeric_fields_names_the_field_and_item() -> None:
    check_numeric_fields(_Example(sizes_m=OmegaConf.create([1, 2.5])), "ex")  # a ListConfig from Hydra passes
    with pytest.raises(ValueError, match=r"^ex\.steps: must be an integer, got 'two' \(str\)$"):
        check_numeric_fields(_Example(steps="two"), "ex")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"^ex\.sizes_m\[1\]: must be a number, got 'b'"):
        check_numeric_fields(_Example(sizes_m=(1.0, "b")), "ex")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"^ex\.sizes_m: must be a list of numbers, got 'ab'"):
        check_numeric_fields(_Example(sizes_m="ab"), "ex")  # type: ignore[arg-type]


CONFIGS = [
    (TreeConfig, "tree"),
    (KindRule, "KindRule"),
    (ModalityAgentRule, "task.modality_agents"),
    (ComfortBounds, "ComfortBounds"),
    (DrivingMetricsConfig, "DrivingMetricsConfig"),
    (ConstantVelocityConfig, "predictor.config"),
    (ScheduleConfig, "model.scheduler"),
    (LossConfig, "model.loss"),
    (NetworkConfig, "model.net.config"),
    (ConditionedStyle, "ConditionedStyle"),
    (RouteSettings, "RouteSettings"),
    (EpisodeStyle, "EpisodeStyle"),
    (SceneStyle, "SceneStyle"),
    (TreeFigureStyle, "TreeFigureStyle"),
    (SimConfig, "SimConfig"),
    (IDMConfig, "IDMConfig"),
    (MatchConfig, "MatchConfig"),
    (SyntheticSource, "SyntheticSource"),
    (BicycleConfig, "planner dynamics"),
    (ModelBasedConfig, "planner model"),
    (BridgeConfig, "planner bridge"),
    (InputBudget, "planner inputs"),
    (EmergencyBrakeConfig, "planner guard"),
    (KinematicLimits, "planner limits"),
    (CostWeights, "planner costs"),
    (RewardConfig, "planner reward"),
    (SolverConfig, "planner solver"),
    (FallbackConfig, "planner fallback"),
]
CASES = [
    pytest.param(cls, owner, f.name, id=f"{cls.__name__}.{f.name}")
    for cls, owner in CONFIGS
    for f in dataclasses.fields(cls)
    if f.name in {nf.name for nf in numeric_fields(cls)}
]


@pytest.mark.parametrize(("cls", "owner", "name"), CASES)
def test_a_string_in_any_numeric_config_field_names_the_key(cls, owner, name) -> None:
    """A string where a number belongs (``key=abc`` on the command line) gives a ValueError naming the key."""
    cls()  # the defaults are valid
    with pytest.raises(ValueError, match=rf"^{owner}\.{name}(\[0\])?: must be "):
        cls(**{name: "abc"})
