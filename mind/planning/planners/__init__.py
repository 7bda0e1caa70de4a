"""Planners behind :class:`mind.core.interfaces.Planner` (paper §V–VII, DESIGN §6).

Every planner here is one :class:`ContingencyTreePlanner`: a *scenario-tree source* (what the
world may do, with the ego's decision in every scenario) feeding the same contingency planner
(batched tree iLQR + reward selection, :class:`mind.planning.reward.ContingencyPlanner`):

========== ============================================ ===============================
planner    scenario-tree source                          config
========== ============================================ ===============================
``aime``   AIME tree of the scene network (MIND)         ``conf/planner/aime.yaml``
``nn_cp``  single-shot tree of the same network          ``conf/planner/nn_cp.yaml``
``ss``     same as ``nn_cp`` (Table II naming)           ``conf/planner/ss.yaml``
``bf_srch`` brute-force tree of the same network (slow)  ``conf/planner/bf_srch.yaml``
``mb_cp``  model-based lane-following hypotheses (MARC) ``conf/planner/mb_cp.yaml``
========== ============================================ ===============================

One planning cycle (:meth:`ContingencyTreePlanner.plan`):

1. **tree building**: the source builds a :class:`~mind.tree.ScenarioTree` in the root scene
   frame (the ego's pose at the planning time), horizon ``bridge.horizon_steps`` = 50 steps of
   0.1 s (5 s). Each child of the root is one *policy*.
2. **trajectory-tree optimisation**: :func:`~mind.planning.planners.bridge.tree_to_problem` turns the whole tree into one batch
   of trajectory trees, one per policy (a segment per tree node: parent, steps, probability
   conditioned on the policy, the node's ego Gaussian per step as the decision target, the
   agents' Gaussians and footprints per step, the route polyline and target speed), solved
   together in ONE batched iLQR call, warm-started from the previous cycle's plan.
3. **selection**: reward ``Q(tau)`` of every policy, argmax (fallback trees ranked last), first
   control of the winner.

Time resolution: the tree is predicted at 10 Hz, while the iLQR runs at ``optim.ilqr.dynamics.dt_s``
(0.2 s upstream, 25 steps over 5 s). Plan step ``j`` (ending at ``j * dt_plan``) takes the node's
Gaussians at tree step ``j * r`` (``r = dt_plan / 0.1``), i.e. the Gaussians are *subsampled*, not
averaged. A node's plan steps end at ``ceil(t_end / r)`` (at least one step after its parent's end,
so a one-step node keeps one plan step); AIME checks its branching times every 2 steps, so at
``r = 2`` the branch points are exact.

Warm start: the planner keeps an explicit :class:`~mind.planning.planners.source.PlannerMemory` (no other state between cycles):
the controls of the executed policy along its most probable path, which the next cycle shifts by
the elapsed time (linear interpolation between plan steps) and offers to the iLQR as an initial
guess for every policy (the solver keeps, per tree, the cheaper of that guess and zero controls).

Modules: :mod:`~mind.planning.planners.contingency` (:class:`ContingencyTreePlanner`, one cycle),
:mod:`~mind.planning.planners.source` (the tree-source interface and the planner's memory),
:mod:`~mind.planning.planners.bridge` (scenario tree -> trajectory-tree problems) and
:mod:`~mind.planning.planners.network` (the network tree source and :class:`NetworkTreePlanner`);
the MB+CP source is :mod:`mind.planning.model_based`. The names below are the package's public
API (``conf/planner/*.yaml`` and the closed-loop task build and read the planners through them).
"""

from mind.planning.planners.bridge import BridgeConfig, PolicyProblems
from mind.planning.planners.contingency import (
    STAGE_OPTIM,
    STAGE_SELECT,
    STAGE_TREE,
    STAGES,
    ContingencyTreePlanner,
    PlanDiagnostics,
)
from mind.planning.planners.network import InputBudget, NetworkTreePlanner, NetworkTreeSource
from mind.planning.planners.source import PlanContext, PlannerMemory, TreeSource

__all__ = [
    "STAGES", "STAGE_OPTIM", "STAGE_SELECT", "STAGE_TREE", "BridgeConfig", "ContingencyTreePlanner", "InputBudget",
    "NetworkTreePlanner", "NetworkTreeSource", "PlanContext", "PlanDiagnostics", "PlannerMemory", "PolicyProblems",
    "TreeSource",
]
