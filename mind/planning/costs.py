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
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np
import torch
from scipy.stats import chi2

from mind.core.state import CONTROL_DIM, STATE_DIM, S, U
from mind.planning._jit import collision_derivative_kernel, collision_value_kernel, route_nearest_kernel
from mind.planning.trajectory_tree import TrajectoryTreeProblem


def _check_finite(owner: str, key: str, value: float, *, positive: bool = False, nonneg: bool = False) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{owner}.{key} must be a finite number, got {value!r}")
    if positive and value <= 0:
        raise ValueError(f"{owner}.{key} must be > 0, got {value!r}")
    if nonneg and value < 0:
        raise ValueError(f"{owner}.{key} must be >= 0, got {value!r}")


@dataclass(frozen=True)
class KinematicLimits:
    """Soft kinematic limits (upstream: v in [0, 8] m/s, a in [-6, 4] m/s², steer ±0.2 rad)."""

    speed_min_mps: float = 0.0
    speed_max_mps: float = 8.0
    accel_min_mps2: float = -6.0
    accel_max_mps2: float = 4.0
    steer_max_rad: float = 0.2

    def __post_init__(self) -> None:
        for f in fields(self):
            _check_finite("planner limits", f.name, getattr(self, f.name))
        if self.speed_min_mps >= self.speed_max_mps:
            raise ValueError("planner limits.speed_min_mps must be < limits.speed_max_mps")
        if not self.accel_min_mps2 < 0 < self.accel_max_mps2:
            raise ValueError("planner limits need accel_min_mps2 < 0 < accel_max_mps2")
        if self.steer_max_rad <= 0:
            raise ValueError(f"planner limits.steer_max_rad must be > 0, got {self.steer_max_rad}")


@dataclass(frozen=True)
class CostWeights:
    """Weights of the MIND costs (module docstring). Units make every term dimensionless."""

    route_lateral: float = 1.0  # 1/m²
    route_heading: float = 2.0  # 1/rad²
    speed: float = 1.0  # s²/m²
    accel: float = 0.2  # s⁴/m²
    jerk: float = 0.1  # s⁶/m²
    steer_rate: float = 5.0  # s²/rad²
    steer: float = 1.0  # 1/rad²
    lateral_accel: float = 0.1  # s⁴/m²
    limits: float = 100.0
    decision: float = 0.2  # gamma
    decision_min_std_m: float = 0.5
    collision: float = 200.0
    collision_violation_prob: float = 0.05  # p
    collision_margin_m: float = 0.0  # clearance: the agent's boundary ellipse / disc grows by this (m)
    ego_offset_m: float = 0.0  # ego box centre ahead of the state's (x, y) along the heading
    ego_length_m: float = 4.6  # ego box (mind.types.BOX_SIZE_M of a vehicle)
    ego_width_m: float = 1.9
    ego_circles: int = 3  # circles covering the ego box along its heading
    distance_eps: float = 1e-6  # added under the Mahalanobis square root (dimensionless)

    def __post_init__(self) -> None:
        if isinstance(self.ego_circles, bool) or not isinstance(self.ego_circles, int) or not 1 <= self.ego_circles <= 8:
            raise ValueError(f"planner costs.ego_circles must be an int in [1, 8], got {self.ego_circles!r}")
        for f in fields(self):
            if f.name not in ("ego_circles", "ego_offset_m"):
                _check_finite("planner costs", f.name, getattr(self, f.name), nonneg=True)
        _check_finite("planner costs", "ego_offset_m", self.ego_offset_m)
        for key in ("jerk", "steer_rate", "decision_min_std_m", "ego_length_m", "ego_width_m", "distance_eps"):
            _check_finite("planner costs", key, getattr(self, key), positive=True)
        if not 0.0 < self.collision_violation_prob < 1.0:
            raise ValueError(
                f"planner costs.collision_violation_prob must be in (0, 1), got {self.collision_violation_prob}"
            )

    @property
    def ego_circle_offsets_m(self) -> tuple[float, ...]:
        """``d_c`` (``C`` values, m): circle centres ahead of the state's ``(x, y)`` along the heading."""
        n, length = self.ego_circles, self.ego_length_m
        return tuple(self.ego_offset_m + (c + 0.5) * length / n - 0.5 * length for c in range(n))

    @property
    def ego_circle_radius_m(self) -> float:
        """``r_ego`` (m): half-diagonal of one ``length / C x width`` sub-box, so the circles cover the box."""
        return 0.5 * math.hypot(self.ego_length_m / self.ego_circles, self.ego_width_m)

    @property
    def mahalanobis_bound(self) -> float:
        """``D_bnd = sqrt(chi2.ppf(1 - p, 2))`` (2-D position Gaussian)."""
        return float(math.sqrt(chi2.ppf(1.0 - self.collision_violation_prob, 2)))


@dataclass(frozen=True)
class CostTargets:
    """Per-step cost data of a problem, prepared once per solve (precisions, gathered route).

    ``S`` steps, ``A`` agents, ``K`` route segments.

    Attributes:
        weight: ``[S]`` step probability weight.
        ego_mean: ``[S, 2]``; ego_prec: ``[S, 2, 2]`` inverse of the floored ego covariance.
        agent_mean: ``[S, A, 2]``; agent_prec: ``[S, A, 2, 2]`` inverse inflated covariance.
        agent_active: ``[S, A]`` float mask (1 = real agent).
        seg_start: ``[S, K, 2]``; seg_dir: ``[S, K, 2]``; seg_inv_len2: ``[S, K]``;
        seg_heading: ``[S, K]``; seg_normal: ``[S, K, 2]`` route segments of the step's tree.
        target_speed: ``[S]`` m/s.
    """

    weight: torch.Tensor
    ego_mean: torch.Tensor
    ego_prec: torch.Tensor
    agent_mean: torch.Tensor
    agent_prec: torch.Tensor
    agent_active: torch.Tensor
    seg_start: torch.Tensor
    seg_dir: torch.Tensor
    seg_inv_len2: torch.Tensor
    seg_heading: torch.Tensor
    seg_normal: torch.Tensor
    target_speed: torch.Tensor


@dataclass(frozen=True)
class CostBreakdown:
    """Unweighted per-step cost terms ``[..., S]`` (multiply by ``CostTargets.weight`` to sum)."""

    route: torch.Tensor
    speed: torch.Tensor
    comfort: torch.Tensor
    limits: torch.Tensor
    decision: torch.Tensor
    collision: torch.Tensor

    def total(self) -> torch.Tensor:
        return self.route + self.speed + self.comfort + self.limits + self.decision + self.collision


@dataclass(frozen=True)
class CostDerivatives:
    """Gradient and Gauss–Newton Hessian of the weighted step cost.

    Attributes:
        lx: ``[S, 6]``; lxx: ``[S, 6, 6]``; lu: ``[S, 2]``; luu: ``[S, 2, 2]``.
    """

    lx: torch.Tensor
    lxx: torch.Tensor
    lu: torch.Tensor
    luu: torch.Tensor


def _inv2(mat: torch.Tensor) -> torch.Tensor:
    """Inverse of symmetric 2x2 matrices ``[..., 2, 2]`` (closed form)."""
    a = mat[..., 0, 0]
    b = 0.5 * (mat[..., 0, 1] + mat[..., 1, 0])
    d = mat[..., 1, 1]
    det = a * d - b * b
    inv = torch.stack((torch.stack((d, -b), -1), torch.stack((-b, a), -1)), -2)
    return inv / det[..., None, None]


class MindCost:
    """The MIND step cost (module docstring) for a :class:`TrajectoryTreeProblem`."""

    def __init__(self, weights: CostWeights, limits: KinematicLimits, wheelbase_m: float) -> None:
        self.weights = weights
        self.limits = limits
        self.wheelbase_m = float(wheelbase_m)
        self.d_bnd = weights.mahalanobis_bound
        self.circle_offsets = np.asarray(weights.ego_circle_offsets_m, dtype=np.float64)  # [C] m

    def circle_centres(self, x: torch.Tensor) -> torch.Tensor:
        """Ego footprint circle centres ``[..., S, C, 2]`` of states ``x [..., S, 6]`` (module docstring)."""
        d = torch.as_tensor(self.circle_offsets, dtype=x.dtype, device=x.device)
        yaw = x[..., S.YAW]
        heading = torch.stack((torch.cos(yaw), torch.sin(yaw)), -1)  # [..., S, 2]
        return x[..., None, S.X : S.Y + 1] + d[:, None] * heading[..., None, :]

    # ------------------------------------------------------------------ preparation
    def footprint_inflation(self, problem: TrajectoryTreeProblem) -> torch.Tensor:
        """``[S, A, 2, 2]`` covariance added for the two footprints (module docstring): the oriented
        ellipse around the agent's box where its heading is known, the disc elsewhere."""
        r_ego = self.weights.ego_circle_radius_m + self.weights.collision_margin_m
        d2 = self.d_bnd * self.d_bnd
        eye = torch.eye(2, dtype=problem.agent_mean.dtype, device=problem.agent_mean.device)
        disc = ((r_ego + problem.agent_radius) ** 2 / d2)[..., None, None] * eye
        heading = problem.agent_heading
        known = torch.isfinite(heading)
        if not bool(known.any()):
            return disc
        a2 = (math.sqrt(2.0) * problem.agent_half_size[..., 0] + r_ego) ** 2 / d2
        b2 = (math.sqrt(2.0) * problem.agent_half_size[..., 1] + r_ego) ** 2 / d2
        psi = torch.where(known, heading, torch.zeros_like(heading))
        c, s = torch.cos(psi), torch.sin(psi)
        off = (a2 - b2) * c * s
        oriented = torch.stack((torch.stack((a2 * c * c + b2 * s * s, off), -1),
                                torch.stack((off, a2 * s * s + b2 * c * c), -1)), -2)
        return torch.where(known[..., None, None], oriented, disc)

    def prepare(self, problem: TrajectoryTreeProblem) -> CostTargets:
        """Precisions and per-step route segments; invalid (non-finite) data is made harmless."""
        w = self.weights
        dtype, device = problem.x0.dtype, problem.x0.device
        eye = torch.eye(2, dtype=dtype, device=device)
        ego_cov = torch.nan_to_num(problem.ego_cov, nan=1.0, posinf=1.0, neginf=1.0)
        ego_prec = _inv2(ego_cov + (w.decision_min_std_m**2) * eye)
        agent_cov = torch.nan_to_num(problem.agent_cov, nan=1.0, posinf=1.0, neginf=1.0)
        agent_prec = _inv2(agent_cov + self.footprint_inflation(problem))
        active = problem.agent_valid & torch.isfinite(problem.agent_mean).all(-1)
        active = active & torch.isfinite(agent_prec).flatten(-2).all(-1)
        agent_prec = torch.where(active[..., None, None], agent_prec, torch.zeros_like(agent_prec))
        agent_mean = torch.where(active[..., None], problem.agent_mean, torch.zeros_like(problem.agent_mean))

        route = torch.nan_to_num(problem.route)  # [B, P, 2]
        start = route[:, :-1]
        direction = route[:, 1:] - route[:, :-1]
        len2 = (direction * direction).sum(-1)
        inv_len2 = torch.where(len2 > 1e-12, 1.0 / len2.clamp_min(1e-12), torch.zeros_like(len2))
        heading = torch.atan2(direction[..., 1], direction[..., 0])
        normal = torch.stack((-torch.sin(heading), torch.cos(heading)), -1)
        tree = problem.step_tree
        return CostTargets(
            weight=problem.step_weight,
            ego_mean=torch.nan_to_num(problem.ego_mean),
            ego_prec=ego_prec,
            agent_mean=agent_mean,
            agent_prec=agent_prec,
            agent_active=active.to(dtype),
            seg_start=start[tree],
            seg_dir=direction[tree],
            seg_inv_len2=inv_len2[tree],
            seg_heading=heading[tree],
            seg_normal=normal[tree],
            target_speed=torch.nan_to_num(problem.target_speed),
        )

    # ------------------------------------------------------------------ pieces
    def _route(self, t: CostTargets, pos: torch.Tensor):
        rel = pos[..., None, :] - t.seg_start  # [..., S, K, 2]
        proj = ((rel * t.seg_dir).sum(-1) * t.seg_inv_len2).clamp(0.0, 1.0)
        res = rel - proj[..., None] * t.seg_dir
        d2 = (res * res).sum(-1)
        d2min, idx = d2.min(-1)  # [..., S]
        return res, d2min, idx

    @staticmethod
    def _gather_seg(values: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
        """Per-segment values ``[S, K]`` picked by ``idx [..., S]`` -> ``[..., S]``."""
        return torch.gather(values.expand(*idx.shape, values.shape[-1]), -1, idx[..., None]).squeeze(-1)

    def _collision(self, t: CostTargets, centres: torch.Tensor):
        """For circle centres ``[..., S, C, 2]``: ``P d [..., S, C, A, 2]``, Mahalanobis ``D [..., S, C, A]``
        and hinge ``relu(D_bnd - D)`` (0 for inactive agents)."""
        diff = centres[..., None, :] - t.agent_mean[:, None]  # [..., S, C, A, 2]
        dx, dy = diff[..., 0], diff[..., 1]
        prec = t.agent_prec[:, None]
        p00, p01, p11 = prec[..., 0, 0], prec[..., 0, 1], prec[..., 1, 1]
        pdx = p00 * dx + p01 * dy
        pdy = p01 * dx + p11 * dy
        dist = torch.sqrt(dx * pdx + dy * pdy + self.weights.distance_eps)
        hinge = torch.relu(self.d_bnd - dist) * t.agent_active[:, None]
        return torch.stack((pdx, pdy), -1), dist, hinge

    def breakdown(self, t: CostTargets, x: torch.Tensor, u: torch.Tensor) -> CostBreakdown:
        """Unweighted per-step terms for states ``x [..., S, 6]`` and controls ``u [..., S, 2]``."""
        w, lim = self.weights, self.limits
        pos = x[..., S.X : S.Y + 1]
        v, yaw, acc, steer = x[..., S.V], x[..., S.YAW], x[..., S.ACC], x[..., S.STEER]
        _, d2min, idx = self._route(t, pos)
        head_res = torch.remainder(yaw - self._gather_seg(t.seg_heading, idx) + math.pi, 2 * math.pi) - math.pi
        route = w.route_lateral * d2min + w.route_heading * head_res * head_res
        dv = v - t.target_speed
        speed = w.speed * dv * dv
        lat = v * v * torch.tan(steer) / self.wheelbase_m
        comfort = (
            w.accel * acc * acc
            + w.jerk * u[..., U.JERK] * u[..., U.JERK]
            + w.steer_rate * u[..., U.STEER_RATE] * u[..., U.STEER_RATE]
            + w.steer * steer * steer
            + w.lateral_accel * lat * lat
        )
        excess = torch.relu(
            torch.stack(
                (
                    v - lim.speed_max_mps,
                    lim.speed_min_mps - v,
                    acc - lim.accel_max_mps2,
                    lim.accel_min_mps2 - acc,
                    steer.abs() - lim.steer_max_rad,
                ),
                -1,
            )
        )
        limits = w.limits * (excess * excess).sum(-1)
        de = pos - t.ego_mean
        ex, ey = de[..., 0], de[..., 1]
        decision = w.decision * (
            t.ego_prec[..., 0, 0] * ex * ex + 2.0 * t.ego_prec[..., 0, 1] * ex * ey + t.ego_prec[..., 1, 1] * ey * ey
        )
        _, _, hinge = self._collision(t, self.circle_centres(x))
        collision = w.collision * (hinge * hinge).sum((-1, -2))
        return CostBreakdown(route, speed, comfort, limits, decision, collision)

    def value(self, t: CostTargets, x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        """Weighted per-step cost ``[..., S]``."""
        return self.breakdown(t, x, u).total() * t.weight

    def derivatives(self, t: CostTargets, x: torch.Tensor, u: torch.Tensor) -> CostDerivatives:
        """Weighted gradient and Gauss–Newton Hessian at ``x [S, 6]``, ``u [S, 2]``."""
        w, lim = self.weights, self.limits
        n_steps = x.shape[0]
        dtype, device = x.dtype, x.device
        pos = x[:, S.X : S.Y + 1]
        v, yaw, acc, steer = x[:, S.V], x[:, S.YAW], x[:, S.ACC], x[:, S.STEER]
        lx = torch.zeros(n_steps, STATE_DIM, dtype=dtype, device=device)
        lxx = torch.zeros(n_steps, STATE_DIM, STATE_DIM, dtype=dtype, device=device)

        # route: d^2 has gradient 2 r; Gauss-Newton Hessian along the segment normal
        res, _, idx = self._route(t, pos)
        r_min = torch.gather(res, -2, idx[:, None, None].expand(n_steps, 1, 2)).squeeze(-2)
        normal = torch.gather(t.seg_normal, -2, idx[:, None, None].expand(n_steps, 1, 2)).squeeze(-2)
        heading = torch.gather(t.seg_heading, -1, idx[:, None]).squeeze(-1)
        g_pos = 2.0 * w.route_lateral * r_min
        h_pos = 2.0 * w.route_lateral * normal[:, :, None] * normal[:, None, :]
        head_res = torch.remainder(yaw - heading + math.pi, 2 * math.pi) - math.pi

        # decision: gamma * d^T P d
        de = pos - t.ego_mean
        pde = (t.ego_prec @ de[..., None]).squeeze(-1)
        g_pos = g_pos + 2.0 * w.decision * pde
        h_pos = h_pos + 2.0 * w.decision * t.ego_prec

        lx[:, S.X : S.Y + 1] = g_pos
        lxx[:, S.X : S.Y + 1, S.X : S.Y + 1] = h_pos

        # lateral acceleration residual r = v^2 tan(steer) / L
        tan_st = torch.tan(steer)
        lat = v * v * tan_st / self.wheelbase_m
        j_v = 2.0 * v * tan_st / self.wheelbase_m
        j_st = v * v * (1.0 + tan_st * tan_st) / self.wheelbase_m
        wl = 2.0 * w.lateral_accel

        # squared hinges
        v_hi, v_lo = torch.relu(v - lim.speed_max_mps), torch.relu(lim.speed_min_mps - v)
        a_hi, a_lo = torch.relu(acc - lim.accel_max_mps2), torch.relu(lim.accel_min_mps2 - acc)
        st_ex = torch.relu(steer.abs() - lim.steer_max_rad)
        wlim = 2.0 * w.limits

        lx[:, S.V] = 2.0 * w.speed * (v - t.target_speed) + wl * lat * j_v + wlim * (v_hi - v_lo)
        lx[:, S.YAW] = 2.0 * w.route_heading * head_res
        lx[:, S.ACC] = 2.0 * w.accel * acc + wlim * (a_hi - a_lo)
        lx[:, S.STEER] = 2.0 * w.steer * steer + wl * lat * j_st + wlim * st_ex * torch.sign(steer)
        lxx[:, S.V, S.V] = 2.0 * w.speed + wl * j_v * j_v + wlim * ((v_hi > 0) | (v_lo > 0)).to(dtype)
        lxx[:, S.V, S.STEER] = wl * j_v * j_st
        lxx[:, S.STEER, S.V] = wl * j_v * j_st
        lxx[:, S.YAW, S.YAW] = 2.0 * w.route_heading
        lxx[:, S.ACC, S.ACC] = 2.0 * w.accel + wlim * ((a_hi > 0) | (a_lo > 0)).to(dtype)
        lxx[:, S.STEER, S.STEER] = 2.0 * w.steer + wl * j_st * j_st + wlim * (st_ex > 0).to(dtype)

        # collision: w * h^2 per circle c and agent, h = relu(D_bnd - D(p_c)), dD/dp = P d / D,
        # dp_c/d(x, y) = I, dp_c/dyaw = d_c (-sin yaw, cos yaw)
        pd, dist, hinge = self._collision(t, self.circle_centres(x))
        grad_p = pd / dist[..., None]  # [S, C, A, 2]
        d = torch.as_tensor(self.circle_offsets, dtype=dtype, device=device)
        dp_dyaw = d[:, None] * torch.stack((-torch.sin(yaw), torch.cos(yaw)), -1)[:, None, :]  # [S, C, 2]
        grad_yaw = (grad_p * dp_dyaw[:, :, None, :]).sum(-1)  # [S, C, A]
        jac = torch.cat((grad_p, grad_yaw[..., None]), -1)  # dD/d(x, y, yaw) [S, C, A, 3]
        wc = 2.0 * w.collision
        g_col = -wc * (hinge[..., None] * jac).sum((-2, -3))  # [S, 3]
        on = (hinge > 0).to(dtype)[..., None, None]
        h_col = wc * (on * jac[..., :, None] * jac[..., None, :]).sum((-3, -4))  # [S, 3, 3]
        idx = torch.tensor([S.X, S.Y, S.YAW], device=device)
        lx[:, idx] += g_col
        lxx[:, idx[:, None], idx[None, :]] += h_col

        lu = torch.stack((2.0 * w.jerk * u[:, U.JERK], 2.0 * w.steer_rate * u[:, U.STEER_RATE]), -1)
        luu = torch.zeros(n_steps, CONTROL_DIM, CONTROL_DIM, dtype=dtype, device=device)
        luu[:, U.JERK, U.JERK] = 2.0 * w.jerk
        luu[:, U.STEER_RATE, U.STEER_RATE] = 2.0 * w.steer_rate

        wt = t.weight
        return CostDerivatives(
            lx=lx * wt[:, None], lxx=lxx * wt[:, None, None], lu=lu * wt[:, None], luu=luu * wt[:, None, None]
        )


# ---------------------------------------------------------------------- float64 numpy kernels
@dataclass(frozen=True)
class NumpyCostTargets:
    """:class:`CostTargets` as numpy arrays (same fields and shapes), for the CPU solver path.

    ``ego_prec`` is stored as its three entries ``p00, p01, p11`` (``[S]`` each), ``agent_prec``
    likewise (``[S, A]`` each).
    """

    weight: np.ndarray
    ego_mean: np.ndarray
    ego_p00: np.ndarray
    ego_p01: np.ndarray
    ego_p11: np.ndarray
    agent_mean: np.ndarray
    agent_p00: np.ndarray
    agent_p01: np.ndarray
    agent_p11: np.ndarray
    agent_active: np.ndarray
    seg_start: np.ndarray
    seg_dir: np.ndarray
    seg_inv_len2: np.ndarray
    seg_heading: np.ndarray
    seg_normal: np.ndarray
    target_speed: np.ndarray

    @classmethod
    def from_targets(cls, t: CostTargets) -> NumpyCostTargets:
        def n(a: torch.Tensor) -> np.ndarray:
            return np.ascontiguousarray(a.detach().cpu().numpy())

        return cls(
            weight=n(t.weight), ego_mean=n(t.ego_mean), ego_p00=n(t.ego_prec[:, 0, 0]),
            ego_p01=n(0.5 * (t.ego_prec[:, 0, 1] + t.ego_prec[:, 1, 0])), ego_p11=n(t.ego_prec[:, 1, 1]),
            agent_mean=n(t.agent_mean), agent_p00=n(t.agent_prec[..., 0, 0]),
            agent_p01=n(t.agent_prec[..., 0, 1]), agent_p11=n(t.agent_prec[..., 1, 1]),
            agent_active=n(t.agent_active), seg_start=n(t.seg_start), seg_dir=n(t.seg_dir),
            seg_inv_len2=n(t.seg_inv_len2), seg_heading=n(t.seg_heading), seg_normal=n(t.seg_normal),
            target_speed=n(t.target_speed),
        )


def _np_relu(a: np.ndarray) -> np.ndarray:
    return np.maximum(a, 0.0)



class NumpyMindCost:
    """The :class:`MindCost` step cost and its derivatives as numpy float64 kernels.

    Same formulas as :meth:`MindCost.value` / :meth:`MindCost.derivatives` (checked against them
    in the tests); used by the tree iLQR on the CPU, where numpy's per-operation overhead
    (about 1 µs) is several times smaller than torch's on these small arrays.
    """

    def __init__(self, cost: MindCost, compiled: bool = False) -> None:
        self.weights = cost.weights
        self.limits = cost.limits
        self.wheelbase_m = cost.wheelbase_m
        self.d_bnd = cost.d_bnd
        self.circle_offsets = cost.circle_offsets
        self.compiled = compiled  # nearest route segment and collision term as compiled loops (mind.planning._jit)

    def _route_compiled(self, t: NumpyCostTargets, pos: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Nearest segment's residual ``[..., S, 2]``, squared distance ``[..., S]``, index ``[..., S]``."""
        if t.seg_start.shape[0] != pos.shape[-2] or t.seg_inv_len2.shape != t.seg_start.shape[:2]:
            raise ValueError(f"route segments {t.seg_start.shape} do not match {pos.shape[-2]} steps")
        flat = np.ascontiguousarray(pos.reshape(-1, *pos.shape[-2:]))
        res, d2 = np.empty_like(flat), np.empty(flat.shape[:-1])
        idx = np.empty(flat.shape[:-1], dtype=np.int64)
        route_nearest_kernel(flat, t.seg_start, t.seg_dir, t.seg_inv_len2, res, d2, idx)
        lead = pos.shape[:-1]
        return res.reshape(pos.shape), d2.reshape(lead), idx.reshape(lead)

    def _collision_args(self, t: NumpyCostTargets) -> tuple:
        if t.agent_mean.shape[:2] != t.agent_p00.shape or t.agent_active.shape != t.agent_p00.shape:
            raise ValueError(f"agent targets {t.agent_mean.shape}, {t.agent_p00.shape}, {t.agent_active.shape} disagree")
        return (np.ascontiguousarray(self.circle_offsets, dtype=np.float64), t.agent_mean, t.agent_p00, t.agent_p01,
                t.agent_p11, np.ascontiguousarray(t.agent_active, dtype=np.float64), float(self.d_bnd),
                float(self.weights.distance_eps))

    def circle_centres(self, x: np.ndarray) -> np.ndarray:
        """Ego footprint circle centres ``[..., S, C, 2]`` of states ``x [..., S, 6]``."""
        yaw = x[..., S.YAW]
        heading = np.stack((np.cos(yaw), np.sin(yaw)), -1)
        return x[..., None, S.X : S.Y + 1] + self.circle_offsets[:, None] * heading[..., None, :]

    @staticmethod
    def _route(t: NumpyCostTargets, pos: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Residual ``[..., S, K, 2]``, squared distance ``[..., S]``, nearest segment ``[..., S]``."""
        rel = pos[..., None, :] - t.seg_start
        proj = np.minimum(np.maximum((rel * t.seg_dir).sum(-1) * t.seg_inv_len2, 0.0), 1.0)
        res = rel - proj[..., None] * t.seg_dir
        d2 = (res * res).sum(-1)
        if d2.shape[-1] == 1:
            return res, d2[..., 0], np.zeros(d2.shape[:-1], dtype=np.int64)
        idx = d2.argmin(-1)
        return res, np.take_along_axis(d2, idx[..., None], -1)[..., 0], idx

    def _collision(self, t: NumpyCostTargets, centres: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``P d`` components, ``D`` and hinge ``[..., S, C, A]`` for circle centres ``[..., S, C, 2]``."""
        diff = centres[..., None, :] - t.agent_mean[:, None]
        dx, dy = diff[..., 0], diff[..., 1]
        p00, p01, p11 = t.agent_p00[:, None], t.agent_p01[:, None], t.agent_p11[:, None]
        pdx = p00 * dx + p01 * dy
        pdy = p01 * dx + p11 * dy
        dist = np.sqrt(dx * pdx + dy * pdy + self.weights.distance_eps)
        hinge = _np_relu(self.d_bnd - dist) * t.agent_active[:, None]
        return pdx, pdy, dist, hinge

    def value(self, t: NumpyCostTargets, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Weighted per-step cost ``[..., S]`` of ``x [..., S, 6]``, ``u [..., S, 2]``."""
        w, lim = self.weights, self.limits
        pos = x[..., S.X : S.Y + 1]
        v, yaw, acc, steer = x[..., S.V], x[..., S.YAW], x[..., S.ACC], x[..., S.STEER]
        _, d2min, idx = self._route_compiled(t, pos) if self.compiled else self._route(t, pos)
        heading = t.seg_heading[..., 0] if t.seg_heading.shape[-1] == 1 else np.take_along_axis(
            np.broadcast_to(t.seg_heading, (*idx.shape, t.seg_heading.shape[-1])), idx[..., None], -1)[..., 0]
        head_res = np.remainder(yaw - heading + math.pi, 2 * math.pi) - math.pi
        dv = v - t.target_speed
        lat = v * v * np.tan(steer) / self.wheelbase_m
        jerk, rate = u[..., U.JERK], u[..., U.STEER_RATE]
        total = (w.route_lateral * d2min + w.route_heading * head_res * head_res + w.speed * dv * dv
                 + w.accel * acc * acc + w.jerk * jerk * jerk + w.steer_rate * rate * rate
                 + w.steer * steer * steer + w.lateral_accel * lat * lat)
        # relu(x - hi)^2 + relu(lo - x)^2 == relu(|x - mid| - half)^2 for lo < hi
        e_v = _np_relu(np.abs(v - 0.5 * (lim.speed_max_mps + lim.speed_min_mps))
                       - 0.5 * (lim.speed_max_mps - lim.speed_min_mps))
        e_a = _np_relu(np.abs(acc - 0.5 * (lim.accel_max_mps2 + lim.accel_min_mps2))
                       - 0.5 * (lim.accel_max_mps2 - lim.accel_min_mps2))
        e_s = _np_relu(np.abs(steer) - lim.steer_max_rad)
        excess = e_v * e_v + e_a * e_a + e_s * e_s
        ex, ey = pos[..., 0] - t.ego_mean[:, 0], pos[..., 1] - t.ego_mean[:, 1]
        decision = t.ego_p00 * ex * ex + 2.0 * t.ego_p01 * ex * ey + t.ego_p11 * ey * ey
        if self.compiled:
            flat = np.ascontiguousarray(x.reshape(-1, *x.shape[-2:]))
            col = np.empty(flat.shape[:-1])
            collision_value_kernel(flat, *self._collision_args(t), col)
            col = col.reshape(x.shape[:-1])
        else:
            _, _, _, hinge = self._collision(t, self.circle_centres(x))
            col = (hinge * hinge).sum((-1, -2))
        total = total + w.limits * excess + w.decision * decision + w.collision * col
        return total * t.weight

    def derivatives(self, t: NumpyCostTargets, x: np.ndarray, u: np.ndarray) -> CostDerivatives:
        """Weighted gradient and Gauss–Newton Hessian (numpy arrays in a :class:`CostDerivatives`)."""
        w, lim = self.weights, self.limits
        n_steps = x.shape[0]
        pos = x[:, S.X : S.Y + 1]
        v, yaw, acc, steer = x[:, S.V], x[:, S.YAW], x[:, S.ACC], x[:, S.STEER]
        lx = np.zeros((n_steps, STATE_DIM))
        lxx = np.zeros((n_steps, STATE_DIM, STATE_DIM))

        rows = np.arange(n_steps)
        if self.compiled:
            r_min, _, idx = self._route_compiled(t, pos)
        else:
            res, _, idx = self._route(t, pos)
            r_min = res[rows, idx]
        normal = t.seg_normal[rows, idx]
        heading = t.seg_heading[rows, idx]
        head_res = np.remainder(yaw - heading + math.pi, 2 * math.pi) - math.pi
        ex, ey = pos[:, 0] - t.ego_mean[:, 0], pos[:, 1] - t.ego_mean[:, 1]
        gd = 2.0 * w.decision
        wr = 2.0 * w.route_lateral
        lx[:, S.X] = wr * r_min[:, 0] + gd * (t.ego_p00 * ex + t.ego_p01 * ey)
        lx[:, S.Y] = wr * r_min[:, 1] + gd * (t.ego_p01 * ex + t.ego_p11 * ey)
        lxx[:, S.X, S.X] = wr * normal[:, 0] * normal[:, 0] + gd * t.ego_p00
        hxy = wr * normal[:, 0] * normal[:, 1] + gd * t.ego_p01
        lxx[:, S.X, S.Y] = hxy
        lxx[:, S.Y, S.X] = hxy
        lxx[:, S.Y, S.Y] = wr * normal[:, 1] * normal[:, 1] + gd * t.ego_p11

        tan_st = np.tan(steer)
        inv_l = 1.0 / self.wheelbase_m
        lat = v * v * tan_st * inv_l
        j_v = 2.0 * v * tan_st * inv_l
        j_st = v * v * (1.0 + tan_st * tan_st) * inv_l
        wl = 2.0 * w.lateral_accel
        v_hi, v_lo = _np_relu(v - lim.speed_max_mps), _np_relu(lim.speed_min_mps - v)
        a_hi, a_lo = _np_relu(acc - lim.accel_max_mps2), _np_relu(lim.accel_min_mps2 - acc)
        st_ex = _np_relu(np.abs(steer) - lim.steer_max_rad)
        wlim = 2.0 * w.limits
        lx[:, S.V] = 2.0 * w.speed * (v - t.target_speed) + wl * lat * j_v + wlim * (v_hi - v_lo)
        lx[:, S.YAW] = 2.0 * w.route_heading * head_res
        lx[:, S.ACC] = 2.0 * w.accel * acc + wlim * (a_hi - a_lo)
        lx[:, S.STEER] = 2.0 * w.steer * steer + wl * lat * j_st + wlim * st_ex * np.sign(steer)
        lxx[:, S.V, S.V] = 2.0 * w.speed + wl * j_v * j_v + wlim * ((v_hi > 0) | (v_lo > 0))
        cross = wl * j_v * j_st
        lxx[:, S.V, S.STEER] = cross
        lxx[:, S.STEER, S.V] = cross
        lxx[:, S.YAW, S.YAW] = 2.0 * w.route_heading
        lxx[:, S.ACC, S.ACC] = 2.0 * w.accel + wlim * ((a_hi > 0) | (a_lo > 0))
        lxx[:, S.STEER, S.STEER] = 2.0 * w.steer + wl * j_st * j_st + wlim * (st_ex > 0)

        # collision per circle and agent (chain rule through dp_c/dyaw = d_c (-sin yaw, cos yaw))
        if self.compiled:
            collision_derivative_kernel(np.ascontiguousarray(x), *self._collision_args(t), 2.0 * w.collision, lx, lxx)
            return self._finish_derivatives(t, u, lx, lxx)
        pdx, pdy, dist, hinge = self._collision(t, self.circle_centres(x))
        inv_d = 1.0 / dist
        gx, gy = pdx * inv_d, pdy * inv_d  # dD/dp [S, C, A]
        d = self.circle_offsets[:, None]
        gyaw = gx * (-d * np.sin(yaw)[:, None, None]) + gy * (d * np.cos(yaw)[:, None, None])
        wc = 2.0 * w.collision
        on = (hinge > 0) * wc
        hwc = hinge * wc
        lx[:, S.X] += -(hwc * gx).sum((-1, -2))
        lx[:, S.Y] += -(hwc * gy).sum((-1, -2))
        lx[:, S.YAW] += -(hwc * gyaw).sum((-1, -2))
        cols = ((S.X, gx), (S.Y, gy), (S.YAW, gyaw))
        for m, (i, gi) in enumerate(cols):  # the 6 entries of the symmetric 3x3 Gauss-Newton block
            for j, gj in cols[m:]:
                h = (on * gi * gj).sum((-1, -2))
                lxx[:, i, j] += h
                if i != j:
                    lxx[:, j, i] += h
        return self._finish_derivatives(t, u, lx, lxx)

    def _finish_derivatives(self, t: NumpyCostTargets, u: np.ndarray, lx: np.ndarray, lxx: np.ndarray) -> CostDerivatives:
        """Control terms and the per-step weight."""
        w, wt, n_steps = self.weights, t.weight, u.shape[0]
        lu = np.stack((2.0 * w.jerk * u[:, U.JERK], 2.0 * w.steer_rate * u[:, U.STEER_RATE]), -1)
        luu = np.zeros((n_steps, CONTROL_DIM, CONTROL_DIM))
        luu[:, U.JERK, U.JERK] = 2.0 * w.jerk
        luu[:, U.STEER_RATE, U.STEER_RATE] = 2.0 * w.steer_rate
        return CostDerivatives(lx=lx * wt[:, None], lxx=lxx * wt[:, None, None], lu=lu * wt[:, None],
                               luu=luu * wt[:, None, None])
