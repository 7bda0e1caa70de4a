"""What a planner does with an observation it cannot fully trust (every planner, every cycle).

A tracker can hand over a state with a ``nan`` or ``inf`` in it, or an object whose box already
overlaps the ego. Nothing non-finite may reach the scene network (one ``nan`` agent spreads through
attention to every agent's prediction), and nothing may silently vanish either. Each cycle:

1. :func:`sanitize_observation` masks every history step of an agent whose position, heading or
   velocity is non-finite (``valid = False`` there, the values zeroed) and drops an agent whose
   *current* state is non-finite (all its steps invalid: where it is now is unknown). The ego's own
   current step is rebuilt from the exact ``ego_state``. The agents that remain all count.
2. :func:`agents_in_contact` lists the agents whose current box already overlaps the ego's box.
3. The planner flags the cycle (:attr:`mind.sim.env.PlanOutput.warnings`) with what was masked,
   dropped or touching, and bounds its control (:func:`clip_control`) to what the vehicle accepts
   (the simulator's actuation bounds; a clipped control alone is not a degraded plan).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from mind.core.geometry import boxes_overlap
from mind.core.interfaces import Observation
from mind.core.state import S, U
from mind.types import box_sizes


@dataclass(frozen=True)
class SanitizeReport:
    """What :func:`sanitize_observation` changed.

    Attributes:
        masked_steps: history steps (agent, step) that were non-finite and are now invalid.
        dropped_tracks: ``Scenario.tracks`` rows dropped for a non-finite current state.
        dropped_ids: their track ids.
    """

    masked_steps: int = 0
    dropped_tracks: tuple[int, ...] = ()
    dropped_ids: tuple[str, ...] = ()

    @property
    def clean(self) -> bool:
        return self.masked_steps == 0 and not self.dropped_tracks

    def messages(self) -> tuple[str, ...]:
        """One warning per kind of change (empty when the observation was clean)."""
        out = []
        if self.dropped_tracks:
            ids = ", ".join(self.dropped_ids[:5]) + (" ..." if len(self.dropped_ids) > 5 else "")
            out.append(f"dropped {len(self.dropped_tracks)} agent(s) with a non-finite current state ({ids})")
        if self.masked_steps:
            out.append(f"masked {self.masked_steps} non-finite history step(s)")
        return tuple(out)


def sanitize_observation(obs: Observation) -> tuple[Observation, SanitizeReport]:
    """``obs`` with every non-finite agent state masked or dropped (module docstring).

    Returns the observation unchanged (the same object) when it is clean. ``obs.ego_state`` must be
    finite (the planners check it first).
    """
    sc = obs.scenario
    t = sc.tracks
    finite = (
        np.isfinite(t.positions).all(-1) & np.isfinite(t.headings) & np.isfinite(t.velocities).all(-1)
    )  # [A, T]
    e = sc.ego_index
    cur = sc.current_step
    ego_bad_now = not bool(finite[e, cur] and t.valid[e, cur])
    bad = t.valid & ~finite
    if not bad.any() and not ego_bad_now:
        return obs, SanitizeReport()
    valid = t.valid & finite
    dropped = np.flatnonzero(bad[:, cur])
    dropped = dropped[dropped != e]
    valid[dropped] = False
    positions = np.where(valid[..., None], np.nan_to_num(t.positions, nan=0.0, posinf=0.0, neginf=0.0), 0.0)
    headings = np.where(valid, np.nan_to_num(t.headings, nan=0.0, posinf=0.0, neginf=0.0), 0.0)
    velocities = np.where(valid[..., None], np.nan_to_num(t.velocities, nan=0.0, posinf=0.0, neginf=0.0), 0.0)
    ego = np.asarray(obs.ego_state, dtype=np.float64)
    positions[e, cur] = ego[[S.X, S.Y]]
    headings[e, cur] = ego[S.YAW]
    velocities[e, cur] = ego[S.V] * np.array([math.cos(ego[S.YAW]), math.sin(ego[S.YAW])])
    valid[e, cur] = True
    tracks = replace(t, positions=positions, headings=headings, velocities=velocities, valid=valid)
    kept = np.ones(t.num_agents, dtype=bool)
    kept[dropped] = False
    report = SanitizeReport(
        masked_steps=int(bad[kept].sum()) - int(bad[e, cur]),
        dropped_tracks=tuple(int(i) for i in dropped),
        dropped_ids=tuple(str(t.track_ids[i]) for i in dropped),
    )
    return replace(obs, scenario=sc.replace(tracks=tracks)), report


def agents_in_contact(obs: Observation, ego_length_m: float, ego_width_m: float, ego_offset_m: float) -> np.ndarray:
    """Track rows ``[C]`` whose current box overlaps the ego's box (centre ``ego_offset_m`` ahead of
    the state's ``(x, y)``). Non-finite or invalid agents never count."""
    sc = obs.scenario
    t = sc.tracks
    cur = sc.current_step
    others = t.valid[:, cur] & np.isfinite(t.positions[:, cur]).all(-1) & np.isfinite(t.headings[:, cur])
    others[sc.ego_index] = False
    rows = np.flatnonzero(others)
    if len(rows) == 0:
        return rows
    ego = np.asarray(obs.ego_state, dtype=np.float64)
    centre = ego[[S.X, S.Y]] + ego_offset_m * np.array([math.cos(ego[S.YAW]), math.sin(ego[S.YAW])])
    hit = boxes_overlap(centre[None], np.array([ego[S.YAW]]), np.array([[ego_length_m, ego_width_m]]),
                        t.positions[rows, cur], t.headings[rows, cur], box_sizes(t.object_types[rows]))
    return rows[hit]


def clip_control(control: np.ndarray, max_jerk_mps3: float, max_steer_rate_radps: float) -> tuple[np.ndarray, bool]:
    """``control [2]`` (jerk, steer rate) clipped to the bounds, and whether it had to be (a
    non-finite entry becomes 0 and counts as clipped)."""
    c = np.asarray(control, dtype=np.float64)
    out = np.nan_to_num(c, nan=0.0, posinf=0.0, neginf=0.0)
    out[U.JERK] = np.clip(out[U.JERK], -max_jerk_mps3, max_jerk_mps3)
    out[U.STEER_RATE] = np.clip(out[U.STEER_RATE], -max_steer_rate_radps, max_steer_rate_radps)
    return out, bool(not np.array_equal(out, c))
