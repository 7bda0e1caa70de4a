"""Tree iLQR against CasADi + IPOPT on the same trajectory-tree problem."""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))  # the repository root holds benchmarks/

from benchmarks.ipopt_reference import compare, reference_problem, solve_ipopt  # noqa: E402
from mind.planning.reward import load_planner_config  # noqa: E402


def _check(small: bool) -> None:
    config = load_planner_config().ilqr
    c = compare(reference_problem(small=small), config, repeats=1)
    assert c.ipopt_status == "Solve_Succeeded"
    assert np.isfinite(c.ilqr_cost) and c.ilqr_cost > 0
    assert c.rel_cost_gap <= 0.01  # within 1% of IPOPT's optimum (or better)
    assert abs(c.rel_cost_gap) <= 0.01
    assert c.max_position_diff_m < 0.5


def test_small_instance_matches_ipopt() -> None:
    _check(small=True)


def test_steer_limit_is_a_state_bound_of_the_nlp() -> None:
    """A tight steering limit binds: IPOPT's optimum sits on the bound, the iLQR matches it unclamped."""
    base = load_planner_config().ilqr
    config = dataclasses.replace(base, limits=dataclasses.replace(base.limits, steer_max_rad=0.02))
    problem = reference_problem(small=True)
    c = compare(problem, config, repeats=1)
    assert c.ipopt_status == "Solve_Succeeded"
    assert c.ipopt_active_bounds > 0  # the limit is active at IPOPT's optimum
    assert c.ilqr_clamped_steps == 0  # the iLQR only touches it: the two problems coincide
    assert abs(c.rel_cost_gap) <= 0.01
    bounded = solve_ipopt(problem, config, repeats=1)
    assert np.abs(bounded.states[:, 5]).max() <= 0.02 + 1e-6
    # without hard limits only the soft barrier remains and IPOPT's optimum leaves the box
    soft = dataclasses.replace(config, solver=dataclasses.replace(config.solver, hard_limits=False))
    free = solve_ipopt(problem, soft, repeats=1)
    assert free.active_bounds == 0
    assert np.abs(free.states[:, 5]).max() > 0.02 + 1e-4
    assert free.cost < bounded.cost


@pytest.mark.slow
def test_reference_instance_matches_ipopt() -> None:
    _check(small=False)
