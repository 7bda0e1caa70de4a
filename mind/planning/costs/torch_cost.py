"""The MIND step cost (formulas: :mod:`mind.planning.costs`) in torch, with analytic gradients and
Gauss–Newton Hessians, for a :class:`~mind.planning.trajectory_tree.TrajectoryTreeProblem` on any
device and dtype.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from mind.core.state import CONTROL_DIM, STATE_DIM, S, U
from mind.planning.costs.config import CostWeights, KinematicLimits
from mind.planning.trajectory_tree import TrajectoryTreeProblem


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
    """The MIND step cost (:mod:`mind.planning.costs`) for a :class:`TrajectoryTreeProblem`."""

    def __init__(self, weights: CostWeights, limits: KinematicLimits, wheelbase_m: float) -> None:
        self.weights = weights
        self.limits = limits
        self.wheelbase_m = float(wheelbase_m)
        self.d_bnd = weights.mahalanobis_bound
        self.circle_offsets = np.asarray(weights.ego_circle_offsets_m, dtype=np.float64)  # [C] m

    def circle_centres(self, x: torch.Tensor) -> torch.Tensor:
        """Ego footprint circle centres ``[..., S, C, 2]`` of states ``x [..., S, 6]`` (:mod:`mind.planning.costs`)."""
        d = torch.as_tensor(self.circle_offsets, dtype=x.dtype, device=x.device)
        yaw = x[..., S.YAW]
        heading = torch.stack((torch.cos(yaw), torch.sin(yaw)), -1)  # [..., S, 2]
        return x[..., None, S.X : S.Y + 1] + d[:, None] * heading[..., None, :]

    # ------------------------------------------------------------------ preparation
    def footprint_inflation(self, problem: TrajectoryTreeProblem) -> torch.Tensor:
        """``[S, A, 2, 2]`` covariance added for the two footprints (:mod:`mind.planning.costs`): the oriented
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
