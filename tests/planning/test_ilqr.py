"""Tree iLQR: plain iLQR on a chain, exact LQR on a linear-quadratic tree, hedging, safety, fallbacks."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mind.core.state import S
from mind.planning.costs import CostWeights, KinematicLimits, MindCost
from mind.planning.dynamics import LinearDynamics
from mind.planning.examples import ScenarioSegment, build_problem
from mind.planning.ilqr import ILQRConfig, SolverConfig, TreeILQR, WarmStart
from mind.planning.reward import load_planner_config
from mind.planning.trajectory_tree import TrajectoryTreeProblem


@pytest.fixture(scope="module")
def config() -> ILQRConfig:
    return load_planner_config().ilqr


def _tight(config: ILQRConfig, **solver) -> ILQRConfig:
    params = dict(rel_tolerance=1e-13, max_iterations=100, reg_init=0.0)
    params.update(solver)
    return dataclasses.replace(config, solver=dataclasses.replace(config.solver, **params))


def _plain_ilqr(
    solver: TreeILQR, problem: TrajectoryTreeProblem, iters: int = 100, alphas: tuple[float, ...] = (1.0, 0.5, 0.25, 0.1, 0.03)
) -> tuple[np.ndarray, np.ndarray, float]:
    """Textbook sequential iLQR on a chain (one tree, one step per time), Python loops over time."""
    assert problem.num_trees == 1 and problem.num_steps == problem.num_layers
    dyn, cost = solver.dynamics, solver.cost
    targets = cost.prepare(problem)
    x0 = problem.x0[0]
    n = problem.num_steps
    u = torch.zeros(n, 2, dtype=torch.float64)
    u[:, 1] = solver.config.solver.seed_steer_rate  # the solver's default start

    def rollout(u_seq):
        xs, x = [], x0
        for t in range(n):
            x = dyn.step(x, u_seq[t])
            xs.append(x)
        return torch.stack(xs)

    def total(xs, us):
        return float(cost.value(targets, xs, us).sum())

    x = rollout(u)
    j = total(x, u)
    for _ in range(iters):
        d = cost.derivatives(targets, x, u)
        x_prev = torch.cat((x0[None], x[:-1]))
        a_mat, b_mat = dyn.jacobians(x_prev, u)
        vx = torch.zeros(6, dtype=torch.float64)
        vxx = torch.zeros(6, 6, dtype=torch.float64)
        ks, kk = [None] * n, [None] * n
        for t in reversed(range(n)):
            g = d.lx[t] + vx
            h = d.lxx[t] + vxx
            a, b = a_mat[t], b_mat[t]
            qx, qu = a.T @ g, b.T @ g + d.lu[t]
            qxx, quu, qux = a.T @ h @ a, b.T @ h @ b + d.luu[t], b.T @ h @ a
            big_k = -torch.linalg.solve(quu, qux)
            k = -torch.linalg.solve(quu, qu)
            vx = qx + big_k.T @ quu @ k + big_k.T @ qu + qux.T @ k
            vxx = qxx + big_k.T @ quu @ big_k + big_k.T @ qux + qux.T @ big_k
            vxx = 0.5 * (vxx + vxx.T)
            ks[t], kk[t] = big_k, k
        accepted = False
        for alpha in alphas:
            xn, un, xc = [], [], x0
            for t in range(n):
                xp_old = x0 if t == 0 else x[t - 1]
                ut = u[t] + alpha * kk[t] + ks[t] @ (xc - xp_old)
                xc = dyn.step(xc, ut)
                xn.append(xc)
                un.append(ut)
            xn_t, un_t = torch.stack(xn), torch.stack(un)
            jn = total(xn_t, un_t)
            if jn < j:
                accepted = True
                break
        if not accepted:
            break
        rel = (j - jn) / abs(j)
        x, u, j = xn_t, un_t, jn
        if rel < 1e-13:
            break
    return x.numpy(), u.numpy(), j


def test_single_branch_tree_equals_plain_ilqr(config: ILQRConfig) -> None:
    segs = [ScenarioSegment(-1, 5, 1.0), ScenarioSegment(0, 15, 1.0, cut_in=True)]
    problem = build_problem(segs, ego_lateral_offset_m=0.8, ego_yaw_rad=0.05)
    # iterate by iterate: full Gauss-Newton steps, no regularisation, fixed iteration count
    solver = TreeILQR(_tight(config, max_iterations=6, line_search_steps=(1.0,)))
    result = solver.solve(problem)
    assert int(result.iterations[0]) == 6 and not bool(result.fallback.any())
    x_ref, u_ref, j_ref = _plain_ilqr(solver, problem, iters=6, alphas=(1.0,))
    assert abs(float(result.cost[0]) - j_ref) <= 1e-10 * abs(j_ref)
    np.testing.assert_allclose(result.states.numpy(), x_ref, atol=1e-8, rtol=0)
    np.testing.assert_allclose(result.controls.numpy(), u_ref, atol=1e-8, rtol=0)
    # converged: the same optimum
    solver = TreeILQR(_tight(config))
    result = solver.solve(problem)
    x_ref, u_ref, j_ref = _plain_ilqr(solver, problem)
    assert bool(result.converged.all())
    assert abs(float(result.cost[0]) - j_ref) <= 1e-6 * abs(j_ref)
    np.testing.assert_allclose(result.states.numpy(), x_ref, atol=1e-3, rtol=0)
    assert float(result.cost[0]) < 0.5 * float(result.initial_cost[0])


def _lq_problem() -> tuple[TrajectoryTreeProblem, LinearDynamics]:
    dt = 0.2
    a = torch.eye(6, dtype=torch.float64)
    a[S.X, S.V] = dt  # x += dt v
    a[S.Y, S.YAW] = dt * 5.0  # y += dt * v_ref * yaw (linearised about v_ref = 5)
    a[S.V, S.ACC] = dt
    a[S.YAW, S.STEER] = dt * 5.0 / 2.8
    b = torch.zeros(6, 2, dtype=torch.float64)
    b[S.ACC, 0] = dt
    b[S.STEER, 1] = dt
    segs = [ScenarioSegment(-1, 4, 1.0), ScenarioSegment(0, 8, 0.6, ego_speed_mps=4.0), ScenarioSegment(0, 8, 0.4)]
    rows = 20
    rng = np.random.default_rng(3)
    problem = TrajectoryTreeProblem.from_segments(
        x0=[0.0, 1.0, 5.0, 0.05, 0.5, 0.02], parent=[-1, 0, 0], num_steps=[4, 8, 8], prob=[1.0, 0.6, 0.4],
        ego_mean=np.stack((np.linspace(1, 20, rows), rng.normal(0, 0.5, rows)), -1),
        ego_cov=np.tile(np.diag([1.0, 0.5]), (rows, 1, 1)), route=[[-100.0, 0.0], [1000.0, 0.0]],
        target_speed=np.linspace(5, 7, rows), dt_s=dt,
    )
    del segs
    return problem, LinearDynamics(a, b, dt)


def _riccati_tree(problem: TrajectoryTreeProblem, weights: CostWeights, dyn: LinearDynamics) -> tuple[np.ndarray, float]:
    """Exact minimiser of the linear-quadratic tree by backward Riccati recursion over segments (numpy)."""
    a, b = dyn.a_matrix.numpy(), dyn.b_matrix.numpy()
    w = weights
    n = problem.num_steps
    ego_prec = np.linalg.inv(problem.ego_cov.numpy() + w.decision_min_std_m**2 * np.eye(2))
    hx, gx = np.zeros((n, 6, 6)), np.zeros((n, 6))
    wt = problem.step_weight.numpy()
    vt = problem.target_speed.numpy()
    for s in range(n):
        h = np.zeros((6, 6))
        g = np.zeros(6)
        h[S.Y, S.Y] += 2 * w.route_lateral
        h[S.YAW, S.YAW] += 2 * w.route_heading
        h[S.V, S.V] += 2 * w.speed
        g[S.V] += -2 * w.speed * vt[s]
        h[S.ACC, S.ACC] += 2 * w.accel
        h[S.STEER, S.STEER] += 2 * w.steer
        h[:2, :2] += 2 * w.decision * ego_prec[s]
        g[:2] += -2 * w.decision * ego_prec[s] @ problem.ego_mean[s].numpy()
        hx[s], gx[s] = wt[s] * h, wt[s] * g
    r = np.diag([2 * w.jerk, 2 * w.steer_rate])
    parent = problem.step_parent.numpy()
    time = problem.step_time.numpy()
    vxx, vx = np.zeros((n, 6, 6)), np.zeros((n, 6))  # cost-to-go of the children of each step
    k_big, k_small = np.zeros((n, 2, 6)), np.zeros((n, 2))
    root_vxx, root_vx = np.zeros((6, 6)), np.zeros(6)
    for s in sorted(range(n), key=lambda i: -time[i]):  # children before parents
        p_mat, p_vec = hx[s] + vxx[s], gx[s] + vx[s]
        quu = b.T @ p_mat @ b + wt[s] * r
        qux = b.T @ p_mat @ a
        qu = b.T @ p_vec
        k_big[s] = -np.linalg.solve(quu, qux)
        k_small[s] = -np.linalg.solve(quu, qu)
        v_mat = a.T @ p_mat @ a + qux.T @ k_big[s]
        v_vec = a.T @ p_vec + qux.T @ k_small[s]
        if parent[s] >= 0:
            vxx[parent[s]] += v_mat
            vx[parent[s]] += v_vec
        else:
            root_vxx += v_mat
            root_vx += v_vec
    u = np.zeros((n, 2))
    x = np.zeros((n, 6))
    x0 = problem.x0.numpy()[0]
    for s in sorted(range(n), key=lambda i: time[i]):
        xp = x0 if parent[s] < 0 else x[parent[s]]
        u[s] = k_big[s] @ xp + k_small[s]
        x[s] = a @ xp + b @ u[s]
    return u, float(0.5 * x0 @ root_vxx @ x0 + root_vx @ x0)


def test_linear_quadratic_tree_matches_exact_lqr(config: ILQRConfig) -> None:
    problem, dyn = _lq_problem()
    weights = dataclasses.replace(config.costs, lateral_accel=0.0)
    cfg = dataclasses.replace(
        _tight(config, max_iterations=5),
        costs=weights,
        limits=KinematicLimits(speed_min_mps=-100, speed_max_mps=100, accel_min_mps2=-100, accel_max_mps2=100,
                               steer_max_rad=10),
    )
    solver = TreeILQR(cfg, dynamics=dyn, cost=MindCost(weights, cfg.limits, cfg.dynamics.wheelbase_m))
    result = solver.solve(problem)
    u_lqr, _ = _riccati_tree(problem, weights, dyn)
    assert not bool(result.fallback.any())
    np.testing.assert_allclose(result.controls.numpy(), u_lqr, atol=1e-6, rtol=0)
    assert int(result.iterations[0]) <= 2  # one Newton step solves an LQ problem exactly


def _hedge_problems():
    kw = dict(ego_speed_mps=6.0)
    tree = build_problem([ScenarioSegment(-1, 5, 1.0), ScenarioSegment(0, 20, 0.5, cut_in=True, **kw),
                          ScenarioSegment(0, 20, 0.5, cut_in=False, **kw)])
    cut = build_problem([ScenarioSegment(-1, 5, 1.0), ScenarioSegment(0, 20, 1.0, cut_in=True, **kw)])
    free = build_problem([ScenarioSegment(-1, 5, 1.0), ScenarioSegment(0, 20, 1.0, cut_in=False, **kw)])
    return tree, cut, free


def test_trunk_is_shared_and_hedges_between_branches(config: ILQRConfig) -> None:
    tree, cut, free = _hedge_problems()
    # structure: one trunk step per time before the branch time, both branches start from the trunk's last step
    assert tree.layer_offsets[:6] == (0, 1, 2, 3, 4, 5)
    first = tree.step_time == 6
    assert torch.unique(tree.step_parent[first]).tolist() == [4]
    # a firm lane-keeping weight: with the default weight the optimum side-steps the cut-in by ~2 m
    # instead of braking; this test is about the longitudinal hedge
    solver = TreeILQR(dataclasses.replace(config, costs=dataclasses.replace(config.costs, route_lateral=10.0)))
    res_tree, res_cut, res_free = (solver.solve(p) for p in (tree, cut, free))
    assert not any(bool(r.fallback.any()) for r in (res_tree, res_cut, res_free))

    def speed_at_branch(problem, res):
        return float(res.states[(problem.step_time == 5), S.V][0])

    v_tree, v_cut, v_free = speed_at_branch(tree, res_tree), speed_at_branch(cut, res_cut), speed_at_branch(free, res_free)
    assert v_cut + 0.02 < v_tree < v_free - 0.02
    seg = tree.step_segment
    acc_cut, acc_free = res_tree.states[seg == 1, S.ACC], res_tree.states[seg == 2, S.ACC]
    v_end_cut, v_end_free = res_tree.states[seg == 1, S.V][-1], res_tree.states[seg == 2, S.V][-1]
    assert float(acc_cut.min()) < -0.5  # the cut-in branch brakes
    assert float(acc_free.min()) > -0.3  # the free branch does not
    assert float(v_end_free - v_end_cut) > 1.0


def test_collision_cost_keeps_mahalanobis_bound(config: ILQRConfig) -> None:
    problem = build_problem([ScenarioSegment(-1, 5, 1.0), ScenarioSegment(0, 20, 1.0, cut_in=True, ego_speed_mps=6.0)])
    strong = dataclasses.replace(config, costs=dataclasses.replace(config.costs, collision=5000.0))
    off = dataclasses.replace(config, costs=dataclasses.replace(config.costs, collision=0.0))
    d_bnd = config.costs.mahalanobis_bound

    def min_distance(cfg):
        solver = TreeILQR(cfg)
        res = solver.solve(problem)
        targets = solver.cost.prepare(problem)
        _, dist, _ = solver.cost._collision(targets, solver.cost.circle_centres(res.states))
        return float(dist.min())

    assert min_distance(strong) >= 0.995 * d_bnd
    assert min_distance(config) >= 0.97 * d_bnd
    assert min_distance(off) < 0.8 * d_bnd  # without the term the ego drives into the cut-in agent


def _check_braking(problem: TrajectoryTreeProblem, states: torch.Tensor, tree: int, config: ILQRConfig) -> None:
    m = problem.step_tree == tree
    order = torch.argsort(problem.step_time[m])
    v = states[m][order, S.V]
    assert bool((v[1:] <= v[:-1] + 1e-12).all())
    assert bool((states[m, S.STEER] == 0).all())
    assert bool((states[m, S.ACC] >= -config.fallback.brake_decel_mps2 - 1e-12).all())


def test_nan_prediction_and_absurd_start_fall_back_to_braking(config: ILQRConfig) -> None:
    base = build_problem([ScenarioSegment(-1, 5, 1.0), ScenarioSegment(0, 10, 0.5, cut_in=True),
                          ScenarioSegment(0, 10, 0.5), ScenarioSegment(-1, 15, 1.0), ScenarioSegment(-1, 15, 1.0)])
    agent_mean = base.agent_mean.clone()
    agent_mean[base.step_segment == 1, 1, 0] = float("nan")  # a NaN in tree 0's prediction
    x0 = base.x0.clone()
    x0[1, S.V] = 1e6  # absurd start of tree 1
    x0[2, S.YAW] = float("inf")  # non-finite start of tree 2... (kept separate below)
    bad = dataclasses.replace(base, agent_mean=agent_mean, x0=x0)
    solver = TreeILQR(config)
    res = solver.solve(bad)
    assert res.fallback.tolist() == [True, True, True]
    for tensor in (res.states, res.controls, res.cost):
        assert bool(torch.isfinite(tensor).all())
    _check_braking(bad, res.states, 0, config)
    # a healthy tree next to the bad ones is unaffected
    mixed = dataclasses.replace(base, agent_mean=agent_mean)
    res_mixed, res_clean = solver.solve(mixed), solver.solve(base)
    assert res_mixed.fallback.tolist() == [True, False, False]
    m = base.step_tree > 0
    torch.testing.assert_close(res_mixed.states[m], res_clean.states[m])


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    v0=st.floats(0.0, 12.0), yaw=st.floats(-3.1, 3.1), acc=st.floats(-6.0, 6.0), steer=st.floats(-0.3, 0.3),
    ay=st.floats(-6.0, 6.0), ax=st.floats(-5.0, 30.0), std=st.floats(0.01, 5.0), p=st.floats(0.0, 1.0),
    vt=st.floats(0.0, 12.0),
)
def test_fuzzed_inputs_never_produce_nan(v0, yaw, acc, steer, ay, ax, std, p, vt) -> None:
    rows = 4 + 6 + 6
    agent_mean = np.zeros((rows, 1, 2))
    agent_mean[..., 0] = ax + np.arange(rows)[:, None] * 0.5
    agent_mean[..., 1] = ay
    problem = TrajectoryTreeProblem.from_segments(
        x0=[0.0, 0.0, v0, yaw, acc, steer], parent=[-1, 0, 0], num_steps=[4, 6, 6], prob=[1.0, p, 1.0 - p],
        ego_mean=np.stack((np.arange(rows) * 1.0, np.zeros(rows)), -1), ego_cov=np.tile(np.eye(2) * std**2, (rows, 1, 1)),
        agent_mean=agent_mean, agent_cov=np.tile(np.eye(2) * std**2, (rows, 1, 1, 1)),
        route=[[-10.0, 0.0], [20.0, 1.0], [60.0, 5.0]], target_speed=vt,
    )
    res = TreeILQR(_FUZZ_CONFIG).solve(problem)
    for tensor in (res.states, res.controls, res.cost):
        assert bool(torch.isfinite(tensor).all())


_FUZZ_CONFIG = load_planner_config().ilqr


def test_warm_start_follows_most_probable_path(config: ILQRConfig) -> None:
    problem = build_problem([ScenarioSegment(-1, 5, 1.0), ScenarioSegment(0, 20, 0.3, cut_in=True),
                             ScenarioSegment(0, 20, 0.7)])
    solver = TreeILQR(config)
    res = solver.solve(problem)
    warm = WarmStart.from_result(problem, res, shift_steps=1)
    seg = problem.step_segment
    path = torch.cat((res.controls[seg == 0], res.controls[seg == 2]))  # trunk + most probable branch
    torch.testing.assert_close(warm.controls[0, :-1], path[1:])
    torch.testing.assert_close(warm.controls[0, -1], path[-1])
    again = solver.solve(problem, warm_start=WarmStart.from_result(problem, res, shift_steps=0))
    assert float(again.initial_cost[0]) <= float(res.initial_cost[0]) * (1 + 1e-12)  # never worse than the zero-control start
    assert abs(float(again.cost[0]) - float(res.cost[0])) <= 1e-3 * float(res.cost[0])
    exact = solver.solve(problem, initial_controls=res.controls)  # the previous optimum itself
    assert int(exact.iterations[0]) <= 2 and bool(exact.converged[0])


def test_solver_config_validation() -> None:
    with pytest.raises(ValueError, match="solver.max_iterations"):
        SolverConfig(max_iterations=0)
    with pytest.raises(ValueError, match="solver.line_search_steps"):
        SolverConfig(line_search_steps=(1.5,))
    with pytest.raises(ValueError, match="costs.collision_violation_prob"):
        CostWeights(collision_violation_prob=1.0)


@pytest.mark.gpu
@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_cuda_matches_cpu(config: ILQRConfig) -> None:
    problem, _, _ = _hedge_problems()
    solver = TreeILQR(config)
    cpu = solver.solve(problem)
    gpu = solver.solve(problem.to("cuda"))
    torch.testing.assert_close(gpu.states.cpu(), cpu.states, atol=1e-8, rtol=0)


def test_numpy_kernel_matches_torch_backend(config: ILQRConfig) -> None:
    from mind.planning.examples import forest_segments, split_leaves

    problem = build_problem(forest_segments(split_leaves(9, 3)), ego_lateral_offset_m=0.5, ego_yaw_rad=0.03)
    fast = TreeILQR(config)
    slow = TreeILQR(dataclasses.replace(config, solver=dataclasses.replace(config.solver, backend="torch")))
    assert fast._numpy_backend(problem) and not slow._numpy_backend(problem)
    # (the numpy cost equals the torch cost: tests/planning/test_costs.py) the whole solve: same iterates, same result
    r_fast, r_slow = fast.solve(problem), slow.solve(problem)
    assert r_fast.iterations.tolist() == r_slow.iterations.tolist()
    assert r_fast.converged.tolist() == r_slow.converged.tolist()
    np.testing.assert_allclose(r_fast.states.numpy(), r_slow.states.numpy(), atol=1e-9, rtol=0)
    np.testing.assert_allclose(r_fast.cost.numpy(), r_slow.cost.numpy(), rtol=1e-12)
    # compiled step loops (default) vs numpy layer loops: the same iterates
    r_layers = TreeILQR(dataclasses.replace(config, solver=dataclasses.replace(config.solver, compiled=False))).solve(problem)
    assert r_layers.iterations.tolist() == r_fast.iterations.tolist()
    np.testing.assert_allclose(r_fast.states.numpy(), r_layers.states.numpy(), atol=1e-9, rtol=0)
    np.testing.assert_allclose(r_fast.cost.numpy(), r_layers.cost.numpy(), rtol=1e-12)
    with pytest.raises(ValueError, match="solver.backend"):
        SolverConfig(backend="jax")
    with pytest.raises(ValueError, match="solver.compiled"):
        SolverConfig(compiled="yes")


def test_compiled_rollout_and_backward_pass_equal_the_layer_loops(config: ILQRConfig) -> None:
    from mind.planning.examples import forest_segments, split_leaves
    from mind.planning.ilqr.numpy_kernel import NumpyTreeKernel

    problem = build_problem(forest_segments(split_leaves(12, 3)), ego_lateral_offset_m=0.5, ego_yaw_rad=0.03)
    dyn = config.dynamics
    args = (problem, dyn.dt_s, dyn.wheelbase_m, config.limits.steer_max_rad, config.limits.speed_min_mps)
    layers, compiled = NumpyTreeKernel(*args, compiled=False), NumpyTreeKernel(*args, compiled=True)
    rng = np.random.default_rng(3)
    n, nb = problem.num_steps, problem.num_trees
    x0 = problem.x0.numpy()
    base = rng.normal(0.0, 2.0, (4, n, 2))  # large enough to hit the steer clamp and the speed floor
    k_x, x_old = rng.normal(0.0, 0.3, (n, 2, 6)), rng.normal(0.0, 1.0, (n, 6))
    for k, xo in ((None, None), (k_x, x_old)):
        xs_l, us_l = layers.rollout(x0, base, k, xo)
        xs_c, us_c = compiled.rollout(x0, base, k, xo)
        np.testing.assert_allclose(xs_c, xs_l, rtol=1e-13, atol=1e-12)
        np.testing.assert_allclose(us_c, us_l, rtol=1e-13, atol=1e-12)
    assert np.isclose(np.abs(xs_c[..., 5]).max(), config.limits.steer_max_rad)
    # backward pass on random positive semi-definite models
    a_hat = np.tile(np.eye(7), (n, 1, 1)) + rng.normal(0.0, 0.1, (n, 7, 7))
    root = rng.normal(0.0, 1.0, (n, 7, 7))
    m_state = root @ root.transpose(0, 2, 1)
    l_ue, r_uu = rng.normal(0.0, 1.0, (n, 2, 7)), np.tile(np.eye(2), (n, 1, 1)) * 0.5
    b_diag = np.full((n, 2), dyn.dt_s)
    b_diag[::5, 1] = 0.0  # clamped steering rows
    for got, want in zip(compiled.riccati(a_hat, m_state, l_ue, r_uu, b_diag),
                         layers.riccati(a_hat, m_state, l_ue, r_uu, b_diag), strict=True):
        np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-10)
    assert nb == 3


def test_hard_limits_hold_from_standstill_beside_the_route(config: ILQRConfig) -> None:
    # standstill, 3 m beside the route and turned away from it: without the clamped rollout the
    # Gauss-Newton steps at v ~ 0 ask for steering far beyond the limit and negative speeds
    segs = [ScenarioSegment(-1, 5, 1.0, ego_speed_mps=0.0), ScenarioSegment(0, 20, 0.6, cut_in=True),
            ScenarioSegment(0, 20, 0.4)]
    problem = build_problem(segs, ego_speed_mps=0.0, ego_lateral_offset_m=3.0, ego_yaw_rad=0.6, target_speed_mps=8.0)
    lim = config.limits
    fast = TreeILQR(config)
    slow = TreeILQR(dataclasses.replace(config, solver=dataclasses.replace(config.solver, backend="torch")))
    r_fast, r_slow = fast.solve(problem), slow.solve(problem)
    for res in (r_fast, r_slow):
        assert not bool(res.fallback.any())
        assert float(res.states[:, S.STEER].abs().max()) <= lim.steer_max_rad + 1e-12
        assert float(res.states[:, S.V].min()) >= lim.speed_min_mps - 1e-12
        # the reported controls reproduce the states (steer rates are the applied ones)
        torch.testing.assert_close(fast.rollout(problem, res.controls), res.states, rtol=0, atol=1e-9)
    # many steps sit exactly on the steer clamp, where which Jacobian rows are free flips on 1e-16
    # rounding differences between numpy's and torch's trig, so the two backtracking solves may take
    # different (equally good) paths; the parallel line search, insensitive to marginal Armijo
    # decisions, follows the same path on both
    np.testing.assert_allclose(r_fast.cost.numpy(), r_slow.cost.numpy(), rtol=1e-2)
    par = dataclasses.replace(config.solver, line_search="parallel")
    r_fast = TreeILQR(dataclasses.replace(config, solver=par)).solve(problem)
    r_slow = TreeILQR(dataclasses.replace(config, solver=dataclasses.replace(par, backend="torch"))).solve(problem)
    assert r_fast.iterations.tolist() == r_slow.iterations.tolist()
    np.testing.assert_allclose(r_fast.states.numpy(), r_slow.states.numpy(), atol=1e-9, rtol=0)
    np.testing.assert_allclose(r_fast.cost.numpy(), r_slow.cost.numpy(), rtol=1e-10)
    # the clamp is what keeps the limits: without it the same solve leaves them
    soft = TreeILQR(dataclasses.replace(config, solver=dataclasses.replace(config.solver, hard_limits=False)))
    assert float(soft.solve(problem).states[:, S.STEER].abs().max()) > 2.0 * lim.steer_max_rad


def test_line_search_modes_reach_the_same_optimum(config: ILQRConfig) -> None:
    problem = build_problem([ScenarioSegment(-1, 5, 1.0), ScenarioSegment(0, 20, 0.3, cut_in=True),
                             ScenarioSegment(0, 20, 0.7)], ego_lateral_offset_m=0.6, ego_yaw_rad=0.04)
    results = {}
    for mode in ("backtracking", "parallel"):
        solver = TreeILQR(dataclasses.replace(config, solver=dataclasses.replace(config.solver, line_search=mode)))
        results[mode] = solver.solve(problem)
        assert bool(results[mode].converged.all()) and float(results[mode].cost[0]) < float(results[mode].initial_cost[0])
    back, par = float(results["backtracking"].cost[0]), float(results["parallel"].cost[0])
    assert abs(back - par) <= 1e-3 * par
    with pytest.raises(ValueError, match="solver.line_search"):
        SolverConfig(line_search="golden")
