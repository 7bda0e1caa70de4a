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
a value exactly on the bound counts as free, so the solver can leave it). Both models here share the :class:`Dynamics` protocol so the tree iLQR can also be
run on a linear system (used to check it against the exact finite-horizon LQR solution).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import torch

from mind.core.state import CONTROL_DIM, STATE_DIM, S, U

__all__ = ["CONTROL_DIM", "STATE_DIM", "BicycleConfig", "Dynamics", "KinematicBicycle", "LinearDynamics", "S", "U"]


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
        """One Euler step. ``x [..., 6]``, ``u [..., 2]`` -> ``[..., 6]``."""
        v = x[..., S.V : S.V + 1]
        # (cos(yaw), sin(yaw)) as cos(yaw - (0, pi/2)): one trig call for both
        heading = torch.cos(x[..., S.YAW : S.YAW + 1] - self._phase.to(dtype=x.dtype, device=x.device))
        yaw_rate = torch.tan(x[..., S.STEER : S.STEER + 1]) * v * (1.0 / self.wheelbase_m)
        rate = torch.cat((heading * v, x[..., S.ACC : S.ACC + 1], yaw_rate, u), dim=-1)
        out = torch.add(x, rate, alpha=self.dt_s)
        if self.clamped:
            out = torch.cat((out[..., : S.V], out[..., S.V : S.V + 1].clamp_min(self.speed_floor_mps),
                             out[..., S.V + 1 : S.STEER],
                             out[..., S.STEER :].clamp(-self.steer_limit_rad, self.steer_limit_rad)), dim=-1)
        return out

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
