"""Closed-loop simulator: world state, agents (replay, reactive, adversarial), environment, runner.

The planner interface it drives is :mod:`mind.core.interfaces`; the suites of a closed-loop study
(simulator + agents + metric settings, ``conf/sim``) are :mod:`mind.tasks.suite`.
"""

from mind.sim.agent_config import AgentsConfig, AgentSpec, Behavior, IDMConfig, Script
from mind.sim.env import SimConfig, SimEnv, ego_route
from mind.sim.route import MatchConfig
from mind.sim.runner import Episode, PlanRecord, run_episode
from mind.sim.state import AgentWindow, FollowerState, WorldState

__all__ = [
    "AgentSpec", "AgentWindow", "AgentsConfig", "Behavior", "Episode", "FollowerState", "IDMConfig", "MatchConfig",
    "PlanRecord", "Script", "SimConfig", "SimEnv", "WorldState", "ego_route", "run_episode",
]
