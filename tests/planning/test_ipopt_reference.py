"""Tree iLQR against CasADi + IPOPT on the same trajectory-tree problem."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))  # the repository root holds benchmarks/

from benchmarks.ipopt_reference import compare, reference_problem  # noqa: E402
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


@pytest.mark.slow
def test_reference_instance_matches_ipopt() -> None:
    _check(small=False)
