"""The MIND costs: the numpy backend equals the torch one; ego footprint circles of the collision cost
(placement, a front-bumper case, exact derivatives)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import torch

from mind.core.state import S
from mind.planning.costs import CostWeights, KinematicLimits, MindCost, NumpyCostTargets, NumpyMindCost
from mind.planning.examples import ScenarioSegment, build_problem
from mind.planning.trajectory_tree import TrajectoryTreeProblem, footprint_radius

AV2_OFFSET_M = 1.4  # conf/sim/av2.yaml ego_box_offset_m
WHEELBASE_M = 2.8


def _cost(**weights) -> MindCost:
    return MindCost(CostWeights(**weights), KinematicLimits(), WHEELBASE_M)


def _collision_only(**weights) -> MindCost:
    """Every state cost but the collision term switched off (jerk / steer-rate only touch ``u``)."""
    zero = dict(route_lateral=0.0, route_heading=0.0, speed=0.0, accel=0.0, steer=0.0, lateral_accel=0.0,
                limits=0.0, decision=0.0)
    return _cost(**{**zero, **weights})


def _one_step_problem(agents_xy: np.ndarray, agent_size_m: tuple[float, float], std_m: float) -> TrajectoryTreeProblem:
    """One planning step with the given agent means ``[A, 2]`` (isotropic std, one box size)."""
    base = build_problem([ScenarioSegment(-1, 1, 1.0)])
    n = len(agents_xy)
    mean = torch.as_tensor(agents_xy, dtype=torch.float64)[None]
    cov = (std_m**2) * torch.eye(2, dtype=torch.float64).expand(1, n, 2, 2).clone()
    radius = footprint_radius(torch.tensor([agent_size_m], dtype=torch.float64)).expand(1, n).clone()
    return dataclasses.replace(base, agent_mean=mean, agent_cov=cov, agent_radius=radius,
                               agent_valid=torch.ones(1, n, dtype=torch.bool))


def test_circles_cover_the_box_and_follow_the_heading() -> None:
    w = CostWeights(ego_offset_m=AV2_OFFSET_M)
    d = np.asarray(w.ego_circle_offsets_m)
    np.testing.assert_allclose(d, AV2_OFFSET_M + np.array([-1.0, 0.0, 1.0]) * 4.6 / 3, atol=1e-12)
    r = w.ego_circle_radius_m
    # every corner of the box (rear at offset - L/2, front at offset + L/2) lies inside a circle
    for lon in (AV2_OFFSET_M - 2.3, AV2_OFFSET_M + 2.3):
        assert np.min(np.hypot(d - lon, 0.95)) <= r + 1e-12
    cost = MindCost(w, KinematicLimits(), WHEELBASE_M)
    yaw = 0.7
    x = torch.tensor([[[3.0, -2.0, 5.0, yaw, 0.0, 0.0]]], dtype=torch.float64)
    centres = cost.circle_centres(x)[0, 0]
    expected = np.array([3.0, -2.0]) + d[:, None] * np.array([math.cos(yaw), math.sin(yaw)])
    np.testing.assert_allclose(centres.numpy(), expected, atol=1e-12)
    np.testing.assert_allclose(NumpyMindCost(cost).circle_centres(x.numpy())[0, 0], expected, atol=1e-12)
    with pytest.raises(ValueError, match="costs.ego_circles"):
        CostWeights(ego_circles=0)
    with pytest.raises(ValueError, match="costs.ego_length_m"):
        CostWeights(ego_length_m=0.0)
    with pytest.raises(ValueError, match="costs.ego_offset_m"):
        CostWeights(ego_offset_m=math.nan)


def test_agent_ahead_of_the_front_bumper_is_penalised() -> None:
    # AV2: the state is the rear axle, the box reaches 1.4 + 2.3 = 3.7 m ahead. A pedestrian 0.3 m
    # ahead of the bumper is 4.0 m from the rear axle: out of reach of a rear-axle disc of 1.5 m.
    ped = (0.6, 0.6)
    r_ped = float(footprint_radius(np.array(ped)))
    agent_x = AV2_OFFSET_M + 2.3 + 0.3
    assert agent_x > 1.5 + r_ped + 1.0  # far outside the former single rear-axle circle
    problem = _one_step_problem(np.array([[agent_x, 0.0], [100.0, 100.0]]), ped, std_m=0.05)
    x = torch.tensor([[0.0, 0.0, 7.8, 0.0, 0.0, 0.0]], dtype=torch.float64)
    u = torch.zeros(1, 2, dtype=torch.float64)
    footprint = _cost(ego_offset_m=AV2_OFFSET_M)
    at_axle = _cost(ego_offset_m=0.0)  # the same circles centred on the rear axle miss it
    t = footprint.prepare(problem)
    col = float(footprint.breakdown(t, x, u).collision[0])
    assert col > 1.0
    assert float(at_axle.breakdown(at_axle.prepare(problem), x, u).collision[0]) == 0.0
    # the gradient pushes the ego back (descent direction -lx has a negative x component)
    for d in (footprint.derivatives(t, x, u), NumpyMindCost(footprint).derivatives(NumpyCostTargets.from_targets(t),
                                                                                  x.numpy(), u.numpy())):
        lx = np.asarray(d.lx)[0]
        assert lx[S.X] > 0.0 and abs(lx[S.Y]) < 1e-9 and abs(lx[S.YAW]) < 1e-9
    # turning away moves the front circle off the pedestrian: yaw gradient picks a side
    x_turned = x.clone()
    x_turned[0, S.Y] = 0.3
    lx = footprint.derivatives(t, x_turned, u).lx[0]
    assert float(lx[S.Y]) < 0.0 and float(lx[S.YAW]) < 0.0  # agent on the right: go left / turn left


def _random_states(n: int, rng: np.random.Generator) -> torch.Tensor:
    x = np.zeros((n, 6))
    x[:, S.X] = rng.uniform(-1.0, 1.0, n)
    x[:, S.Y] = rng.uniform(-1.5, 1.5, n)
    x[:, S.V] = rng.uniform(2.0, 8.0, n)
    x[:, S.YAW] = rng.uniform(-0.6, 0.6, n)
    x[:, S.ACC] = rng.normal(0.0, 1.0, n)
    x[:, S.STEER] = rng.uniform(-0.15, 0.15, n)
    return torch.as_tensor(x)


def test_collision_derivatives_match_finite_differences(rng: np.random.Generator) -> None:
    # agents around the front of the ego box: hinges active on several circles at once
    problem = _one_step_problem(np.array([[4.2, 1.6], [3.0, -2.2], [-1.5, 2.0]]), (4.6, 1.9), std_m=0.4)
    eps = 1e-6
    cols, others = [S.X, S.Y, S.YAW], [S.V, S.ACC, S.STEER]
    xs = _random_states(8, rng)
    n_active = 0
    for i in range(len(xs)):
        x = xs[i : i + 1]
        u = torch.as_tensor(rng.normal(0.0, 0.5, (1, 2)))
        for cost in (_collision_only(ego_offset_m=AV2_OFFSET_M), _cost(ego_offset_m=AV2_OFFSET_M, collision=50.0)):
            t = cost.prepare(problem)
            d = cost.derivatives(t, x, u)
            fd = torch.zeros(1, 6, dtype=torch.float64)
            for k in range(6):
                step = torch.zeros(6, dtype=torch.float64)
                step[k] = eps
                fd[:, k] = (cost.value(t, x + step, u) - cost.value(t, x - step, u)) / (2 * eps)
            torch.testing.assert_close(d.lx, fd, rtol=1e-6, atol=1e-6)
            # the numpy kernel equals torch
            nc, nt = NumpyMindCost(cost), NumpyCostTargets.from_targets(t)
            np.testing.assert_allclose(nc.value(nt, x.numpy(), u.numpy()), cost.value(t, x, u).numpy(),
                                       rtol=1e-12, atol=1e-12)
            d_np = nc.derivatives(nt, x.numpy(), u.numpy())
            for name in ("lx", "lxx", "lu", "luu"):
                np.testing.assert_allclose(getattr(d_np, name), getattr(d, name).numpy(), rtol=1e-12, atol=1e-12)
        # Gauss-Newton block of the collision term alone: 2 w sum_(c, a) on * dD dD^T, with
        # dD/d(x, y, yaw) by central differences of the per-circle Mahalanobis distances
        cost = _collision_only(ego_offset_m=AV2_OFFSET_M)
        t = cost.prepare(problem)
        hinge = cost._collision(t, cost.circle_centres(x))[2]
        n_active += int((hinge > 0).sum())
        grads = []
        for k in cols:
            step = torch.zeros(6, dtype=torch.float64)
            step[k] = eps
            d_plus = cost._collision(t, cost.circle_centres(x + step))[1]
            d_minus = cost._collision(t, cost.circle_centres(x - step))[1]
            grads.append((d_plus - d_minus) / (2 * eps))
        jac = torch.stack(grads, -1)  # [1, C, A, 3]
        on = (hinge > 0).to(torch.float64)[..., None, None]
        expected = 2.0 * cost.weights.collision * (on * jac[..., :, None] * jac[..., None, :]).sum((1, 2))
        lxx = cost.derivatives(t, x, u).lxx
        torch.testing.assert_close(lxx[:, cols][:, :, cols], expected, rtol=1e-6, atol=1e-5)
        assert float(lxx[:, others].abs().max()) == 0.0 and float(lxx[:, :, others].abs().max()) == 0.0
        assert bool((torch.linalg.eigvalsh(lxx) > -1e-9).all())  # positive semi-definite
    assert n_active >= 2 * len(xs)  # the check exercises the collision term on several circles


@pytest.mark.parametrize("heading", [0.0, 0.7, math.pi / 2])
def test_oriented_footprint_covers_the_agent_box(heading: float) -> None:
    """With a certain prediction and a known heading, every ego circle centre that would touch the
    agent's 4.6 x 1.9 box (box distance below r_ego, less 10 cm: the ellipse is within 4 % of the
    grown box, under 10 cm for a car) lies inside the
    Mahalanobis boundary, while a car one lane (3.5 m) to the side is free."""
    from mind.core.geometry import box_distance

    cost = _collision_only(collision=1.0)
    base = _one_step_problem(np.array([[0.0, 0.0]]), (4.6, 1.9), std_m=0.0)
    problem = dataclasses.replace(base, agent_half_size=torch.tensor([[[2.3, 0.95]]], dtype=torch.float64),
                                  agent_heading=torch.tensor([[heading]], dtype=torch.float64))
    targets = cost.prepare(problem)
    g = np.linspace(-7.0, 7.0, 141)
    pts = np.stack(np.meshgrid(g, g, indexing="ij"), -1).reshape(-1, 2)
    centres = torch.as_tensor(pts, dtype=torch.float64)[None, :, :]  # [S=1, C=points, 2]
    _, dist, hinge = cost._collision(targets, centres)
    r_ego = cost.weights.ego_circle_radius_m
    gap = box_distance(pts, np.zeros(len(pts)), np.array([1e-6, 1e-6]), np.zeros((len(pts), 2)),
                       np.full(len(pts), heading), np.array([4.6, 1.9]))
    touching = gap < r_ego - 0.1
    assert touching.any() and bool((hinge[0, :, 0][torch.as_tensor(touching)] > 0).all())
    side = np.array([[-3.5 * math.sin(heading), 3.5 * math.cos(heading)]])
    _, _, h_side = cost._collision(targets, torch.as_tensor(side, dtype=torch.float64)[None])
    assert float(h_side.max()) == 0.0
    # without a heading the disc of the area-equivalent radius is used (the previous model)
    disc = cost.prepare(dataclasses.replace(problem, agent_heading=torch.full((1, 1), math.nan, dtype=torch.float64)))
    ahead = torch.tensor([[[3.6 * math.cos(heading), 3.6 * math.sin(heading)]]], dtype=torch.float64)
    assert float(cost._collision(disc, ahead)[2].max()) == 0.0 < float(cost._collision(targets, ahead)[2].max())


@pytest.mark.parametrize("known_heading", [True, False])
def test_collision_margin_moves_the_boundary_out_by_the_margin(known_heading: bool) -> None:
    """With a certain prediction, the boundary curve of circle centres where the collision hinge
    vanishes moves out by the margin: every point of the grown boundary lies between 0.96 of the
    margin and the margin from the plain one, exactly the margin along the box's axes (and everywhere
    for the disc)."""
    margin = 0.5
    base = _one_step_problem(np.array([[0.0, 0.0]]), (4.6, 1.9), std_m=0.0)
    psi = 0.3 if known_heading else math.nan
    problem = dataclasses.replace(base, agent_half_size=torch.tensor([[[2.3, 0.95]]], dtype=torch.float64),
                                  agent_heading=torch.tensor([[psi]], dtype=torch.float64))
    r = np.linspace(0.0, 8.0, 4001)

    def boundary(cost: MindCost, angles: np.ndarray) -> np.ndarray:
        """``[len(angles), 2]`` farthest centre along each ray where the hinge is still positive."""
        pts = np.stack([np.outer(np.cos(angles), r), np.outer(np.sin(angles), r)], -1).reshape(-1, 2)
        _, _, hinge = cost._collision(cost.prepare(problem), torch.as_tensor(pts, dtype=torch.float64)[None])
        inside = hinge[0, :, 0].numpy().reshape(len(angles), len(r)) > 0
        far = r[len(r) - 1 - np.argmax(inside[:, ::-1], axis=1)]
        return np.stack([far * np.cos(angles), far * np.sin(angles)], -1)

    plain, grown = _collision_only(collision=1.0), _collision_only(collision=1.0, collision_margin_m=margin)
    rot = 0.0 if math.isnan(psi) else psi
    curve = boundary(plain, rot + np.linspace(0.0, math.pi / 2, 721))
    axes = rot + np.array([0.0, math.pi / 2])
    between = rot + np.linspace(0.05, math.pi / 2 - 0.05, 15)
    for angles, low in ((axes, margin), (between, 0.96 * margin if known_heading else margin)):
        out = boundary(grown, angles)
        gap = np.linalg.norm(out[:, None] - curve[None], axis=-1).min(axis=1)
        assert np.all(gap >= low - 4e-3) and np.all(gap <= margin + 4e-3), gap
    with pytest.raises(ValueError, match="collision_margin_m"):
        CostWeights(collision_margin_m=-0.1)


@pytest.mark.parametrize("ego_offset_m", [0.0, AV2_OFFSET_M], ids=["centre", "av2-rear-axle"])
@pytest.mark.parametrize("compiled", [False, True], ids=["numpy", "compiled"])
def test_numpy_cost_equals_torch_cost(ego_offset_m: float, compiled: bool) -> None:
    """Same formulas in both backends (value, batched value, gradient and Gauss-Newton Hessian), up to
    the rounding of a different order of operations (1e-12), on a perturbed trajectory of a forest."""
    from mind.planning.examples import forest_segments, split_leaves
    from mind.planning.ilqr import TreeILQR
    from mind.planning.reward import load_planner_config

    config = load_planner_config().ilqr
    problem = build_problem(forest_segments(split_leaves(9, 3)), ego_lateral_offset_m=0.5, ego_yaw_rad=0.03)
    # distinct weights, so that no two terms can trade places unnoticed
    terms = ("route_lateral", "route_heading", "speed", "accel", "jerk", "steer_rate", "steer", "lateral_accel",
             "limits", "decision", "collision")
    weights = dataclasses.replace(config.costs, ego_offset_m=ego_offset_m,
                                  **{k: getattr(config.costs, k) * (1.0 + 0.07 * i) for i, k in enumerate(terms)})
    cost = MindCost(weights, config.limits, config.dynamics.wheelbase_m)
    rng = np.random.default_rng(0)
    u = torch.as_tensor(rng.normal(0.0, 0.5, (problem.num_steps, 2)))
    x = TreeILQR(config).rollout(problem, u)
    t = cost.prepare(problem)
    if ego_offset_m > 0:  # with the AV2 footprint (box centre 1.4 m ahead of the rear axle) the hinges are active
        assert bool((cost._collision(t, cost.circle_centres(x))[2] > 0).any())
    np_cost, np_t = NumpyMindCost(cost, compiled=compiled), NumpyCostTargets.from_targets(t)
    np.testing.assert_allclose(np_cost.value(np_t, x.numpy(), u.numpy()), cost.value(t, x, u).numpy(),
                               rtol=1e-12, atol=1e-12)
    # a batch of line-search candidates [nA, S, ...]; the third beyond every limit, its yaw wrapping
    wild = x + torch.as_tensor(rng.normal(0.0, 1.0, x.shape)) * torch.tensor([2.0, 2.0, 20.0, 9.0, 6.0, 0.8],
                                                                               dtype=x.dtype)
    xb, ub = torch.stack((x, x + 0.3, wild)), torch.stack((u, -u, 3 * u))
    assert bool((wild[:, 2] > config.limits.speed_max_mps).any() and (wild[:, 5].abs() > config.limits.steer_max_rad).any())
    np.testing.assert_allclose(np_cost.value(np_t, xb.numpy(), ub.numpy()), cost.value(t, xb, ub).numpy(),
                               rtol=1e-12, atol=1e-12)
    if compiled:
        # bitwise the numpy path's numbers, so that the solver's iterates do not depend on the backend; the
        # collision sums are left out (the compiled loop adds the circle-agent pairs in its own order)
        free = MindCost(dataclasses.replace(weights, collision=0.0), config.limits, config.dynamics.wheelbase_m)
        fast, plain = NumpyMindCost(free, compiled=True), NumpyMindCost(free, compiled=False)
        for xs, us in ((xb, ub), (x, u)):
            np.testing.assert_array_equal(fast.value(np_t, xs.numpy(), us.numpy()), plain.value(np_t, xs.numpy(), us.numpy()))
        d_c, d_p = fast.derivatives(np_t, wild.numpy(), u.numpy()), plain.derivatives(np_t, wild.numpy(), u.numpy())
        for name in ("lx", "lxx", "lu", "luu"):
            np.testing.assert_array_equal(getattr(d_c, name), getattr(d_p, name))
        with pytest.raises(ValueError, match="target_speed"):
            np_cost.value(dataclasses.replace(np_t, target_speed=np_t.target_speed[:5]), x.numpy(), u.numpy())
        with pytest.raises(ValueError, match="controls"):
            np_cost.derivatives(np_t, x.numpy(), u.numpy()[:-2])
    for xs, us in ((x, u), (wild, 3 * u)):
        d_np, d_t = np_cost.derivatives(np_t, xs.numpy(), us.numpy()), cost.derivatives(t, xs, us)
        for name in ("lx", "lxx", "lu", "luu"):
            np.testing.assert_allclose(getattr(d_np, name), getattr(d_t, name).numpy(), rtol=1e-12, atol=1e-12)


def _polyline_targets(np_t: NumpyCostTargets, rng: np.random.Generator, n_seg: int, n_agents: int) -> NumpyCostTargets:
    """``np_t`` with a winding ``n_seg``-segment route (a zero-length segment among them) and ``n_agents``
    agents with elongated, rotated covariances (condition numbers up to 400) around the trajectory."""
    n_steps = np_t.weight.shape[0]
    heading = np.cumsum(rng.normal(0.0, 0.9, n_seg))
    pts = np.concatenate([[[-10.0, -3.0]], -10.0 + np.cumsum(4.0 * np.stack([np.cos(heading), np.sin(heading)], -1), 0)])
    pts[n_seg // 2] = pts[n_seg // 2 - 1]  # a zero-length segment
    start, vec = pts[:-1], pts[1:] - pts[:-1]
    len2 = (vec * vec).sum(-1)
    inv = np.where(len2 > 0, 1.0 / np.where(len2 > 0, len2, 1.0), 0.0)
    normal = np.stack([-vec[:, 1], vec[:, 0]], -1) / np.maximum(np.sqrt(len2), 1e-12)[:, None]
    tile = lambda a: np.ascontiguousarray(np.broadcast_to(a, (n_steps, *a.shape)))  # noqa: E731
    angle = rng.uniform(0, np.pi, (n_steps, n_agents))
    sig_long, sig_lat = rng.uniform(0.3, 6.0, (2, n_steps, n_agents))
    sig_lat = np.minimum(sig_lat, sig_long / 20.0 + 0.3 * rng.uniform(0.5, 1.0, sig_lat.shape))
    c, s_ = np.cos(angle), np.sin(angle)
    p00 = c * c / sig_long**2 + s_ * s_ / sig_lat**2
    p11 = s_ * s_ / sig_long**2 + c * c / sig_lat**2
    p01 = c * s_ * (1.0 / sig_long**2 - 1.0 / sig_lat**2)
    mean = rng.uniform(-12.0, 12.0, (n_steps, n_agents, 2))
    return dataclasses.replace(
        np_t, seg_start=tile(start), seg_dir=tile(vec), seg_inv_len2=tile(inv), seg_heading=tile(np.arctan2(vec[:, 1], vec[:, 0])),
        seg_normal=tile(normal), agent_mean=mean, agent_p00=p00, agent_p01=p01, agent_p11=p11,
        agent_active=(rng.uniform(size=(n_steps, n_agents)) > 0.1).astype(np.float64))


def test_compiled_cost_skips_only_what_cannot_matter() -> None:
    """The compiled kernels skip far route segments and far agents before computing any distance
    (``seg_mid`` / ``seg_half``, ``agent_reach_scale``): on a winding multi-segment route with elongated
    agent covariances the results are bitwise those with nothing skipped, every agent with a non-zero
    hinge is kept, far ones are in fact skipped, and the nearest segment does not depend on the hint."""
    from mind.planning.costs.compiled import (
        _near_agents,
        _nearest_segment,
        step_derivative_kernel,
        step_value_kernel,
    )
    from mind.planning.examples import forest_segments, split_leaves
    from mind.planning.ilqr import TreeILQR
    from mind.planning.reward import load_planner_config

    config = load_planner_config().ilqr
    problem = build_problem(forest_segments(split_leaves(9, 3)), ego_lateral_offset_m=0.5, ego_yaw_rad=0.03)
    weights = dataclasses.replace(config.costs, ego_offset_m=AV2_OFFSET_M)
    cost = MindCost(weights, config.limits, config.dynamics.wheelbase_m)
    rng = np.random.default_rng(1)
    u = rng.normal(0.0, 0.5, (problem.num_steps, 2))
    x = TreeILQR(config).rollout(problem, torch.as_tensor(u)).numpy()
    np_t = _polyline_targets(NumpyCostTargets.from_targets(cost.prepare(problem)), rng, n_seg=12, n_agents=9)
    xb = np.stack((x, x + rng.normal(0.0, 3.0, x.shape) * np.array([2.0, 2.0, 1.0, 3.0, 1.0, 0.2])))
    xb[1, 5, S.X] = np.nan  # a non-finite position and a non-finite heading
    xb[1, 7, S.YAW] = np.nan
    ub = np.stack((u, -u))
    fast = NumpyMindCost(cost, compiled=True)
    args = list(fast._step_args(np_t))
    everything = list(args)
    for derived in (np_t.seg_half, np_t.agent_reach_scale):  # nothing skipped
        everything[next(i for i, a in enumerate(args) if a is derived)] = np.full_like(derived, np.inf)

    def value(step_args):
        out = np.empty(xb.shape[:-1])
        step_value_kernel(xb, ub, np.tan(xb[..., S.STEER]), *step_args, cost.wheelbase_m, out)
        return out

    np.testing.assert_array_equal(value(args), value(everything))
    assert np.isfinite(value(args)).sum() > 0.9 * xb[..., 0].size
    for xs in xb:
        outs = []
        for step_args in (args, everything):
            d = [np.zeros((len(xs), 6)), np.zeros((len(xs), 6, 6)), np.zeros((len(xs), 2)), np.zeros((len(xs), 2, 2))]
            step_derivative_kernel(xs, u, np.tan(xs[:, S.STEER]), np_t.seg_normal, *step_args, 1.0 / cost.wheelbase_m, *d)
            outs.append(d)
        for got, want in zip(*outs):
            np.testing.assert_array_equal(got, want)
    # the agents kept per step are a superset of those with a non-zero hinge, and a strict subset somewhere
    centres = fast.circle_centres(xb[0])
    _, _, _, hinge = fast._collision(np_t, centres)  # [S, C, A]
    assert (hinge > 0).any()
    near = np.empty(np_t.agent_p00.shape[1], dtype=np.int64)
    max_offset = float(np.abs(cost.circle_offsets).max())
    kept, total = 0, 0
    for s, state in enumerate(xb[0]):
        n = _near_agents(state[S.X], state[S.Y], state[S.YAW], s, np_t.agent_mean, np_t.agent_active,
                         np_t.agent_reach_scale, max_offset, float(cost.d_bnd), near)
        assert set(np.flatnonzero((hinge[s] > 0).any(0))) <= set(near[:n].tolist())
        kept, total = kept + n, total + int((np_t.agent_active[s] > 0).sum())
    assert 0 < kept < total
    # the nearest segment does not depend on the hint it starts from: at the trajectory, at the route's
    # vertices and midway between them
    seg = (np_t.seg_start, np_t.seg_dir, np_t.seg_inv_len2, np_t.seg_mid, np_t.seg_half)
    k = np_t.seg_start.shape[1]
    queries = [*xb[0][:: max(problem.num_steps // 8, 1), : S.Y + 1], *np_t.seg_start[0], *np_t.seg_mid[0],
               *(np_t.seg_start[0] + rng.normal(0.0, 0.5, (k, 2)))]
    for px, py in queries:
        answers = {_nearest_segment(px, py, 0, hint, *seg) for hint in range(k)}
        assert len(answers) == 1, answers


def test_cost_targets_refuse_what_the_kernels_cannot_take() -> None:
    problem = build_problem([ScenarioSegment(-1, 4, 1.0)])
    np_t = NumpyCostTargets.from_targets(_cost().prepare(problem))
    with pytest.raises(ValueError, match="agent_active: expected a mask in"):
        dataclasses.replace(np_t, agent_active=-np.ones_like(np_t.agent_active))
    with pytest.raises(ValueError, match="agent_mean: expected float64"):
        dataclasses.replace(np_t, agent_mean=np_t.agent_mean.astype(np.float32))
    # an ill-conditioned precision is never skipped
    ill = dataclasses.replace(np_t, agent_p00=np.full_like(np_t.agent_p00, 1e7), agent_p11=np.full_like(np_t.agent_p00, 1.0),
                              agent_p01=np.zeros_like(np_t.agent_p00))
    assert np.isinf(ill.agent_reach_scale).all()
