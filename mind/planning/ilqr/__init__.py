"""Batched tree iLQR for MIND contingency planning (DESIGN §6, paper §V and §VI-B).

The problem (:class:`~mind.planning.trajectory_tree.TrajectoryTreeProblem`) is a forest of
trajectory trees stored as a step graph sorted by time. One iteration:

1. costs' gradients / Gauss–Newton Hessians and the dynamics' Jacobians at every step at once;
2. backward pass over time layers ``T .. 1``: for all steps of one layer (every segment of every
   tree) the augmented Q-function ``Q = F^T (l_x + V) F + l_u`` is formed with batched matrix
   products, the 2x2 ``Q_uu`` is inverted in closed form and each step's value function is
   added into its parent's with ``index_add_`` (this is where children's value functions are
   summed at branch points);
3. forward rollout over layers ``1 .. T`` with the feedback law for several line-search step
   sizes in parallel; each tree picks its own best step size (Armijo test on the predicted
   decrease), its own Levenberg–Marquardt regularisation (``Q_uu + mu I``: increased on a
   non-positive-definite ``Q_uu`` or a failed line search, decreased on success) and converges
   on its own (relative cost decrease below the tolerance).

On the CPU (float64, kinematic bicycle, :class:`MindCost`; ``SolverConfig.backend = auto``) the
loop runs as numpy float64 kernels (:class:`~mind.planning.ilqr.numpy_kernel.NumpyTreeKernel`,
:class:`~mind.planning.costs.NumpyMindCost`): same algorithm and iterates as the torch path, about
1 µs per array operation instead of 5–10 µs; the backward pass folds the bicycle's constant ``B``
into the Q-function (``Q_ue``, ``Q_uu`` are slices of ``P Â``), and layers without a branch point
use views instead of gathers. With ``SolverConfig.compiled`` (default) the two time recursions
(rollout, backward pass) and the cost's nearest-route-segment search and collision term run as
compiled loops (:mod:`mind.planning.ilqr.compiled` and :mod:`mind.planning.costs.compiled`,
numba): same arithmetic, without one array operation per layer, and the collision loop skips the
(ego circle, agent) pairs outside ``D_bnd``.

The only Python loops run over time layers and iterations. A tree whose inputs are not finite,
whose start state is outside the sanity bounds, or whose solution is not finite / leaves the
sanity bounds is replaced by a braking plan (constant comfortable deceleration along the
current heading to standstill, steering returned to zero) and flagged in ``fallback``.

Augmented notation: per step, ``e = [dx; 1]`` (7) and ``z = [dx_parent; 1; du]`` (9), with
``e_s = F_s z``, ``F_s = [[A, 0, B], [0, 1, 0]]``; quadratic models are ``0.5 e^T M e``.

Modules, one job each: :mod:`~mind.planning.ilqr.config` (settings), :mod:`~mind.planning.ilqr.solver`
(:class:`TreeILQR`, the torch loop), :mod:`~mind.planning.ilqr.riccati` (torch backward pass),
:mod:`~mind.planning.ilqr.rollout` (torch forward pass), :mod:`~mind.planning.ilqr.numpy_kernel`
(the numpy loop), :mod:`~mind.planning.ilqr.compiled` (its numba loops),
:mod:`~mind.planning.ilqr.fallback` (sanity checks, braking plan), :mod:`~mind.planning.ilqr.result`,
:mod:`~mind.planning.ilqr.warm_start` and :mod:`~mind.planning.ilqr.reduce` (per-tree sums). The
names below are the package's public API (``conf/planner/optim/ilqr.yaml`` builds the settings
through them).
"""

from mind.planning.ilqr.config import FallbackConfig, ILQRConfig, SolverConfig
from mind.planning.ilqr.result import ILQRResult, SolveTimings
from mind.planning.ilqr.solver import TreeILQR
from mind.planning.ilqr.warm_start import WarmStart

__all__ = ["FallbackConfig", "ILQRConfig", "ILQRResult", "SolveTimings", "SolverConfig", "TreeILQR", "WarmStart"]
