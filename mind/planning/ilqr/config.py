"""Settings of the tree iLQR (``conf/planner/optim/ilqr.yaml``: the ``ilqr`` node and its children).

:class:`SolverConfig` (iterations, line search, regularisation, backend), :class:`FallbackConfig`
(braking plan and sanity bounds) and :class:`ILQRConfig`, which bundles them with the bicycle
(:class:`~mind.planning.dynamics.BicycleConfig`), the kinematic limits and the cost weights
(:mod:`mind.planning.costs`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import torch

from mind.planning.costs.config import CostWeights, KinematicLimits
from mind.planning.dynamics import BicycleConfig
from mind.utils.validate import check_numeric_fields

_DTYPES = {"float64": torch.float64, "float32": torch.float32}


@dataclass(frozen=True)
class SolverConfig:
    """iLQR settings.

    Attributes:
        max_iterations: iteration cap per solve.
        rel_tolerance: converged when the relative cost decrease of an accepted step (or the
            predicted decrease of a full step) falls below this.
        line_search_steps: step sizes, largest first.
        line_search: ``backtracking`` (default: each tree takes the first step that passes the
            Armijo test; the CPU kernel rolls out the full step, then the shorter ones together, the
            torch path one after the other, so a full step costs one rollout) or
            ``parallel`` (all steps rolled out together and each tree takes the lowest passing cost;
            more work per iteration but no sequential dependence, for wide GPU batches).
        armijo: accepted if actual decrease > armijo * predicted decrease.
        reg_init, reg_min, reg_max, reg_factor: Levenberg–Marquardt ``mu`` on ``Q_uu``.
        dtype: ``float64`` (default) or ``float32``.
        backend: ``auto`` (default: the numpy float64 kernel for float64 problems on the CPU with
            the kinematic bicycle and :class:`MindCost`, torch otherwise) or ``torch`` (always torch).
        compiled: in the numpy kernel, run the rollout and the backward pass as compiled step loops
            (:mod:`mind.planning.ilqr.compiled`, numba) instead of one numpy operation per time layer; same
            arithmetic, a fraction of the per-layer overhead.
        seed_steer_rate: steer rate (rad/s) of the default start (otherwise zero controls). A
            zero-steer start on a mirror-symmetric problem (an agent straight ahead on the route) sits
            on a stationary point of the steering that the Gauss-Newton model cannot leave; a tiny
            constant steer rate breaks the symmetry (0 disables it).
        hard_limits: the default kinematic bicycle clamps its steering angle to
            ``±limits.steer_max_rad`` and floors its speed at ``limits.speed_min_mps`` in every
            rollout (box-constrained iLQR: clamped rows get zero Jacobians), so no solution can leave
            them whatever the other costs ask; the squared-hinge barriers still shape the approach.
    """

    max_iterations: int = 30
    rel_tolerance: float = 1e-4
    line_search_steps: tuple[float, ...] = (1.0, 0.5, 0.25, 0.1, 0.03)
    line_search: str = "backtracking"
    armijo: float = 1e-4
    reg_init: float = 1e-6
    reg_min: float = 1e-9
    reg_max: float = 1e8
    reg_factor: float = 10.0
    dtype: str = "float64"
    backend: str = "auto"
    compiled: bool = True
    seed_steer_rate: float = 1e-3
    hard_limits: bool = True

    def __post_init__(self) -> None:
        check_numeric_fields(self, "planner solver")
        if not isinstance(self.compiled, bool):
            raise ValueError(f"planner solver.compiled must be a bool, got {self.compiled!r}")
        if not isinstance(self.hard_limits, bool):
            raise ValueError(f"planner solver.hard_limits must be a bool, got {self.hard_limits!r}")
        object.__setattr__(self, "line_search_steps", tuple(float(a) for a in self.line_search_steps))
        if isinstance(self.max_iterations, bool) or not isinstance(self.max_iterations, int) or self.max_iterations < 1:
            raise ValueError(f"planner solver.max_iterations must be an int >= 1, got {self.max_iterations!r}")
        if not self.line_search_steps or any(not (0 < a <= 1) for a in self.line_search_steps):
            raise ValueError(f"planner solver.line_search_steps must be non-empty values in (0, 1], got {self.line_search_steps}")
        if not isinstance(self.seed_steer_rate, (int, float)) or not math.isfinite(self.seed_steer_rate) \
                or abs(self.seed_steer_rate) > 0.1:
            raise ValueError(f"planner solver.seed_steer_rate must be a finite number in [-0.1, 0.1] rad/s, "
                             f"got {self.seed_steer_rate!r}")
        for key in ("rel_tolerance", "armijo", "reg_init", "reg_min", "reg_max"):
            value = getattr(self, key)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
                raise ValueError(f"planner solver.{key} must be a finite number >= 0, got {value!r}")
        if not (isinstance(self.reg_factor, (int, float)) and self.reg_factor > 1):
            raise ValueError(f"planner solver.reg_factor must be > 1, got {self.reg_factor!r}")
        if self.dtype not in _DTYPES:
            raise ValueError(f"planner solver.dtype must be one of {sorted(_DTYPES)}, got {self.dtype!r}")
        if self.line_search not in ("backtracking", "parallel"):
            raise ValueError(f"planner solver.line_search must be 'backtracking' or 'parallel', got {self.line_search!r}")
        if self.backend not in ("auto", "torch"):
            raise ValueError(f"planner solver.backend must be 'auto' or 'torch', got {self.backend!r}")

    @property
    def torch_dtype(self) -> torch.dtype:
        return _DTYPES[self.dtype]


@dataclass(frozen=True)
class FallbackConfig:
    """Braking fallback and sanity bounds (a start or a solution outside them is rejected).

    Attributes:
        brake_decel_mps2: comfortable deceleration of the braking plan (> 0).
        max_speed_mps: |speed| bound on start and solution states.
        max_abs_accel_mps2: |acceleration| bound on start and solution states.
        max_abs_steer_rad: |steering angle| bound on start and solution states.
    """

    brake_decel_mps2: float = 3.0
    max_speed_mps: float = 40.0
    max_abs_accel_mps2: float = 15.0
    max_abs_steer_rad: float = 0.8

    def __post_init__(self) -> None:
        check_numeric_fields(self, "planner fallback")
        for key in ("brake_decel_mps2", "max_speed_mps", "max_abs_accel_mps2", "max_abs_steer_rad"):
            value = getattr(self, key)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
                raise ValueError(f"planner fallback.{key} must be a finite number > 0, got {value!r}")


@dataclass(frozen=True)
class ILQRConfig:
    """Everything the tree iLQR needs (``conf/planner/optim/ilqr.yaml``: ``ilqr`` node)."""

    dynamics: BicycleConfig = field(default_factory=BicycleConfig)
    limits: KinematicLimits = field(default_factory=KinematicLimits)
    costs: CostWeights = field(default_factory=CostWeights)
    solver: SolverConfig = field(default_factory=SolverConfig)
    fallback: FallbackConfig = field(default_factory=FallbackConfig)

    def __post_init__(self) -> None:
        for key, kind in (("dynamics", BicycleConfig), ("limits", KinematicLimits), ("costs", CostWeights),
                          ("solver", SolverConfig), ("fallback", FallbackConfig)):
            if not isinstance(getattr(self, key), kind):
                raise TypeError(f"planner ilqr.{key} must be a {kind.__name__} (a `_target_` node), "
                                f"got {type(getattr(self, key)).__name__}")
