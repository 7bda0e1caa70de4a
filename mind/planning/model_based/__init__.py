"""Model-based prediction and decision for the MB+CP baseline (paper §VII-A; MARC-style, DESIGN §6).

A :class:`~mind.tree.ScenarioTree` is built without any network, in the same format as the
network trees, so that the same contingency planner (:mod:`mind.planning.planners`) evaluates it:

* **Agent hypotheses** (per agent, all agents at once): the agent is matched to the lanes whose
  centerline lies within ``lane_match_radius_m`` and whose direction is within
  ``lane_heading_tol_rad`` of its heading; each matched lane starts the lane paths of the map
  (chains of ``path_depth`` successor lanes, enumerated once per map and cached in the planner's
  memory). Up to ``max_paths_per_agent`` paths per agent, each with three speed profiles:

  - *constant velocity* ``s(t) = s0 + v t``;
  - *IDM free road*: the IDM acceleration ``a_max (1 - (v / v0)^4)`` linearised at the desired
    speed ``v0 = max(v, idm_desired_speed_mps)`` (for vehicles): ``v(t) = v0 + (v - v0) e^{-t/tau}``
    with ``tau = v0 / (4 a_max)``, integrated in closed form;
  - *yield*: constant deceleration ``yield_decel_mps2`` to a stop.

  Along a lane path the agent keeps its signed lateral offset from the centerline at the current
  step (a car parked at the kerb, or driving off-centre, stays where it is across the lane).

  Agents matched to no lane (pedestrians, parked cars off the lanes) get one straight
  constant-velocity hypothesis along their heading. Each hypothesis carries a Gaussian whose
  standard deviations grow linearly with time, along (``sigma_lon_growth_mps``) and across
  (``sigma_lat_growth_mps``) the path direction.
* **Scenarios** (MARC): the agents whose hypotheses come within ``interaction_radius_m`` of an ego
  policy at the same step are *key* agents (nearest first, at most ``num_key_agents``); a scenario
  is one combination of their ``hypotheses_per_key_agent`` most probable hypotheses (probability =
  product of their renormalised probabilities), the ``max_scenarios`` most probable kept. Every
  other agent is the moment-matched Gaussian of its hypothesis mixture in every scenario.
* **Ego policies** (root children), MARC-style, along the route: *go* (IDM toward the target
  speed), *keep* (constant speed) and *yield* (``ego_yield_decel_mps2`` to a stop), and one
  *lane change* per neighbour lane of the ego's lane that the map has (``ego_lane_change_s`` > 0:
  the route shifted onto that lane, the policy's own reference route), each a Gaussian with growing
  covariance used as the decision target of the contingency planner.
* **Tree**: every policy has a trunk node up to the branch time (all agents as moment-matched
  mixtures: the hypotheses are not yet told apart) and one child per scenario over the rest of the
  horizon. The branch time is where the scenarios part (MARC): the first step at which two of them
  hold a key agent more than ``branch_divergence_m`` apart (``0``: the fixed ``branch_step``).
  The contingency planner scores each policy by the CVaR of its scenarios' rewards
  (``planner.optim.reward.cvar_alpha``, :mod:`mind.planning.reward`).

Everything is vectorised over agents, hypotheses, scenarios and steps; the only Python loop
enumerates lane paths over successor hops once per map.

Modules: :mod:`~mind.planning.model_based.config` (settings), :mod:`~mind.planning.model_based.lanes`
(lane paths of a map, batched polyline projection and interpolation),
:mod:`~mind.planning.model_based.hypotheses` (agent hypotheses and ego policies),
:mod:`~mind.planning.model_based.tree` (scenarios and the tree) and
:mod:`~mind.planning.model_based.planner` (the tree source and :class:`ModelBasedPlanner`). The names
below are the package's public API (``conf/planner/mb_cp.yaml`` builds the planner through them).
"""

from mind.planning.model_based.config import ModelBasedConfig
from mind.planning.model_based.hypotheses import AgentHypotheses, agent_hypotheses, ego_policies
from mind.planning.model_based.lanes import LanePaths, lane_paths
from mind.planning.model_based.planner import ModelBasedPlanner, ModelBasedTreeSource
from mind.planning.model_based.tree import model_based_tree

__all__ = [
    "AgentHypotheses", "LanePaths", "ModelBasedConfig", "ModelBasedPlanner", "ModelBasedTreeSource", "agent_hypotheses",
    "ego_policies", "lane_paths", "model_based_tree",
]
