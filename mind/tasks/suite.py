"""A closed-loop suite: what one ``conf/sim/<name>.yaml`` defines for a closed-loop study.

The simulator settings (:class:`~mind.sim.env.SimConfig`), the agents' defaults
(:class:`~mind.sim.agent_config.AgentsConfig`), the driving-metric settings
(:class:`~mind.metrics.driving.DrivingMetricsConfig`) and per-scenario setups (target speed, agent
scripts). It joins the simulator and the metrics, so it lives with the tasks that use both.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from mind.metrics.driving import DrivingMetricsConfig
from mind.sim.agent_config import AgentsConfig, AgentSpec
from mind.sim.env import SimConfig


@dataclass(frozen=True)
class ScenarioSetup:
    """Per-scenario settings (e.g. the AV2 closed-loop demos).

    Attributes:
        scenario_id: the scenario it applies to.
        target_speed_mps: ego target speed.
        agents: extra per-track :class:`AgentSpec` (added to / replacing the suite's).
    """

    scenario_id: str
    target_speed_mps: float
    agents: tuple[AgentSpec, ...] = ()

    def __post_init__(self) -> None:
        if not self.target_speed_mps > 0:
            raise ValueError(f"ScenarioSetup({self.scenario_id}).target_speed_mps={self.target_speed_mps} must be > 0")
        object.__setattr__(self, "agents", tuple(self.agents))


@dataclass(frozen=True)
class SimSuite:
    """Everything a ``conf/sim/<name>.yaml`` defines.

    Attributes:
        config: :class:`SimConfig`.
        agents: :class:`AgentsConfig` (defaults for every scenario).
        metrics: :class:`DrivingMetricsConfig`.
        scenarios: per-scenario :class:`ScenarioSetup`.
    """

    config: SimConfig = field(default_factory=SimConfig)
    agents: AgentsConfig = field(default_factory=AgentsConfig)
    metrics: DrivingMetricsConfig = field(default_factory=DrivingMetricsConfig)
    scenarios: tuple[ScenarioSetup, ...] = ()

    def __post_init__(self) -> None:
        setups = tuple(self.scenarios)
        for s in setups:
            if not isinstance(s, ScenarioSetup):
                raise ValueError(
                    f"SimSuite.scenarios holds a {type(s).__name__}, not a ScenarioSetup "
                    "(build it with hydra.utils.instantiate and _convert_: object)"
                )
        ids = [s.scenario_id for s in setups]
        if len(set(ids)) != len(ids):
            raise ValueError(f"SimSuite.scenarios lists a scenario id twice: {sorted(ids)}")
        object.__setattr__(self, "scenarios", setups)

    def for_scenario(self, scenario_id: str) -> tuple[SimConfig, AgentsConfig]:
        """Settings for one scenario: its target speed and agent specs applied."""
        match = [s for s in self.scenarios if s.scenario_id == scenario_id]
        if not match:
            return self.config, self.agents
        setup = match[0]
        cfg = replace(self.config, target_speed_mps=setup.target_speed_mps)
        extra = {a.track_id for a in setup.agents}
        specs = tuple(a for a in self.agents.agents if a.track_id not in extra) + setup.agents
        return cfg, replace(self.agents, agents=specs)
