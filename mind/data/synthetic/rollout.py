"""Running the drivers over a scene: the recorded Frenet states of every agent at every step.

:func:`rollout` steps :func:`mind.data.synthetic.drivers.step` from step 0 to the horizon (110
steps, 11 s at 10 Hz), or, given re-drawn intents at the current step, only the future after it
(the first 50 steps are copied from the base rollout). :func:`local_tracks` turns the record
into poses in the layout's local frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mind.data.synthetic.driver_state import DriverParams, SimState
from mind.data.synthetic.drivers import route_poses, step
from mind.data.synthetic.sampling import SceneSetup
from mind.types import NUM_OBSERVED_STEPS, NUM_TOTAL_STEPS


@dataclass(frozen=True)
class Rollout:
    """Recorded states ``[T, A]`` (route, Frenet ``s, d, e`` in m/rad, speed ``v`` m/s, ``valid``,
    ``maneuvering``), the state at the current step and the parameters that produced them."""

    route: np.ndarray  # [T, A]
    s: np.ndarray
    d: np.ndarray
    e: np.ndarray
    v: np.ndarray
    valid: np.ndarray
    maneuvering: np.ndarray
    state_at_current: SimState
    params: DriverParams


def _run(setup: SceneSetup, state: SimState, params: DriverParams, first: int, out: dict[str, np.ndarray],
         snapshot_at: int | None = None) -> tuple[SimState, SimState | None]:
    """Record ``state`` at step ``first`` and step until the horizon, writing into ``out``
    (preallocated ``[T, A]`` buffers; ``maneuvering`` is filled from the recorded lateral targets)."""
    snap = None
    world = setup.world
    route, s, d, e, v = out["route"], out["s"], out["d"], out["e"], out["v"]
    valid, d_target, passing = out["valid"], out["d_target"], out["passing"]
    for t in range(first, NUM_TOTAL_STEPS):
        if t > first:
            state = step(state, world, params)
        route[t], s[t], d[t], e[t], v[t] = state.route, state.s, state.d, state.e, state.v
        valid[t], d_target[t], passing[t] = state.active, state.d_target, state.passing
        if t == snapshot_at:
            snap = state
    # SimState.maneuvering over all recorded steps at once
    sl = slice(first, NUM_TOTAL_STEPS)
    out["maneuvering"][sl] = passing[sl] | (np.abs(d_target[sl] - d[sl]) > 0.1)
    return state, snap


def rollout(setup: SceneSetup, future: tuple[SimState, DriverParams] | None = None,
             base: Rollout | None = None) -> Rollout:
    """Simulate ``setup`` over the whole horizon, or (``future`` = re-drawn state and parameters at
    the current step, ``base`` = the rollout to continue) only the steps after the current one."""
    a = len(setup.state.s)
    t = NUM_TOTAL_STEPS
    fields = ("route", "s", "d", "e", "v", "valid", "maneuvering")
    if base is None:
        out = {k: np.zeros((t, a)) for k in ("s", "d", "e", "v", "d_target")}
        out["route"] = np.zeros((t, a), np.int64)
        for k in ("valid", "maneuvering", "passing"):
            out[k] = np.zeros((t, a), bool)
        _, snap = _run(setup, setup.state, setup.params, 0, out, snapshot_at=NUM_OBSERVED_STEPS - 1)
        params = setup.params
    else:
        out = {k: getattr(base, k).copy() for k in fields}
        out["d_target"] = np.zeros((t, a))
        out["passing"] = np.zeros((t, a), bool)
        snap = base.state_at_current
        state, params = future
        cur = NUM_OBSERVED_STEPS - 1
        state = step(state, setup.world, params)
        _run(setup, state, params, cur + 1, out)
    return Rollout(**{k: out[k] for k in fields}, state_at_current=snap, params=params)


def local_tracks(setup: SceneSetup, ro: Rollout):
    """Local-frame ``xy [A, T, 2]`` (m), ``heading [A, T]`` (rad) and ``valid [A, T]`` of a rollout."""
    xy, heading = route_poses(setup.layout, ro.route.T, ro.s.T, ro.d.T, ro.e.T)
    return xy, heading, ro.valid.T  # [A, T, 2], [A, T], [A, T]
