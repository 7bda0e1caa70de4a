import numpy as np
import pytest

from mind.metrics.prediction import aggregate, scenario_metrics


def _line(speed, n=60, y=0.0):
    t = np.arange(1, n + 1) * 0.1
    return np.stack([speed * t, np.full(n, y)], -1)


def test_scenario_metrics_hand_computed():
    # two actors far apart; world 0 exact, world 1 offset by 3 m laterally for actor 0
    gt = np.stack([_line(5.0), _line(5.0, y=20.0)])
    w0 = gt.copy()
    w1 = gt.copy()
    w1[0, :, 1] += 3.0
    forecasts = np.stack([w0, w1], axis=1)  # [M=2, K=2, N, 2]
    m = scenario_metrics("s", "street", forecasts, gt, np.array([0.25, 0.75]))
    assert m.min_ade == pytest.approx(0.0)
    assert m.min_fde == pytest.approx(0.0)
    assert m.best_world == 0
    assert m.num_missed == 0 and m.num_collided == 0
    # brier-FDE of world 0 = 0 + (1 - 0.25)^2 ; world 1 = 1.5 + (1-0.75)^2 -> min is 0.5625
    assert m.brier_min_fde == pytest.approx(min(0.75**2, 1.5 + 0.25**2))


def test_misses_and_collisions_in_best_world():
    gt = np.stack([_line(5.0), _line(5.0, y=0.5)])  # actors 0.5 m apart: colliding in GT-like world
    w = gt.copy()
    w[1, -1] += np.array([2.5, 0.0])  # actor 1 final error 2.5 m -> miss
    m = scenario_metrics("s", "intersection", w[:, None], gt, np.array([1.0]))
    assert m.num_missed == 1
    assert m.num_collided == 2
    s = aggregate([m, m])
    assert s.actor_mr6 == pytest.approx(0.5)
    assert s.actor_cr6 == pytest.approx(1.0)
    assert s.avg_min_fde6 == pytest.approx(2.5 / 2)


def test_bad_shapes_raise_clearly():
    with pytest.raises(ValueError, match="scene-x: gt must be"):
        scenario_metrics("scene-x", "street", np.zeros((2, 6, 60, 2)), np.zeros((3, 60, 2)), np.ones(6) / 6)
    with pytest.raises(ValueError, match="NaN"):
        f = np.zeros((1, 6, 60, 2))
        f[0, 0, 0, 0] = np.nan
        scenario_metrics("s", "street", f, np.zeros((1, 60, 2)), np.ones(6) / 6)
