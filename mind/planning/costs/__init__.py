"""MIND contingency-planning costs with analytic gradients and Gauss–Newton Hessians.

Per step ``s`` of a trajectory tree (state ``x_s`` after applying control ``u_s``), weighted by
the step's scenario probability ``w_s`` (paper §V):

- target / route following: ``w_lat * d(p, route)^2 + w_head * wrap(yaw - heading)^2`` with
  ``d`` the distance of the ego position to the reference polyline and ``heading`` the
  direction of its nearest segment;
- speed tracking: ``w_speed * (v - v_target)^2``;
- comfort: ``w_acc a^2 + w_jerk jerk^2 + w_sr steer_rate^2 + w_lat_acc (v^2 tan(steer)/L)^2
  + w_steer steer^2``;
- kinematic limits as squared hinges: ``w_lim * (relu(v - v_max)^2 + relu(v_min - v)^2 + ...)``
  for speed, acceleration and steering angle;
- decision (paper eq. l_dec): ``gamma * D^2(p; N_ego)``, the squared Mahalanobis distance of the
  ego position to that scenario's ego-decision Gaussian (covariance floored by
  ``decision_min_std_m^2``), proportional to its negative log-likelihood;
- collision (paper eq. l_col): ``w_col * sum_circles sum_agents max(D_bnd - D(p_c; N_agent'), 0)^2``
  with ``D_bnd = sqrt(chi2.ppf(1 - p, 2))``. The ego footprint (a ``length x width`` box whose
  centre lies ``ego_offset_m`` ahead of the state's ``(x, y)`` along its heading; 1.4 m on AV2,
  whose logs place the ego at its rear axle) is covered by ``C`` equal circles along the heading,
  centred at ``p_c = (x, y) + d_c (cos yaw, sin yaw)`` with
  ``d_c = ego_offset_m + (c + 1/2) length / C - length / 2`` and radius ``r_ego`` the half-diagonal
  of a ``length / C x width`` sub-box (:attr:`CostWeights.ego_circle_offsets_m`,
  :attr:`CostWeights.ego_circle_radius_m`). The agent covariance is inflated by both footprints.
  Where the agent's heading ``psi`` is known (``problem.agent_heading``), its ``L x W`` box is
  covered by the ellipse of semi-axes ``sqrt(2) (L/2, W/2)`` (the smallest one through the box
  corners) grown by ``r_ego`` (which holds the box grown by ``r_ego`` to within 4 % of its size for
  boxes up to 12 x 2.5 m): ``Sigma' = Sigma + R(psi) diag(a^2, b^2) R(psi)^T / D_bnd^2`` with
  ``a = sqrt(2) L/2 + r_ego``, ``b = sqrt(2) W/2 + r_ego``, so that with a certain prediction no
  circle inside the boundary ``D = D_bnd`` can touch the box; elsewhere a disc,
  ``Sigma' = Sigma + ((r_ego + r_agent) / D_bnd)^2 I`` with ``r_agent`` the area-equivalent radius
  (the boundary at the centre distance ``r_ego + r_agent``). A clearance ``m``
  (``collision_margin_m``, 0 in the paper's cost) is added to ``r_ego`` in both: the semi-axes and
  the disc radius grow by ``m``, so a certain prediction keeps the ego circles about ``m`` farther
  from the box (exactly ``m`` along the box's axes and no less than 0.96 ``m`` between them for car-sized
  ellipses: the grown ellipse is close to, not equal to, the ellipse's parallel curve). Its derivatives
  w.r.t. ``x, y, yaw`` follow by the chain rule through ``dp_c / dyaw = d_c (-sin yaw, cos yaw)``.

The paper also lists a MARC "safety" cost; here the Mahalanobis collision term is that safety
cost (there is no second distance penalty). Route, heading and decision terms stay at the state's
reference point ``(x, y)`` (where the route and the ego-decision Gaussians are expressed). All
Hessians are Gauss–Newton (positive semi-definite; for the collision term
``2 w_col J^T grad_p D grad_p D^T J`` with ``J = dp_c / d(x, y, yaw)``, the curvature of the
rotation left out), so with positive jerk/steer-rate weights the iLQR's ``Q_uu`` is always
positive definite.

Backends (one module each, the same formulas, tested equal in ``tests/planning/test_costs.py``):
:mod:`~mind.planning.costs.torch_cost` (:class:`MindCost`, any device and dtype) and
:mod:`~mind.planning.costs.numpy_cost` (:class:`NumpyMindCost`, float64 on the CPU, with the compiled
loops of :mod:`~mind.planning.costs.compiled`); their settings are :mod:`~mind.planning.costs.config`.
This package's names below are its public API (``conf/`` builds the settings through them).
"""

from mind.planning.costs.config import CostWeights, KinematicLimits
from mind.planning.costs.numpy_cost import NumpyCostTargets, NumpyMindCost
from mind.planning.costs.torch_cost import CostBreakdown, CostDerivatives, CostTargets, MindCost

__all__ = [
    "CostBreakdown", "CostDerivatives", "CostTargets", "CostWeights", "KinematicLimits", "MindCost",
    "NumpyCostTargets", "NumpyMindCost",
]
