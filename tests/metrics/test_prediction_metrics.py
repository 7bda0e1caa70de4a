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


def _circle(radius: float, speed: float, steps: int = 60, dt: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    """Mean positions ``[F, 2]`` of a left circle from the origin heading +x, and the start velocity."""
    ang = speed * dt * np.arange(1, steps + 1) / radius
    return np.stack([radius * np.sin(ang), radius * (1 - np.cos(ang))], -1), np.array([speed, 0.0])


def test_plausible_steps_accept_driving_and_reject_what_no_road_user_does():
    from mind.metrics.prediction import plausible_steps
    from mind.types import ObjectType

    t = 0.1 * np.arange(1, 61)
    veh, ped, cyc = int(ObjectType.VEHICLE), int(ObjectType.PEDESTRIAN), int(ObjectType.CYCLIST)
    straight = np.stack([10.0 * t, np.zeros_like(t)], -1)
    ok = plausible_steps(straight[None, None], np.array([[10.0, 0.0]]), np.array([veh]))
    assert ok.shape == (1, 1, 60) and ok.all()
    # braking from 10 m/s: at 5 m/s^2 plausible, at 10 m/s^2 not (while it brakes)
    for decel, expect in ((5.0, True), (7.9, True), (8.5, False), (10.0, False)):
        x = 10.0 * t - 0.5 * decel * t**2  # exact kinematics while it brakes (the first second)
        res = plausible_steps(np.stack([x, 0 * x], -1)[None, None], np.array([[10.0, 0.0]]), np.array([veh]))[0, 0]
        assert res[:10].all() == expect and res[:10].any() == expect  # the first step too (v0 is instantaneous)
    # a standing actor's jitter is not an acceleration
    jitter = np.random.default_rng(0).normal(0.0, 0.01, (60, 2))
    assert plausible_steps(jitter[None, None], np.zeros((1, 2)), np.array([veh])).all()
    # a jump from standing to 10 m/s in one step
    assert not plausible_steps(straight[None, None], np.zeros((1, 2)), np.array([veh]))[0, 0, 0]
    # curvature by type: a 10 m radius is fine for a car; 2 m is too tight for a car, not for a pedestrian
    wide, v0 = _circle(10.0, 5.0, steps=30)
    wide = np.concatenate([wide, np.repeat(wide[-1:], 30, 0) + np.outer(np.arange(1, 31) * 0.5, [0, 1])])  # then go on
    tight, v1 = _circle(2.0, 1.5, steps=30)
    tight = np.concatenate([tight, np.repeat(tight[-1:], 30, 0)])  # then stop
    assert plausible_steps(wide[None, None], v0[None], np.array([veh]))[0, 0, :25].all()
    assert not plausible_steps(tight[None, None], v1[None], np.array([veh]))[0, 0, :25].any()
    assert plausible_steps(tight[None, None], v1[None], np.array([ped]))[0, 0, :25].all()
    three, v3 = _circle(3.0, 1.5, steps=30)
    three = np.concatenate([three, np.repeat(three[-1:], 30, 0)])
    assert plausible_steps(three[None, None], v3[None], np.array([cyc]))[0, 0, :25].all()
    # a loop: 6 rad of turning along a gentle circle is implausible at every step; 3 rad is a U-turn
    loop, vl = _circle(8.0, 8.0)
    uturn, vu = _circle(8.0, 4.0)
    assert not plausible_steps(loop[None, None], vl[None], np.array([veh])).any()
    assert plausible_steps(uturn[None, None], vu[None], np.array([veh])).all()
    # frame-invariant: the same paths rotated
    c, s = np.cos(1.1), np.sin(1.1)
    rot = np.array([[c, -s], [s, c]])
    for path, v in ((loop, vl), (tight, v1), (straight, np.array([10.0, 0.0]))):
        a = plausible_steps(path[None, None], v[None], np.array([veh]))
        b = plausible_steps((path @ rot.T)[None, None], (v @ rot.T)[None], np.array([veh]))
        np.testing.assert_array_equal(a, b)


def test_plausible_share_is_pooled_over_steps():
    from mind.metrics.prediction import plausible_steps

    forecasts = np.zeros((2, 6, 60, 2))
    gt = np.zeros((2, 60, 2))
    good = scenario_metrics("a", "street", forecasts, gt, np.ones(6) / 6, np.ones((2, 6, 60), bool))
    half = scenario_metrics("b", "street", forecasts, gt, np.ones(6) / 6,
                            np.arange(2 * 6 * 60).reshape(2, 6, 60) % 2 == 0)
    assert (good.num_steps, good.num_plausible, half.num_plausible) == (720, 720, 360)
    assert aggregate([good, half]).plausible_share == 0.75
    assert np.isnan(aggregate([scenario_metrics("c", "street", forecasts, gt, np.ones(6) / 6)]).plausible_share)
    # a standing actor predicted to stand is plausible
    assert plausible_steps(np.zeros((1, 1, 60, 2)), np.zeros((1, 2)), np.array([0])).all()
