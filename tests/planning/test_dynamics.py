"""Kinematic bicycle: one step by hand, Jacobians against finite differences and jacrev."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from mind.core.state import S, U
from mind.planning.dynamics import BicycleConfig, KinematicBicycle, LinearDynamics


@pytest.fixture
def bicycle() -> KinematicBicycle:
    return KinematicBicycle(BicycleConfig(dt_s=0.2, wheelbase_m=2.8))


def test_step_matches_hand_computation(bicycle: KinematicBicycle) -> None:
    x = torch.tensor([1.0, 2.0, 5.0, 0.3, -1.0, 0.1], dtype=torch.float64)
    u = torch.tensor([0.5, -0.2], dtype=torch.float64)
    nxt = bicycle.step(x, u)
    dt = 0.2
    expected = [
        1.0 + dt * 5.0 * math.cos(0.3),
        2.0 + dt * 5.0 * math.sin(0.3),
        5.0 + dt * -1.0,
        0.3 + dt * 5.0 * math.tan(0.1) / 2.8,
        -1.0 + dt * 0.5,
        0.1 + dt * -0.2,
    ]
    np.testing.assert_allclose(nxt.numpy(), expected, rtol=0, atol=1e-14)
    assert S.STEER == 5 and U.STEER_RATE == 1


def test_jacobians_match_finite_differences_and_jacrev(bicycle: KinematicBicycle) -> None:
    gen = torch.Generator().manual_seed(0)
    x = torch.randn(7, 6, generator=gen, dtype=torch.float64)
    x[:, S.V] = 8 * torch.rand(7, generator=gen, dtype=torch.float64)
    x[:, S.STEER] = 0.4 * torch.rand(7, generator=gen, dtype=torch.float64) - 0.2
    u = torch.randn(7, 2, generator=gen, dtype=torch.float64)
    a_mat, b_mat = bicycle.jacobians(x, u)
    eps = 1e-6
    for i in range(6):
        d = torch.zeros(6, dtype=torch.float64)
        d[i] = eps
        fd = (bicycle.step(x + d, u) - bicycle.step(x - d, u)) / (2 * eps)
        torch.testing.assert_close(a_mat[..., :, i], fd, rtol=0, atol=1e-8)
    for j in range(2):
        d = torch.zeros(2, dtype=torch.float64)
        d[j] = eps
        fd = (bicycle.step(x, u + d) - bicycle.step(x, u - d)) / (2 * eps)
        torch.testing.assert_close(b_mat[..., :, j], fd, rtol=0, atol=1e-8)
    jac_x = torch.vmap(torch.func.jacrev(bicycle.step, argnums=(0, 1)))(x, u)
    torch.testing.assert_close(a_mat, jac_x[0], rtol=0, atol=1e-12)
    torch.testing.assert_close(b_mat, jac_x[1], rtol=0, atol=1e-12)


def test_linear_dynamics_and_config_validation() -> None:
    a = torch.eye(3, dtype=torch.float64) * 0.5
    b = torch.ones(3, 1, dtype=torch.float64)
    lin = LinearDynamics(a, b)
    x = torch.tensor([[2.0, 4.0, 6.0]], dtype=torch.float64)
    u = torch.tensor([[1.0]], dtype=torch.float64)
    torch.testing.assert_close(lin.step(x, u), torch.tensor([[2.0, 3.0, 4.0]], dtype=torch.float64))
    ja, jb = lin.jacobians(x, u)
    torch.testing.assert_close(ja[0], a)
    torch.testing.assert_close(jb[0], b)
    with pytest.raises(ValueError, match="dynamics.dt_s"):
        BicycleConfig(dt_s=0.0)
    with pytest.raises(ValueError, match="B must be"):
        LinearDynamics(a, torch.ones(2, 1))


def test_hard_limits_clamp_and_give_the_clamped_jacobians() -> None:
    bike = KinematicBicycle(BicycleConfig(dt_s=0.2, wheelbase_m=2.8), steer_limit_rad=0.2, speed_floor_mps=0.0)
    # rows: steer pushed past +limit, speed pushed below 0, both free
    x = torch.tensor([[0.0, 0.0, 3.0, 0.1, 0.5, 0.15], [1.0, 2.0, 0.3, -0.2, -4.0, 0.0], [0.0, 0.0, 2.0, 0.0, 0.2, 0.05]],
                     dtype=torch.float64)
    u = torch.tensor([[0.0, 1.0], [0.5, -0.5], [0.3, 0.2]], dtype=torch.float64)
    nxt = bike.step(x, u)
    assert float(nxt[0, S.STEER]) == 0.2 and float(nxt[1, S.V]) == 0.0
    free = KinematicBicycle(BicycleConfig(dt_s=0.2, wheelbase_m=2.8)).step(x, u)
    torch.testing.assert_close(nxt[2], free[2], rtol=0, atol=0)
    a_mat, b_mat = bike.jacobians(x, u)
    assert float(a_mat[0, S.STEER].abs().sum()) == 0.0 and float(b_mat[0, S.STEER].abs().sum()) == 0.0
    assert float(a_mat[1, S.V].abs().sum()) == 0.0
    jac = torch.vmap(torch.func.jacrev(bike.step, argnums=(0, 1)))(x, u)
    torch.testing.assert_close(a_mat, jac[0], rtol=0, atol=1e-12)
    torch.testing.assert_close(b_mat, jac[1], rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="steer_limit_rad"):
        KinematicBicycle(BicycleConfig(), steer_limit_rad=0.0)


# ---------------------------------------------------------------------- every backend's bicycle step
# The torch tree rollout calls bicycle_step, the step KinematicBicycle.step calls: bit for bit. The numpy
# and numba forms compute x + cos(yaw) (v dt) instead of x + dt (v cos(yaw)) and sin(yaw) instead of
# cos(yaw - pi/2): a few ulp of each state entry per step, so they are compared at 1e-12 relative after
# one step (and 1e-10 after a 25-step rollout, where the rounding differences are carried along); the
# numba form has the numpy form's arithmetic, compared bit for bit where numpy's and libm's sin, cos and
# tan agree (the same ulp bound otherwise).
_LIMITS = [(math.inf, -math.inf), (0.2, 0.0), (0.5, -1.0)]


def _random_states(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    x = np.stack([rng.uniform(-200, 200, n), rng.uniform(-200, 200, n), rng.uniform(-2, 25, n),
                  rng.uniform(-math.pi, math.pi, n), rng.uniform(-6, 6, n), rng.uniform(-0.6, 0.6, n)], -1)
    u = np.stack([rng.normal(0.0, 3.0, n), rng.normal(0.0, 1.0, n)], -1)
    return x, u


def _chain_problem(x0: np.ndarray, n_steps: int, dt_s: float):
    """One single-segment tree of ``n_steps`` steps per root state."""
    from mind.planning.trajectory_tree import TrajectoryTreeProblem

    n = len(x0)
    return TrajectoryTreeProblem.from_segments(
        x0=x0, parent=[-1] * n, num_steps=[n_steps] * n, prob=[1.0] * n, ego_mean=np.zeros((n * n_steps, 2)),
        ego_cov=np.tile(np.eye(2), (n * n_steps, 1, 1)), route=np.array([[0.0, 0.0], [1.0, 0.0]]), target_speed=0.0,
        dt_s=dt_s)


def _backends(x0: np.ndarray, u: np.ndarray, n_steps: int, steer_limit: float, speed_floor: float) -> dict[str, np.ndarray]:
    """States ``[B, T, 6]`` of every backend's rollout of the controls ``u [B, T, 2]`` from ``x0 [B, 6]``."""
    from mind.planning.ilqr import ILQRConfig, TreeILQR
    from mind.planning.ilqr.numpy_kernel import NumpyTreeKernel

    cfg = BicycleConfig(dt_s=0.2, wheelbase_m=2.8)
    bike = KinematicBicycle(cfg, steer_limit_rad=steer_limit, speed_floor_mps=speed_floor)
    problem = _chain_problem(x0, n_steps, cfg.dt_s)
    # controls in step order (steps are sorted by time: step s is row input_step[s] of the segment-major input)
    rows = u.reshape(-1, 2)
    u_steps = np.empty_like(rows)
    u_steps[problem.input_step.numpy()] = rows
    back = np.empty(len(rows), dtype=np.int64)  # step index of each segment-major row
    back[:] = problem.input_step.numpy()
    out: dict[str, np.ndarray] = {}
    x = torch.as_tensor(x0)
    steps = []
    for t in range(n_steps):
        x = bike.step(x, torch.as_tensor(u[:, t]))
        steps.append(x)
    out["KinematicBicycle.step"] = torch.stack(steps, 1).numpy()
    solver = TreeILQR(ILQRConfig(dynamics=cfg), dynamics=bike)
    out["torch rollout"] = solver.rollout(problem, torch.as_tensor(u_steps)).numpy()[back].reshape(len(x0), n_steps, 6)
    for compiled in (False, True):
        kernel = NumpyTreeKernel(problem, cfg.dt_s, cfg.wheelbase_m, steer_limit, speed_floor, compiled=compiled)
        xs, _ = kernel.rollout(x0, u_steps[None], None, None)
        name = "numba rollout" if compiled else "numpy rollout"
        out[name] = xs[0, len(x0):][back].reshape(len(x0), n_steps, 6)
    return out


@pytest.mark.parametrize("steer_limit, speed_floor", _LIMITS, ids=["free", "clamped", "wide"])
def test_every_backend_steps_like_kinematic_bicycle_step(steer_limit: float, speed_floor: float) -> None:
    from mind.planning.dynamics import bicycle_step_compiled, bicycle_step_numpy

    rng = np.random.default_rng(7)
    x, u = _random_states(rng, 400)
    cfg = BicycleConfig(dt_s=0.2, wheelbase_m=2.8)
    bike = KinematicBicycle(cfg, steer_limit_rad=steer_limit, speed_floor_mps=speed_floor)
    ref = bike.step(torch.as_tensor(x), torch.as_tensor(u)).numpy()
    if math.isfinite(steer_limit):  # the random controls reach both limits
        assert (np.abs(ref[:, S.STEER]) == steer_limit).any() and (ref[:, S.V] == speed_floor).any()
    numpy_step = bicycle_step_numpy(x, u, cfg.dt_s, 1.0 / cfg.wheelbase_m, steer_limit, speed_floor, np.empty_like(x))
    numba_step = np.array([bicycle_step_compiled(*x[i], *u[i], cfg.dt_s, 1.0 / cfg.wheelbase_m, steer_limit, speed_floor)
                           for i in range(len(x))])
    np.testing.assert_allclose(numpy_step, ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(numba_step, numpy_step, rtol=1e-15, atol=1e-13)
    # one step of each solver backend's tree rollout
    one = _backends(x, u[:, None], 1, steer_limit, speed_floor)
    np.testing.assert_array_equal(one["KinematicBicycle.step"][:, 0], ref)
    np.testing.assert_array_equal(one["torch rollout"], one["KinematicBicycle.step"])
    np.testing.assert_array_equal(one["numpy rollout"][:, 0], numpy_step)
    np.testing.assert_allclose(one["numba rollout"], one["numpy rollout"], rtol=1e-15, atol=1e-13)


@pytest.mark.parametrize("steer_limit, speed_floor", _LIMITS, ids=["free", "clamped", "wide"])
def test_every_backend_rolls_out_like_kinematic_bicycle_step(steer_limit: float, speed_floor: float) -> None:
    rng = np.random.default_rng(11)
    x0, _ = _random_states(rng, 40)
    u = np.stack([rng.normal(0.0, 2.0, (40, 25)), rng.normal(0.0, 0.5, (40, 25))], -1)
    out = _backends(x0, u, 25, steer_limit, speed_floor)
    ref = out["KinematicBicycle.step"]
    np.testing.assert_array_equal(out["torch rollout"], ref)
    np.testing.assert_allclose(out["numpy rollout"], ref, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(out["numba rollout"], out["numpy rollout"], rtol=1e-13, atol=1e-11)


def test_numpy_jacobians_equal_kinematic_bicycle_jacobians() -> None:
    from mind.planning.dynamics import bicycle_jacobians_numpy

    rng = np.random.default_rng(5)
    x, u = _random_states(rng, 300)
    cfg = BicycleConfig(dt_s=0.2, wheelbase_m=2.8)
    bike = KinematicBicycle(cfg, steer_limit_rad=0.2, speed_floor_mps=0.0)
    a_ref, b_ref = (m.numpy() for m in bike.jacobians(torch.as_tensor(x), torch.as_tensor(u)))
    a_hat = np.tile(np.eye(7), (len(x), 1, 1))  # the iLQR's augmented [[A, 0], [0, 1]]
    a_hat[:, S.V, S.ACC] = cfg.dt_s
    b_diag = np.full((len(x), 2), cfg.dt_s)
    bicycle_jacobians_numpy(x, u, cfg.dt_s, 1.0 / cfg.wheelbase_m, 0.2, 0.0, a_hat, b_diag)
    assert (b_diag[:, U.STEER_RATE] == 0).any() and (a_hat[:, S.V, S.V] == 0).any()  # both limits active somewhere
    np.testing.assert_allclose(a_hat[:, :6, :6], a_ref, rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(a_hat[:, 6], np.eye(7)[6][None].repeat(len(x), 0))
    np.testing.assert_array_equal(b_diag[:, U.JERK], b_ref[:, S.ACC, U.JERK])
    np.testing.assert_array_equal(b_diag[:, U.STEER_RATE], b_ref[:, S.STEER, U.STEER_RATE])
