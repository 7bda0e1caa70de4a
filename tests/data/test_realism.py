"""Realism statistics on hand-made tracks with known motion, and the normalised distance."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from mind.data.realism import collect, normalised_w1, scenario_quantities, source_counts
from mind.types import DT_S
from tests.sim.conftest import NUM_STEPS, make_scenario


def test_constant_speed_tracks_have_no_acceleration_and_exact_speeds():
    sc = make_scenario(ego_speed=6.0, leader_speed=4.0)
    q = scenario_quantities(sc)
    speeds = np.unique(np.round(q["speed/vehicle"], 9))
    assert set(speeds) == {4.0, 5.0, 6.0}  # leader, crossing car, ego
    np.testing.assert_allclose(q["lon_accel/vehicle"], 0.0, atol=1e-9)
    np.testing.assert_allclose(q["lat_accel/vehicle"], 0.0, atol=1e-9)
    np.testing.assert_allclose(q["curvature/vehicle"], 0.0, atol=1e-9)
    np.testing.assert_allclose(q["velocity_fd_gap_mps/vehicle"], 0.0, atol=1e-9)
    # the standing pedestrian is stopped all along: no jitter, no heading change
    np.testing.assert_allclose(q["jitter_slow_m/pedestrian"], 0.0, atol=1e-12)
    # at the current step (4.9 s) the leader is 30 m ahead and the crossing car 34 m away; the pedestrian 9 m
    assert q["agents_near_pedestrian"][0] == 1.0 and q["agents_near_vehicle"][0] == 2.0


def test_braking_and_a_circle_give_their_acceleration_curvature_and_stop():
    sc = make_scenario()
    t = sc.tracks
    time = np.arange(NUM_STEPS) * DT_S
    pos, vel, head = t.positions.copy(), t.velocities.copy(), t.headings.copy()
    # leader (row 1): brakes at 2 m/s^2 from 8 m/s to a stop at 4 s, then stands
    v = np.clip(8.0 - 2.0 * time, 0.0, None)
    vel[1] = np.stack([v, np.zeros_like(v)], -1)
    pos[1, :, 0] = 40.0 + np.concatenate([[0.0], np.cumsum(v[:-1] * DT_S)])
    # crossing car (row 2): a circle of radius 20 m at 5 m/s
    omega = 5.0 / 20.0
    ang = omega * time
    pos[2] = np.stack([20.0 * np.cos(ang), 20.0 * np.sin(ang)], -1)
    head[2] = ang + np.pi / 2
    vel[2] = 5.0 * np.stack([np.cos(head[2]), np.sin(head[2])], -1)
    valid = t.valid.copy()
    valid[2] = True
    sc = sc.replace(tracks=replace(t, positions=pos, velocities=vel, headings=head, valid=valid))
    leader = scenario_quantities(sc.replace(tracks=sc.tracks.select(np.array([0, 1]))))
    assert np.isclose(np.median(leader["lon_accel/vehicle"][leader["lon_accel/vehicle"] < -0.1]), -2.0)
    # the stopped part: 7 s of the leader's 11 s (ego never stops)
    np.testing.assert_allclose(sorted(leader["stop_share/vehicle"]), [0.0, 70 / 110], atol=0.011)
    assert np.isclose(leader["stop_duration_s/vehicle"].max(), 7.0, atol=0.11)
    circle = scenario_quantities(sc.replace(tracks=sc.tracks.select(np.array([0, 2]))))
    ok = circle["curvature/vehicle"] > 1e-6
    np.testing.assert_allclose(circle["curvature/vehicle"][ok], 1.0 / 20.0, rtol=1e-2)
    np.testing.assert_allclose(np.abs(circle["yaw_rate/vehicle"][np.abs(circle["yaw_rate/vehicle"]) > 1e-6]), omega,
                               rtol=1e-6)
    np.testing.assert_allclose(np.abs(circle["lat_accel/vehicle"][np.abs(circle["lat_accel/vehicle"]) > 1e-6]),
                               5.0 * omega, rtol=2e-2)


def test_pooling_and_the_normalised_distance():
    rng = np.random.default_rng(0)
    real = rng.normal(0.0, 2.0, 20000)
    assert normalised_w1(real, real) == 0.0
    assert normalised_w1(real + 2.0, real) == pytest.approx(1.0, rel=0.02)  # a shift by one std
    assert np.isnan(normalised_w1(np.zeros(0), real))
    pooled = collect([make_scenario(), make_scenario(ego_speed=3.0)])
    assert len(pooled["agents_near_vehicle"]) == 2


def test_source_counts_count_tracks_for_track_quantities_and_scenes_for_the_rest():
    sc = make_scenario(ego_speed=6.0, leader_speed=4.0)
    one = source_counts([sc])
    # ego, leader and crossing car are the vehicles; one standing pedestrian
    assert one["speed/vehicle"] == 3 and one["speed/pedestrian"] == 1
    assert "speed/cyclist" not in one  # no cyclist: no source
    assert one["agents_near_vehicle"] == 1 and one["lanes_near"] == 1  # per scene
    three = source_counts([sc, sc, sc])
    assert three["speed/pedestrian"] == 3 and three["agents_near_vehicle"] == 3
    # a quantity whose values all come from one track: the benchmark does not score it
    from benchmarks.realism import compare

    real = collect([sc])
    report = compare(real, real, {**one, "__scenes__": 1})
    assert not report["speed/pedestrian"]["scored"] and report["speed/vehicle"]["scored"]
    assert report["speed/vehicle"]["w1_norm"] == 0.0
