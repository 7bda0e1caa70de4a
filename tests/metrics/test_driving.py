"""Closed-loop driving metrics on constructed trajectories (hand-computed values)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mind.core.geometry import Route
from mind.core.state import S
from mind.metrics.driving import ComfortBounds, DrivingMetricsConfig, comfort_metrics, driving_metrics

DT = 0.1
CAR = np.array([4.6, 1.9])


def ego_line(v: np.ndarray, acc: np.ndarray, x0: float = 0.0) -> np.ndarray:
    """Ego states ``[T, 6]`` driving along +x with speeds ``v`` and accelerations ``acc``."""
    x = np.zeros((len(v), 6))
    x[:, S.X] = x0 + np.concatenate([[0.0], np.cumsum(v[:-1] * DT)])
    x[:, S.V] = v
    x[:, S.ACC] = acc
    return x


def no_agents(t: int):
    return np.zeros((0, t, 2)), np.zeros((0, t)), np.zeros((0, t, 2)), np.zeros((0, t), bool), np.zeros((0, 2))


ROUTE = Route.from_points(np.array([[-10.0, 0.0], [500.0, 0.0]]))


def test_constant_speed() -> None:
    t = 61
    ego = ego_line(np.full(t, 5.0), np.zeros(t))
    m = driving_metrics(ego, DT, CAR, *no_agents(t), route=ROUTE, latencies_s=np.array([0.01, 0.03, 0.02]))
    assert m.avg_speed_mps == pytest.approx(5.0)
    assert m.max_abs_acc_mps2 == 0.0 and m.rms_acc_mps2 == 0.0 and m.max_abs_jerk_mps3 == 0.0
    assert m.comfort_share == 1.0 and not m.collision
    assert m.progress_m == pytest.approx(5.0 * 6.0)
    assert m.duration_s == pytest.approx(6.0) and m.num_steps == 61
    assert m.latency_median_s == pytest.approx(0.02) and m.latency_p95_s == pytest.approx(0.029)
    assert math.isinf(m.min_distance_m) and math.isinf(m.min_ttc_s)
    d = m.as_dict()
    assert d["avg_speed_mps"] == pytest.approx(5.0) and d["collision"] == 0.0


def test_constant_acceleration() -> None:
    t = 51
    time = np.arange(t) * DT
    ego = ego_line(2.0 + 1.5 * time, np.full(t, 1.5))
    m = driving_metrics(ego, DT, CAR, *no_agents(t))
    assert m.avg_speed_mps == pytest.approx(2.0 + 1.5 * 2.5)  # mean of t over [0, 5] is 2.5
    assert m.max_abs_acc_mps2 == pytest.approx(1.5) and m.rms_acc_mps2 == pytest.approx(1.5)
    assert m.max_abs_jerk_mps3 == pytest.approx(0.0) and m.comfort_share == 1.0


def test_braking_rms_and_max() -> None:
    acc = np.array([0.0, -1.0, -2.0, -3.0, 0.0])
    ego = ego_line(np.full(5, 8.0), acc)
    m = driving_metrics(ego, DT, CAR, *no_agents(5))
    assert m.max_abs_acc_mps2 == pytest.approx(3.0)
    assert m.rms_acc_mps2 == pytest.approx(np.sqrt((0 + 1 + 4 + 9 + 0) / 5))
    assert m.max_abs_jerk_mps3 == pytest.approx(30.0)  # from -3 to 0 in 0.1 s


def test_jerk_spike_and_comfort_share() -> None:
    acc = np.zeros(21)
    acc[10:] = 1.0  # one jump of 1 m/s² in 0.1 s: jerk 10 m/s³ once
    ego = ego_line(np.full(21, 5.0), acc)
    m = driving_metrics(ego, DT, CAR, *no_agents(21))
    assert m.max_abs_jerk_mps3 == pytest.approx(10.0)
    assert m.comfort_share == pytest.approx(19 / 20)
    # accelerations beyond nuPlan's bounds count as uncomfortable
    acc2 = np.array([0.0, 0.3, 0.6, 0.9, 1.2, 1.5, 1.8, 2.1, 2.4, 2.7, 3.0])  # jerk 3 m/s³ < 4.13
    mx, share = comfort_metrics(acc2, DT, ComfortBounds())
    assert mx == pytest.approx(3.0) and share == pytest.approx(8 / 10)  # a = 2.7, 3.0 exceed 2.40


def test_collision_at_fault_and_distance() -> None:
    """Ego at 5 m/s runs into a stopped car 12 m ahead (centres): contact once the gap closes."""
    t = 31
    ego = ego_line(np.full(t, 5.0), np.zeros(t))
    a_xy = np.zeros((1, t, 2))
    a_xy[0, :, 0] = 12.0
    args = (a_xy, np.zeros((1, t)), np.zeros((1, t, 2)), np.ones((1, t), bool), CAR[None])
    m = driving_metrics(ego, DT, CAR, *args)
    # centre gap 12 - 5 t < 4.6 for t > 1.48 s -> first overlapping sample at 1.5 s
    assert m.collision and m.at_fault_collision
    assert m.first_collision_time_s == pytest.approx(1.5)
    assert m.num_collision_steps == t - 15 and m.num_collided_agents == 1
    assert m.min_distance_m == 0.0 and m.min_ttc_s == 0.0


def test_rear_ended_stopped_ego_is_not_at_fault() -> None:
    t = 21
    ego = ego_line(np.zeros(t), np.zeros(t), x0=20.0)
    a_xy = np.zeros((1, t, 2))
    a_xy[0, :, 0] = 10.0 + 0.5 * np.arange(t)  # approaches from behind at 5 m/s
    vel = np.zeros((1, t, 2))
    vel[0, :, 0] = 5.0
    m = driving_metrics(ego, DT, CAR, a_xy, np.zeros((1, t)), vel, np.ones((1, t), bool), CAR[None])
    assert m.collision and not m.at_fault_collision


def test_min_distance_and_ttc() -> None:
    t = 11
    ego = ego_line(np.full(t, 10.0), np.zeros(t))
    # a parked car 3.5 m to the left (never hit): distance 3.5 - 1.9
    # a stopped car on the ego's lane 30 m ahead of the ego's start: TTC at step 0 = (30 - 4.6) / 10
    a_xy = np.array([np.stack([np.full(t, 0.0), np.full(t, 3.5)], -1), np.stack([np.full(t, 30.0), np.zeros(t)], -1)])
    valid = np.ones((2, t), bool)
    m = driving_metrics(ego, DT, CAR, a_xy, np.zeros((2, t)), np.zeros((2, t, 2)), valid, np.stack([CAR, CAR]))
    assert m.min_distance_m == pytest.approx(3.5 - 1.9)
    # at the last step the ego is at x = 10: gap 20 - 4.6 = 15.4 -> first overlap sample at 1.6 s
    assert m.min_ttc_s == pytest.approx(1.6)
    # invalid agents are ignored
    m2 = driving_metrics(ego, DT, CAR, a_xy, np.zeros((2, t)), np.zeros((2, t, 2)), valid & [[False], [True]],
                         np.stack([CAR, CAR]))
    assert m2.min_distance_m == pytest.approx(20.0 - 4.6)


def test_ego_box_offset_moves_the_box() -> None:
    """The ego state is its rear axle; the box centre lies ``ego_box_offset_m`` ahead."""
    t = 2
    ego = ego_line(np.zeros(t), np.zeros(t))
    a_xy = np.array([[[-3.5, 0.0], [-3.5, 0.0]]])
    args = (a_xy, np.zeros((1, t)), np.zeros((1, t, 2)), np.ones((1, t), bool), CAR[None])
    assert driving_metrics(ego, DT, CAR, *args).collision
    m = driving_metrics(ego, DT, CAR, *args, ego_box_offset_m=1.4)
    assert not m.collision and m.min_distance_m == pytest.approx(3.5 + 1.4 - 4.6)


def test_bad_inputs_raise() -> None:
    with pytest.raises(ValueError, match="ego_states"):
        driving_metrics(np.zeros((3, 4)), DT, CAR, *no_agents(3))
    with pytest.raises(ValueError, match="min_lon_accel_mps2"):
        ComfortBounds(min_lon_accel_mps2=3.0)
    with pytest.raises(ValueError, match="ttc_step_s"):
        DrivingMetricsConfig(ttc_step_s=0.0)
