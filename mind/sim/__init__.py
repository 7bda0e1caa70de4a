"""Closed-loop simulator: world state, agents (replay, reactive, adversarial), environment, runner."""

from mind.sim.agents import AgentsConfig, AgentSpec, Behavior, IDMConfig, Script
from mind.sim.env import (
    Observation,
    Planner,
    PlanOutput,
    PlanOverlay,
    SimConfig,
    SimEnv,
    StageTiming,
    ego_route,
)
from mind.sim.route import MatchConfig, Route
from mind.sim.runner import Episode, PlanRecord, ScenarioSetup, SimSuite, run_episode
from mind.sim.state import AgentWindow, FollowerState, WorldState

__all__ = [
    "AgentSpec", "AgentWindow", "AgentsConfig", "Behavior", "Episode", "FollowerState", "IDMConfig", "MatchConfig",
    "Observation", "PlanOutput", "PlanOverlay", "PlanRecord", "Planner", "Route", "ScenarioSetup", "Script",
    "SimConfig", "SimEnv", "SimSuite", "StageTiming", "WorldState", "ego_route", "run_episode",
]
