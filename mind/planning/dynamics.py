"""Ego dynamics for the contingency planner (DESIGN §6, paper §VI-B).

The discrete kinematic bicycle integrates the state with an explicit Euler step of length
``dt_s``::

    x'     = x + dt * v * cos(yaw)
    y'     = y + dt * v * sin(yaw)
    v'     = v + dt * a
    yaw'   = yaw + dt * v * tan(steer) / wheelbase
    a'     = a + dt * jerk
    steer' = steer + dt * steer_rate

State ``[x, y, v, yaw, a, steer]`` (m, m, m/s, rad, m/s², rad), control ``[jerk, steer_rate]``
(m/s³, rad/s). Optionally (the planner's hard kinematic limits) the new speed is floored,
``v' = max(v', v_floor)``, and the new steering angle clamped, ``steer' = clip(steer', ±steer_limit)``;
the Jacobians are then those of the clamped map (a clamped row does not depend on ``x`` or ``u``;
a value exactly on the bound counts as free, so the solver can leave it). Both models here share
the :class:`Dynamics` protocol so the tree iLQR can also be run on a linear system (used to check it
against the exact finite-horizon LQR solution).

The step is written here once per backend, and nowhere else:

- :func:`bicycle_step` (torch): :meth:`KinematicBicycle.step` and the torch tree rollout
  (:mod:`mind.planning.ilqr.rollout`, compiled by TorchScript) both call it, so they agree bit for bit;
- :func:`bicycle_step_numpy` (numpy float64 arrays): the layer loop of the CPU kernel
  (:class:`mind.planning.ilqr.numpy_kernel.NumpyTreeKernel`);
- :func:`bicycle_step_compiled` (numba, one state): the compiled rollout
  (:func:`mind.planning.ilqr.compiled.rollout_kernel`); the same arithmetic as the numpy form.

The numpy and numba forms compute ``x + cos(yaw) (v dt)`` where the torch form computes
``x + dt (v cos(yaw))`` (and ``sin(yaw)`` as ``cos(yaw - pi/2)``, one trig call for both): the
rounding differs in the last bits (a few ulp of the state per step). ``tests/planning/test_dynamics.py``
checks every form against :meth:`KinematicBicycle.step`. :func:`bicycle_jacobians_numpy` is the
numpy form of :meth:`KinematicBicycle.jacobians` used by the CPU kernel's linearisation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
import torch
from numba import njit

from mind.core.state import CONTROL_DIM, STATE_DIM, S, U
from mind.utils.validate import check_numeric_fields

__all__ = [
    "CONTROL_DIM", "STATE_DIM", "BicycleConfig", "Dynamics", "KinematicBicycle", "LinearDynamics", "S", "U",
    "bicycle_jacobians_numpy", "bicycle_step", "bicycle_step_compiled", "bicycle_step_numpy",
]


@dataclass(frozen=True)
class BicycleConfig:
    """Settings of the kinematic bicycle.

    Attributes:
        dt_s: integration (= planning) step in seconds (upstream 0.2 s).
        wheelbase_m: distance between the axles in metres.
    """

    dt_s: float = 0.2
    wheelbase_m: float = 2.8

    def __post_init__(self) -> None:
        check_numeric_fields(self, "planner dynamics")
        for key in ("dt_s", "wheelbase_m"):
            value = getattr(self, key)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
                raise ValueError(f"planner dynamics.{key} must be a finite positive number, got {value!r}")


@runtime_checkable
class Dynamics(Protocol):
    """A discrete-time system ``x' = f(x, u)`` with analytic Jacobians, batched over leading dims."""

    dt_s: float
    state_dim: int
    control_dim: int

    def step(self, x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        """``x [..., n]``, ``u [..., m]`` -> ``x' [..., n]``."""

    def jacobians(self, x: torch.Tensor, u: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(df/dx [..., n, n], df/du [..., n, m])`` at ``(x, u)``."""


class KinematicBicycle:
    """Discrete kinematic bicycle (module docstring) with analytic Jacobians."""

    state_dim: int = STATE_DIM
    control_dim: int = CONTROL_DIM

    def __init__(self, config: BicycleConfig, steer_limit_rad: float = math.inf,
                 speed_floor_mps: float = -math.inf) -> None:
        """``steer_limit_rad`` (> 0, ``inf``: none) and ``speed_floor_mps`` (``-inf``: none): hard limits."""
        if not (steer_limit_rad > 0) or math.isnan(speed_floor_mps) or speed_floor_mps == math.inf:
            raise ValueError(f"KinematicBicycle: steer_limit_rad must be > 0 and speed_floor_mps < inf, "
                             f"got {steer_limit_rad!r}, {speed_floor_mps!r}")
        self.config = config
        self.dt_s = float(config.dt_s)
        self.wheelbase_m = float(config.wheelbase_m)
        self.steer_limit_rad = float(steer_limit_rad)
        self.speed_floor_mps = float(speed_floor_mps)
        self._phase = torch.tensor([0.0, 0.5 * math.pi], dtype=torch.float64)

    @property
    def clamped(self) -> bool:
        """Whether any hard limit is set."""
        return math.isfinite(self.steer_limit_rad) or math.isfinite(self.speed_floor_mps)

    def free_rows(self, x: torch.Tensor, u: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(speed row free, steer row free)`` float masks ``[...]`` (1: the limit is not active)."""
        v_pre = x[..., S.V] + self.dt_s * x[..., S.ACC]
        st_pre = x[..., S.STEER] + self.dt_s * u[..., U.STEER_RATE]
        return (v_pre >= self.speed_floor_mps).to(x.dtype), (st_pre.abs() <= self.steer_limit_rad).to(x.dtype)

    def step(self, x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        """One Euler step (:func:`bicycle_step`). ``x [..., 6]``, ``u [..., 2]`` -> ``[..., 6]``."""
        return bicycle_step(x, u, self.dt_s, 1.0 / self.wheelbase_m, self._phase.to(dtype=x.dtype, device=x.device),
                            self.steer_limit_rad, self.speed_floor_mps)

    def jacobians(self, x: torch.Tensor, u: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``A = df/dx [..., 6, 6]`` and ``B = df/du [..., 6, 2]`` (constant unless a limit is active)."""
        dt = self.dt_s
        v = x[..., S.V]
        yaw = x[..., S.YAW]
        tan_st = torch.tan(x[..., S.STEER])
        cos_yaw = torch.cos(yaw)
        sin_yaw = torch.sin(yaw)
        batch = x.shape[:-1]
        a_mat = torch.eye(STATE_DIM, dtype=x.dtype, device=x.device).expand(*batch, STATE_DIM, STATE_DIM).clone()
        a_mat[..., S.X, S.V] = dt * cos_yaw
        a_mat[..., S.X, S.YAW] = -dt * v * sin_yaw
        a_mat[..., S.Y, S.V] = dt * sin_yaw
        a_mat[..., S.Y, S.YAW] = dt * v * cos_yaw
        a_mat[..., S.V, S.ACC] = dt
        a_mat[..., S.YAW, S.V] = dt * tan_st / self.wheelbase_m
        a_mat[..., S.YAW, S.STEER] = dt * v * (1.0 + tan_st * tan_st) / self.wheelbase_m
        b_mat = torch.zeros(*batch, STATE_DIM, CONTROL_DIM, dtype=x.dtype, device=x.device)
        b_mat[..., S.ACC, U.JERK] = dt
        b_mat[..., S.STEER, U.STEER_RATE] = dt
        if self.clamped:
            v_free, st_free = self.free_rows(x, u)
            a_mat[..., S.V, :] *= v_free[..., None]
            a_mat[..., S.STEER, :] *= st_free[..., None]
            b_mat[..., S.STEER, :] *= st_free[..., None]
        return a_mat, b_mat


def bicycle_step(x: torch.Tensor, u: torch.Tensor, dt_s: float, inv_wheelbase: float, phase: torch.Tensor,
                 steer_limit: float, speed_floor: float) -> torch.Tensor:
    """One Euler step of the bicycle (module docstring), torch: ``x [..., 6]``, ``u [..., 2]`` -> ``[..., 6]``.

    ``dt_s`` s, ``inv_wheelbase`` 1/m; ``phase = (0, pi/2)`` in ``x``'s dtype gives ``(cos(yaw), sin(yaw))``
    as ``cos(yaw - phase)``. The new speed is floored at ``speed_floor`` (m/s, ``-inf``: none) and the
    new steering angle clamped to ``±steer_limit`` (rad, ``inf``: none; a clamp to infinite bounds
    leaves every value as it is). TorchScript compiles it inside the tree rollout, which is why the
    indices are read as ``S.V.value``.
    """
    v = x[..., S.V.value : S.V.value + 1]
    heading = torch.cos(x[..., S.YAW.value : S.YAW.value + 1] - phase)
    yaw_rate = torch.tan(x[..., S.STEER.value : S.STEER.value + 1]) * v * inv_wheelbase
    rate = torch.cat((heading * v, x[..., S.ACC.value : S.ACC.value + 1], yaw_rate, u), dim=-1)
    out = torch.add(x, rate, alpha=dt_s)
    return torch.cat((out[..., : S.V.value], out[..., S.V.value : S.V.value + 1].clamp_min(speed_floor),
                      out[..., S.V.value + 1 : S.STEER.value],
                      out[..., S.STEER.value :].clamp(-steer_limit, steer_limit)), dim=-1)


def bicycle_step_numpy(xp: np.ndarray, u: np.ndarray, dt_s: float, inv_wheelbase: float, steer_limit: float,
                       speed_floor: float, out: np.ndarray) -> np.ndarray:
    """One Euler step, numpy float64, in place into ``out [..., 6]`` from ``xp [..., 6]``, ``u [..., 2]``.

    Units and limits as :func:`bicycle_step`; ``np.maximum`` / ``np.minimum`` keep a NaN a NaN (the
    solver's divergence test). Returns ``out``.
    """
    vdt = xp[..., S.V] * dt_s
    yaw = xp[..., S.YAW]
    out[..., S.X] = xp[..., S.X] + np.cos(yaw) * vdt
    out[..., S.Y] = xp[..., S.Y] + np.sin(yaw) * vdt
    np.maximum(xp[..., S.V] + dt_s * xp[..., S.ACC], speed_floor, out=out[..., S.V])
    out[..., S.YAW] = yaw + np.tan(xp[..., S.STEER]) * vdt * inv_wheelbase
    out[..., S.ACC :] = xp[..., S.ACC :] + dt_s * u  # (a, steer) integrate (jerk, steer_rate)
    steer = out[..., S.STEER]
    np.minimum(steer, steer_limit, out=steer)  # two ufuncs: cheaper than np.clip's wrapper
    np.maximum(steer, -steer_limit, out=steer)
    return out


@njit(cache=True, nogil=True, error_model="numpy")
def bicycle_step_compiled(x, y, v, yaw, acc, steer, jerk, steer_rate, dt_s, inv_wheelbase, steer_limit,
                          speed_floor):  # pragma: no cover - compiled
    """One Euler step of one state, numba: the state's six and the control's two numbers in, the new
    state's six out (as a tuple). Same arithmetic as :func:`bicycle_step_numpy`."""
    vdt = v * dt_s
    v_new = v + dt_s * acc
    if v_new < speed_floor:  # comparisons, not min/max: a NaN stays NaN (divergence test)
        v_new = speed_floor
    steer_new = steer + dt_s * steer_rate
    if steer_new > steer_limit:
        steer_new = steer_limit
    elif steer_new < -steer_limit:
        steer_new = -steer_limit
    return (x + math.cos(yaw) * vdt, y + math.sin(yaw) * vdt, v_new, yaw + math.tan(steer) * vdt * inv_wheelbase,
            acc + dt_s * jerk, steer_new)


def bicycle_jacobians_numpy(x: np.ndarray, u: np.ndarray, dt_s: float, inv_wheelbase: float, steer_limit: float,
                            speed_floor: float, a_out: np.ndarray, b_diag_out: np.ndarray) -> None:
    """:meth:`KinematicBicycle.jacobians` in numpy float64, in place, at ``x [S, 6]``, ``u [S, 2]``.

    ``a_out [S, n, n]`` (``n >= 6``; the tree iLQR's augmented ``[[A, 0], [0, 1]]``) must start as the
    identity with ``a_out[:, S.V, S.ACC] = dt_s``: only the entries that depend on ``(x, u)`` are
    written (a clamped row keeps neither its diagonal nor its ``dt`` entry). ``B`` is diagonal in
    the (acceleration, steering) rows: ``b_diag_out [S, 2]`` gets ``dt_s`` on the jerk column (kept)
    and ``dt_s`` times the steering row's free flag on the steer-rate column.
    """
    dt = dt_s
    v, yaw, tan_st = x[:, S.V], x[:, S.YAW], np.tan(x[:, S.STEER])
    cos_yaw, sin_yaw = np.cos(yaw), np.sin(yaw)
    a_out[:, S.X, S.V] = dt * cos_yaw
    a_out[:, S.X, S.YAW] = -dt * v * sin_yaw
    a_out[:, S.Y, S.V] = dt * sin_yaw
    a_out[:, S.Y, S.YAW] = dt * v * cos_yaw
    a_out[:, S.YAW, S.V] = dt * tan_st * inv_wheelbase
    a_out[:, S.YAW, S.STEER] = dt * v * (1.0 + tan_st * tan_st) * inv_wheelbase
    # hard limits: a clamped row depends on neither the state nor the control
    v_free = (v + dt * x[:, S.ACC] >= speed_floor).astype(np.float64)
    st_free = (np.abs(x[:, S.STEER] + dt * u[:, U.STEER_RATE]) <= steer_limit).astype(np.float64)
    a_out[:, S.V, S.V] = v_free
    a_out[:, S.V, S.ACC] = dt * v_free
    a_out[:, S.STEER, S.STEER] = st_free
    b_diag_out[:, U.STEER_RATE] = dt * st_free


class LinearDynamics:
    """Time-invariant linear system ``x' = A x + B u`` (used for exactness checks against LQR).

    Args:
        a_matrix: ``[n, n]``.
        b_matrix: ``[n, m]``.
        dt_s: nominal step length in seconds (only reported, not used by the map).
    """

    def __init__(self, a_matrix: torch.Tensor, b_matrix: torch.Tensor, dt_s: float = 0.2) -> None:
        a_matrix = torch.as_tensor(a_matrix)
        b_matrix = torch.as_tensor(b_matrix)
        if a_matrix.ndim != 2 or a_matrix.shape[0] != a_matrix.shape[1]:
            raise ValueError(f"LinearDynamics: A must be square [n, n], got {tuple(a_matrix.shape)}")
        if b_matrix.ndim != 2 or b_matrix.shape[0] != a_matrix.shape[0]:
            raise ValueError(f"LinearDynamics: B must be [n, m] with n={a_matrix.shape[0]}, got {tuple(b_matrix.shape)}")
        self.a_matrix = a_matrix
        self.b_matrix = b_matrix
        self.dt_s = float(dt_s)
        self.state_dim = int(a_matrix.shape[0])
        self.control_dim = int(b_matrix.shape[1])

    def step(self, x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        a = self.a_matrix.to(dtype=x.dtype, device=x.device)
        b = self.b_matrix.to(dtype=x.dtype, device=x.device)
        return x @ a.T + u @ b.T

    def jacobians(self, x: torch.Tensor, u: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        a = self.a_matrix.to(dtype=x.dtype, device=x.device)
        b = self.b_matrix.to(dtype=x.dtype, device=x.device)
        batch = x.shape[:-1]
        return a.expand(*batch, *a.shape).clone(), b.expand(*batch, *b.shape).clone()
