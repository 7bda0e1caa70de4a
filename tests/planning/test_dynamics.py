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
