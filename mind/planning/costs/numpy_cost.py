"""The MIND step cost (:mod:`mind.planning.costs`) and its derivatives in numpy float64.

Used by the tree iLQR on the CPU (:mod:`mind.planning.ilqr.numpy_kernel`), where numpy's
per-operation overhead (about 1 µs) is several times smaller than torch's on these small arrays.
Same formulas as :class:`~mind.planning.costs.torch_cost.MindCost` (checked equal to it in
``tests/planning/test_costs.py``); with ``compiled`` the value and the derivatives each run as one
compiled pass over the steps (:mod:`mind.planning.costs.compiled`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import numpy as np
import torch

from mind.core.state import CONTROL_DIM, STATE_DIM, S, U
from mind.planning.costs.compiled import step_derivative_kernel, step_value_kernel
from mind.planning.costs.torch_cost import CostDerivatives, CostTargets, MindCost

#: Agent precisions worse conditioned than this are never skipped by the compiled kernels (their
#: rounding grows with the condition number; the planners' covariances are far better conditioned).
MAX_PRUNED_CONDITION = 1e6


@dataclass(frozen=True)
class NumpyCostTargets:
    """:class:`CostTargets` as numpy arrays (same fields and shapes), for the CPU solver path.

    ``ego_prec`` is stored as its three entries ``p00, p01, p11`` (``[S]`` each), ``agent_prec``
    likewise (``[S, A]`` each); all float64. Three arrays derived from them (computed here, so that
    ``dataclasses.replace`` keeps them in step) let the compiled kernels skip what cannot matter
    (:mod:`mind.planning.costs.compiled`): route segment midpoints ``seg_mid [S, K, 2]`` and half
    lengths ``seg_half [S, K]``, and ``agent_reach_scale [S, A]``, ``1 / sqrt`` of the smaller
    eigenvalue of each agent precision (enlarged by 1e-9; ``inf``, nothing skipped, where that
    eigenvalue is not positive or not finite or the precision's condition number exceeds
    :data:`MAX_PRUNED_CONDITION`, where rounding could reach the margin).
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
    seg_mid: np.ndarray = field(init=False, repr=False)
    seg_half: np.ndarray = field(init=False, repr=False)
    agent_reach_scale: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.init and getattr(self, f.name).dtype != np.float64:
                raise ValueError(f"cost target {f.name}: expected float64, got {getattr(self, f.name).dtype}")
        active = self.agent_active
        if not np.all((active >= 0.0) & (active <= 1.0)):
            raise ValueError("cost target agent_active: expected a mask in [0, 1]")
        p00, p01, p11 = self.agent_p00, self.agent_p01, self.agent_p11
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            # the smaller eigenvalue as det / larger one (no cancellation), shrunk by 1e-9 against rounding
            lam_max = 0.5 * (p00 + p11 + np.sqrt((p00 - p11) ** 2 + 4.0 * p01 * p01))
            lam_min = (p00 * p11 - p01 * p01) / lam_max
            ok = np.isfinite(lam_min) & (lam_min > 0) & (lam_max <= MAX_PRUNED_CONDITION * lam_min)
            reach = np.where(ok, 1.0 / np.sqrt(lam_min * (1.0 - 1e-9)), np.inf)
        object.__setattr__(self, "seg_mid", self.seg_start + 0.5 * self.seg_dir)
        object.__setattr__(self, "seg_half", 0.5 * np.sqrt((self.seg_dir * self.seg_dir).sum(-1)))
        object.__setattr__(self, "agent_reach_scale", np.ascontiguousarray(reach))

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
        self.compiled = compiled  # value and derivatives as one compiled pass each (mind.planning.costs.compiled)
        w, lim = cost.weights, cost.limits
        self._kernel_weights = np.array([w.route_lateral, w.route_heading, w.speed, w.accel, w.jerk, w.steer_rate, w.steer,
                                        w.lateral_accel, w.limits, w.decision, w.collision], dtype=np.float64)
        self._kernel_limits = np.array([lim.speed_min_mps, lim.speed_max_mps, lim.accel_min_mps2, lim.accel_max_mps2,
                                       lim.steer_max_rad], dtype=np.float64)

    def _collision_args(self, t: NumpyCostTargets) -> tuple:
        shapes = (t.agent_mean.shape[:2], t.agent_active.shape, t.agent_reach_scale.shape)
        if any(shape != t.agent_p00.shape for shape in shapes):
            raise ValueError(f"agent targets {t.agent_mean.shape}, {t.agent_p00.shape}, {t.agent_active.shape}, "
                             f"{t.agent_reach_scale.shape} disagree")
        return (np.ascontiguousarray(self.circle_offsets, dtype=np.float64), t.agent_mean, t.agent_p00, t.agent_p01,
                t.agent_p11, np.ascontiguousarray(t.agent_active, dtype=np.float64), t.agent_reach_scale,
                float(self.d_bnd),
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
        if self.compiled:
            return self._value_compiled(t, x, u)
        w, lim = self.weights, self.limits
        pos = x[..., S.X : S.Y + 1]
        v, yaw, acc, steer = x[..., S.V], x[..., S.YAW], x[..., S.ACC], x[..., S.STEER]
        _, d2min, idx = self._route(t, pos)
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
        _, _, _, hinge = self._collision(t, self.circle_centres(x))
        col = (hinge * hinge).sum((-1, -2))
        total = total + w.limits * excess + w.decision * decision + w.collision * col
        return total * t.weight

    @staticmethod
    def _check_compiled_inputs(t: NumpyCostTargets, x: np.ndarray, u: np.ndarray) -> None:
        """The shapes the compiled kernels read without bounds checks: one error naming each mismatch."""
        n_steps, segs = x.shape[-2], t.seg_start.shape[:2]
        expected = {
            "states": (x.shape, x.shape[:-1] + (STATE_DIM,)), "controls": (u.shape, x.shape[:-1] + (CONTROL_DIM,)),
            **{k: (getattr(t, k).shape, (n_steps,)) for k in ("weight", "target_speed", "ego_p00", "ego_p01", "ego_p11")},
            "ego_mean": (t.ego_mean.shape, (n_steps, 2)), "seg_start": (t.seg_start.shape, (n_steps, segs[1], 2)),
            "seg_dir": (t.seg_dir.shape, segs + (2,)), "seg_normal": (t.seg_normal.shape, segs + (2,)),
            "seg_inv_len2": (t.seg_inv_len2.shape, segs), "seg_heading": (t.seg_heading.shape, segs),
            "seg_mid": (t.seg_mid.shape, segs + (2,)), "seg_half": (t.seg_half.shape, segs),
        }
        bad = [f"{k} {got} (expected {want})" for k, (got, want) in expected.items() if got != want]
        if bad:
            raise ValueError(f"compiled MIND cost inputs disagree with {n_steps} steps: " + "; ".join(bad))

    def _step_args(self, t: NumpyCostTargets) -> tuple:
        """The per-step targets, collision data, weights and limits both compiled kernels read, in their order."""
        return (t.seg_start, t.seg_dir, t.seg_inv_len2, np.ascontiguousarray(t.seg_heading), t.seg_mid, t.seg_half,
                t.target_speed,
                t.ego_mean, t.ego_p00, t.ego_p01, t.ego_p11, t.weight, *self._collision_args(t), self._kernel_weights,
                self._kernel_limits)

    def _value_compiled(self, t: NumpyCostTargets, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """:meth:`value` as one compiled pass over the steps (:func:`step_value_kernel`)."""
        self._check_compiled_inputs(t, x, u)
        flat_x = np.ascontiguousarray(x.reshape(-1, *x.shape[-2:]), dtype=np.float64)
        flat_u = np.ascontiguousarray(u.reshape(-1, *u.shape[-2:]), dtype=np.float64)
        out = np.empty(flat_x.shape[:-1])
        step_value_kernel(flat_x, flat_u, np.tan(flat_x[..., S.STEER]), *self._step_args(t), self.wheelbase_m, out)
        return out.reshape(x.shape[:-1])

    def derivatives(self, t: NumpyCostTargets, x: np.ndarray, u: np.ndarray) -> CostDerivatives:
        """Weighted gradient and Gauss–Newton Hessian (numpy arrays in a :class:`CostDerivatives`)."""
        if self.compiled:
            return self._derivatives_compiled(t, x, u)
        w, lim = self.weights, self.limits
        n_steps = x.shape[0]
        pos = x[:, S.X : S.Y + 1]
        v, yaw, acc, steer = x[:, S.V], x[:, S.YAW], x[:, S.ACC], x[:, S.STEER]
        lx = np.zeros((n_steps, STATE_DIM))
        lxx = np.zeros((n_steps, STATE_DIM, STATE_DIM))

        rows = np.arange(n_steps)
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

    def _derivatives_compiled(self, t: NumpyCostTargets, x: np.ndarray, u: np.ndarray) -> CostDerivatives:
        """:meth:`derivatives` as one compiled pass over the steps (:func:`step_derivative_kernel`)."""
        self._check_compiled_inputs(t, x, u)
        n_steps = x.shape[0]
        lx, lxx = np.zeros((n_steps, STATE_DIM)), np.zeros((n_steps, STATE_DIM, STATE_DIM))
        lu, luu = np.zeros((n_steps, CONTROL_DIM)), np.zeros((n_steps, CONTROL_DIM, CONTROL_DIM))
        x = np.ascontiguousarray(x, dtype=np.float64)
        step_derivative_kernel(x, np.ascontiguousarray(u, dtype=np.float64), np.tan(x[:, S.STEER]),
                               np.ascontiguousarray(t.seg_normal), *self._step_args(t), 1.0 / self.wheelbase_m,
                               lx, lxx, lu, luu)
        return CostDerivatives(lx=lx, lxx=lxx, lu=lu, luu=luu)

    def _finish_derivatives(self, t: NumpyCostTargets, u: np.ndarray, lx: np.ndarray, lxx: np.ndarray) -> CostDerivatives:
        """Control terms and the per-step weight."""
        w, wt, n_steps = self.weights, t.weight, u.shape[0]
        lu = np.stack((2.0 * w.jerk * u[:, U.JERK], 2.0 * w.steer_rate * u[:, U.STEER_RATE]), -1)
        luu = np.zeros((n_steps, CONTROL_DIM, CONTROL_DIM))
        luu[:, U.JERK, U.JERK] = 2.0 * w.jerk
        luu[:, U.STEER_RATE, U.STEER_RATE] = 2.0 * w.steer_rate
        return CostDerivatives(lx=lx * wt[:, None], lxx=lxx * wt[:, None, None], lu=lu * wt[:, None],
                               luu=luu * wt[:, None, None])
