"""A tracker's signature on the observed history of a scenario.

AV2 tracks come from a perception tracker at 10 Hz: positions jitter by centimetres and drift
slowly, the reported velocity is the tracker's own estimate and disagrees with the finite
difference of the positions, and the heading of a parked or slow object sometimes flips by
pi. :func:`apply_tracker_noise` puts this signature on the **observed** steps of every track
but the ego's (the ego's pose comes from localisation); the future after the current step stays
the clean ground truth, so the prediction targets are unchanged. It works on any
:class:`~mind.data.scenario.Scenario` (procedural or on a real map); the settings are the
``tracker_*`` values of :class:`~mind.data.synthetic.config.SyntheticConfig`:

* position: white jitter (``tracker_position_jitter_m``) plus a smooth drift, the integral of
  an AR(1) drift velocity (per-axis std ``tracker_drift_speed_mps``, correlation time
  ``tracker_drift_time_s``) taken backwards from the current step, so the current position is
  the true one and the history wanders off (AV2's parked cars report velocity 0 while their
  positions creep by millimetres per step: small second differences, finite differences of a
  few cm/s);
* velocity: AR(1) noise (correlation time ``tracker_velocity_noise_time_s``) of std
  ``tracker_velocity_noise_mps`` times ``min(1, speed / tracker_velocity_noise_full_mps)`` (a
  stopped object reports 0);
* heading: AR(1) drift (correlation time ``tracker_drift_time_s``) of std
  ``tracker_heading_drift_rad`` times the same speed ramp; a track slower than
  :data:`SLOW_MPS` over its observed steps has, with ``tracker_heading_flip_prob``, one run of
  its observed headings reversed (+pi);
* the position and heading amplitudes of a track are scaled by one log-uniform factor in
  ``[1 / s, s]``, ``s = tracker_track_spread`` (a few tracks are much worse than most);
* heading jitter at any speed, static-type objects excepted (a parked car's heading wobbles by ~1e-4 rad per step, a few
  tracks' by ~0.1, and wanders off over the history): a random walk taken backwards from the
  current step whose increments have std ``tracker_heading_jitter_rad`` times a per-track
  log-uniform factor in ``[1 / s_h, s_h]``, ``s_h = tracker_heading_jitter_spread``;
* with ``tracker_heading_jitter_moving_rad`` set, that heading walk's per-step std rises linearly
  from ``tracker_heading_jitter_rad`` at rest to it at ``tracker_velocity_noise_full_mps`` (AV2: a
  parked car's heading holds to ~3e-4 rad per step, a moving object's wanders more);
* the white jitter of a track has an extra log-uniform factor in ``[1 / s_j, s_j]``,
  ``s_j = tracker_jitter_spread`` (AV2's slow objects: a few tracks jitter by several cm while
  their drift stays small);
* pedestrians, when ``tracker_pedestrian_heading_jitter_rad`` is set, get their own heading
  random walk (per-step std that value times a per-track log-uniform factor in ``[1 / s_p, s_p]``,
  ``s_p = tracker_pedestrian_heading_jitter_spread``, scaled down linearly below :data:`SLOW_MPS`)
  instead of the general one: AV2 holds a standing pedestrian's heading nearly constant while a
  walking one's wanders by tenths of a radian over the history;
* cyclists and motorcyclists (small, few lidar returns) get their position jitter and drift
  multiplied by ``tracker_cyclist_noise_scale``.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Final

import numpy as np
from scipy.signal import lfilter

from mind.data.scenario import Scenario
from mind.data.synthetic.config import SyntheticConfig
from mind.types import DT_S, ObjectType, wrap_angle

#: Tracks whose observed speed stays below this (m/s) may have their heading flipped.
SLOW_MPS: Final[float] = 1.0
#: Object types whose heading never wanders (AV2's static objects keep one heading).
STATIC_TYPES: Final[tuple[ObjectType, ...]] = (ObjectType.STATIC, ObjectType.BACKGROUND, ObjectType.CONSTRUCTION,
                                               ObjectType.RIDERLESS_BICYCLE, ObjectType.UNKNOWN)
#: Object types whose position noise is scaled by ``tracker_cyclist_noise_scale``.
CYCLIST_TYPES: Final[tuple[ObjectType, ...]] = (ObjectType.CYCLIST, ObjectType.MOTORCYCLIST)


def tracker_noise_enabled(cfg: SyntheticConfig) -> bool:
    """Whether ``cfg`` asks for any tracker noise."""
    return (cfg.tracker_position_jitter_m + cfg.tracker_drift_speed_mps + cfg.tracker_velocity_noise_mps
            + cfg.tracker_heading_drift_rad + cfg.tracker_heading_flip_prob + cfg.tracker_heading_jitter_rad
            + (cfg.tracker_pedestrian_heading_jitter_rad or 0.0)) > 0


def _ar1(rng: np.random.Generator, shape: tuple[int, ...], rho: float) -> np.ndarray:
    """Unit-variance stationary AR(1) noise along axis 1 of ``shape`` ``[A, T, ...]``."""
    eps = rng.standard_normal(shape)
    eps[:, 1:] *= np.sqrt(1.0 - rho**2)
    return lfilter([1.0], [1.0, -rho], eps, axis=1)


def apply_tracker_noise(scenario: Scenario, cfg: SyntheticConfig, rng: np.random.Generator) -> Scenario:
    """``scenario`` with the tracker's signature on the observed steps of every non-ego track.

    Args:
        scenario: any scenario (map frame); its ground truth is not modified in place.
        cfg: the ``tracker_*`` settings (module docstring); all zero returns ``scenario`` itself.
        rng: the noise's own random stream (same stream, same noise).
    Returns:
        A new :class:`Scenario`: positions ``[A, T, 2]`` (m), velocities ``[A, T, 2]`` (m/s) and
        headings ``[A, T]`` (rad) changed at valid steps ``t < num_observed_steps`` of non-ego
        tracks; steps after the current one, invalid steps and the ego untouched.
    """
    if not tracker_noise_enabled(cfg):
        return scenario
    t = scenario.tracks
    a, n = t.positions.shape[:2]
    obs = np.zeros((a, n), bool)
    obs[:, : scenario.num_observed_steps] = True
    obs &= t.valid
    obs[scenario.ego_index] = False
    h = min(scenario.num_observed_steps, n)
    rho = float(np.exp(-DT_S / cfg.tracker_drift_time_s))
    spread = np.log(cfg.tracker_track_spread)
    scale = np.exp(rng.uniform(-spread, spread, (a, 1, 1)))  # per-track amplitude factor
    drift_v = cfg.tracker_drift_speed_mps * _ar1(rng, (a, h, 2), rho)  # [A, h, 2] m/s
    # e(t) = -sum_{k > t} u_k dt: zero at the current step (h - 1), wandering off backwards
    drift = -np.concatenate([np.cumsum(drift_v[:, :0:-1], axis=1)[:, ::-1], np.zeros((a, 1, 2))], axis=1) * DT_S
    white = cfg.tracker_position_jitter_m * rng.standard_normal((a, h, 2))
    dpos = scale * (white + drift)
    speed = np.linalg.norm(t.velocities[:, :h], axis=-1, keepdims=True)
    ramp = np.minimum(1.0, speed / cfg.tracker_velocity_noise_full_mps)  # [A, h, 1]: 0 when stopped
    rho_v = float(np.exp(-DT_S / cfg.tracker_velocity_noise_time_s))
    dvel = cfg.tracker_velocity_noise_mps * ramp * _ar1(rng, (a, h, 2), rho_v)
    dhead = cfg.tracker_heading_drift_rad * scale[..., 0] * ramp[..., 0] * _ar1(rng, (a, h), rho)
    slow = np.where(obs[:, :h], speed[..., 0], 0.0).max(axis=1) < SLOW_MPS
    flip = slow & (rng.random(a) < cfg.tracker_heading_flip_prob)
    start, stop = np.sort(rng.integers(0, h + 1, (2, a)), axis=0)
    steps = np.arange(h)[None]
    flipped = flip[:, None] & (steps >= start[:, None]) & (steps < stop[:, None])  # [A, h]
    if cfg.tracker_heading_jitter_rad > 0:  # drawn last: the streams above are unchanged without it
        spread_h = np.log(cfg.tracker_heading_jitter_spread)
        amp = cfg.tracker_heading_jitter_rad * np.exp(rng.uniform(-spread_h, spread_h, (a, 1)))
        if cfg.tracker_heading_jitter_moving_rad is not None:  # more on moving tracks (the same draws)
            amp = amp * (1.0 + (cfg.tracker_heading_jitter_moving_rad / cfg.tracker_heading_jitter_rad - 1.0)
                         * ramp[..., 0])  # [A, h]
        walk = amp * rng.standard_normal((a, h))  # per-step heading increments (rad)
        walk[np.isin(np.asarray(t.object_types), [int(x) for x in STATIC_TYPES])] = 0.0  # AV2: constant
        if cfg.tracker_pedestrian_heading_jitter_rad is not None:
            walk[np.asarray(t.object_types) == int(ObjectType.PEDESTRIAN)] = 0.0  # their own walk below
        # a random walk taken backwards from the current step (zero there), like the position drift
        dhead = dhead - np.concatenate([np.cumsum(walk[:, :0:-1], axis=1)[:, ::-1], np.zeros((a, 1))], axis=1)
    if cfg.tracker_jitter_spread > 1.0:  # drawn after the streams above: they are unchanged without it
        spread_j = np.log(cfg.tracker_jitter_spread)
        extra = np.exp(rng.uniform(-spread_j, spread_j, (a, 1, 1)))  # the white jitter's own per-track factor
        dpos = dpos + scale * (extra - 1.0) * white
    if cfg.tracker_pedestrian_heading_jitter_rad is not None:  # pedestrians' own heading random walk
        ped = np.asarray(t.object_types) == int(ObjectType.PEDESTRIAN)
        spread_p = np.log(cfg.tracker_pedestrian_heading_jitter_spread)
        amp_p = cfg.tracker_pedestrian_heading_jitter_rad * np.exp(rng.uniform(-spread_p, spread_p, (a, 1)))
        walking = np.minimum(1.0, speed[..., 0] / SLOW_MPS)  # a standing pedestrian holds its heading
        walk_p = np.where(ped[:, None], amp_p * walking * rng.standard_normal((a, h)), 0.0)
        dhead = dhead - np.concatenate([np.cumsum(walk_p[:, :0:-1], axis=1)[:, ::-1], np.zeros((a, 1))], axis=1)
    if cfg.tracker_cyclist_noise_scale != 1.0:
        k = np.where(np.isin(np.asarray(t.object_types), [int(x) for x in CYCLIST_TYPES]),
                     cfg.tracker_cyclist_noise_scale, 1.0)[:, None]  # [A, 1]
        dpos = dpos * k[..., None]
    dhead = dhead + np.pi * flipped
    m = obs[:, :h]
    pos, vel, head = t.positions.copy(), t.velocities.copy(), t.headings.copy()
    pos[:, :h] = np.where(m[..., None], pos[:, :h] + dpos, pos[:, :h])
    vel[:, :h] = np.where(m[..., None], vel[:, :h] + dvel, vel[:, :h])
    head[:, :h] = np.where(m, wrap_angle(head[:, :h] + dhead), head[:, :h])
    return replace(scenario, tracks=replace(t, positions=pos, velocities=vel, headings=head))
