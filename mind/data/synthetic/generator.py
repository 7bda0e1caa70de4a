"""Synthetic scenes: ``(kind, seed) -> Scenario`` with latent intents.

A scene draws (from ``numpy.random.default_rng([kind code, seed, attempt])``) a layout variant,
the ego and the other agents on routes of the layout, each with a latent intent (route choice,
desired lane, a timid / normal / aggressive style setting IDM parameters and the critical gap;
:mod:`mind.data.synthetic.sampling`), then runs :func:`mind.data.synthetic.drivers.step` for 110
steps (11 s at 10 Hz; :mod:`mind.data.synthetic.rollout`). Agents that are due to appear later
enter at their route start (partial tracks, as in AV2); agents leave at the end of their route.
The result is checked (ego fully observed, oriented boxes never overlap,
``|a| <= max_abs_accel_mps2``, a focal candidate exists; :mod:`mind.data.synthetic.checks`); a
failing draw is redrawn with the next ``attempt``, so the output is still a pure function of
``(kind, seed, cfg)``.

``intent_seed`` re-draws every latent intent that is still open at the current step (t = 4.9 s,
step 49) from ``default_rng([kind code, seed, attempt, intent_seed, k])``: the first 50 steps
are identical for every ``intent_seed``, the future differs (a different style changes who
yields; a vehicle that has not reached its turn may pick another route; a highway driver may
want another lane).

Track categories follow AV2: the ego ``"AV"`` and fully observed tracks far from it are
``UNSCORED_TRACK``; one fully observed moving agent that comes closest to the ego in the future
is ``FOCAL_TRACK``; other fully observed moving agents within ``scored_radius_m`` of the ego at
the current step are ``SCORED_TRACK``; partially observed tracks are ``TRACK_FRAGMENT``.
Parked cars are ``ObjectType.STATIC`` (their true footprint, 4.6 x 1.9 m, is in
:attr:`SyntheticScene.footprint_m`).

Optional realism settings (all off by default, :class:`SyntheticConfig`): scenery beside the
lanes after the simulation (parked vehicles, static objects, standing pedestrians, then pedestrians walking along the sidewalk;
:mod:`mind.data.synthetic.scenery`, rows after the simulated agents, before the ego), partial
tracks (each track but the ego's and the focal one observed in one window only, with
``partial_track_prob``), and the tracker's signature on the observed steps
(:func:`mind.data.synthetic.tracker.apply_tracker_noise`). Each draws from its own random
stream, so the simulated agents are the same with or without them.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace
from typing import Final

import numpy as np

from mind.data.scenario import Crosswalks, Scenario, ScenarioError, ScenarioMap, Tracks
from mind.data.synthetic.checks import MIN_VALID_STEPS, check_rollout
from mind.data.synthetic.config import SyntheticConfig
from mind.data.synthetic.driver_state import DriverParams, SimState, World
from mind.data.synthetic.layouts import Layout
from mind.data.synthetic.rollout import Rollout, local_tracks, rollout
from mind.data.synthetic.sampling import SceneSetup, redraw_intents, sample_setup
from mind.data.synthetic.scenery import Scenery, Walkers, place_scenery, place_walkers
from mind.data.synthetic.tracker import apply_tracker_noise
from mind.types import (
    DT_S,
    EGO_TRACK_ID,
    NUM_OBSERVED_STEPS,
    NUM_TOTAL_STEPS,
    ObjectType,
    ScenarioKind,
    TrackCategory,
    wrap_angle,
)

logger = logging.getLogger(__name__)

KIND_CODE: Final[dict[ScenarioKind, int]] = {
    ScenarioKind.HIGHWAY: 1,
    ScenarioKind.STREET: 2,
    ScenarioKind.INTERSECTION: 3,
}
CITY: Final[str] = "synthetic"
TIMESTEP_NS: Final[int] = 100_000_000


@dataclass(frozen=True)
class SyntheticScene:
    """A generated scenario together with the simulation that produced it.

    Arrays indexed ``[A, ...]`` are in the scenario's track order (ego last).

    Attributes:
        scenario: the scenario (map frame).
        layout: road layout (local frame); ``rotation``/``translation`` map local to map frame
            (``p_map = p_local @ rotation.T + translation``).
        world, params: the simulation setup (agent order of the simulation, see ``sim_index``).
        state_at_current: :class:`SimState` at the current step (49), in simulation order.
        sim_index: int64 ``[A]`` simulation index of each track (-1: a scenery object, -2: a sidewalk walker).
        route: int64 ``[A, T]`` route followed at each step (-1: scenery).
        maneuvering: bool ``[A, T]`` changing lanes or passing at that step.
        style: int64 ``[A]`` latent style (0 timid, 1 normal, 2 aggressive) in the future.
        footprint_m: float64 ``[A, 2]`` true (length, width).
        attempt: the redraw index that produced the scene.
    """

    scenario: Scenario
    layout: Layout
    rotation: np.ndarray
    translation: np.ndarray
    world: World
    params: DriverParams
    state_at_current: SimState
    sim_index: np.ndarray
    route: np.ndarray
    maneuvering: np.ndarray
    style: np.ndarray
    footprint_m: np.ndarray
    attempt: int


def _transform_map(m: ScenarioMap, rot: np.ndarray, trans: np.ndarray) -> ScenarioMap:
    ln = m.lanes
    lanes = replace(
        ln,
        centerlines=ln.centerlines.transform(rot, trans),
        left_boundaries=ln.left_boundaries.transform(rot, trans),
        right_boundaries=ln.right_boundaries.transform(rot, trans),
    )
    cw = m.crosswalks
    crosswalks = Crosswalks(ids=cw.ids, edge1=cw.edge1 @ rot.T + trans, edge2=cw.edge2 @ rot.T + trans)
    return ScenarioMap(lanes=lanes, crosswalks=crosswalks, drivable_areas=m.drivable_areas.transform(rot, trans))


def _with_scenery(xy, heading, valid, speed, otype, sizes, scenery: Scenery):
    """Insert the scenery rows before the last row (the ego)."""
    t = valid.shape[1]

    def ins(x, rows):
        return np.concatenate([x[:-1], rows, x[-1:]])

    return (ins(xy, np.repeat(scenery.xy[:, None], t, axis=1)), ins(heading, np.repeat(scenery.heading[:, None], t, axis=1)),
            ins(valid, scenery.valid), ins(speed, np.zeros((scenery.num_objects, t))), ins(otype, scenery.object_types),
            ins(sizes, scenery.size_m))


def _with_walkers(xy, heading, valid, speed, otype, sizes, walkers: Walkers):
    """Insert the walker rows before the last row (the ego)."""

    def ins(x, rows):
        return np.concatenate([x[:-1], rows, x[-1:]])

    return (ins(xy, walkers.xy), ins(heading, walkers.heading), ins(valid, walkers.valid), ins(speed, walkers.speed),
            ins(otype, np.full(walkers.num_objects, int(ObjectType.PEDESTRIAN), np.int64)), ins(sizes, walkers.size_m))


def _partial_windows(valid: np.ndarray, exempt: np.ndarray, cfg: SyntheticConfig, rng: np.random.Generator) -> np.ndarray:
    """``valid [A, T]`` with, per non-exempt track and with ``partial_track_prob``, only one window of
    its valid span kept, log-uniform between ``max(MIN_VALID_STEPS, partial_track_min_s / DT_S)``
    steps and the whole span."""
    a, n = valid.shape
    first = np.argmax(valid, axis=1)
    last = n - 1 - np.argmax(valid[:, ::-1], axis=1)
    span = last - first + 1
    min_steps = max(MIN_VALID_STEPS, int(round(cfg.partial_track_min_s / DT_S)))
    cut = ~exempt & valid.any(axis=1) & (span > min_steps) & (rng.random(a) < cfg.partial_track_prob)
    # log-uniform window lengths: short fragments are the most common, as in AV2
    length = np.floor(min_steps * (np.maximum(span, min_steps) / min_steps) ** rng.random(a)).astype(np.int64)
    length = np.clip(length, min_steps, np.maximum(span, min_steps))
    start = first + np.floor(rng.random(a) * (span - length + 1)).astype(np.int64)
    steps = np.arange(n)[None]
    window = (steps >= start[:, None]) & (steps < (start + length)[:, None])
    return np.where(cut[:, None], valid & window, valid)


def _to_scene(kind: ScenarioKind, seed: int, setup: SceneSetup, ro: Rollout, cfg: SyntheticConfig,
              attempt: int, rng_noise: np.random.Generator) -> SyntheticScene:
    xy, heading, valid = local_tracks(setup, ro)
    # agents seen at fewer than MIN_VALID_STEPS steps are not tracks; ego last, so that track ids
    # sort as strings the way AV2's groupby orders them
    seen = np.flatnonzero(valid[1:].sum(axis=1) >= MIN_VALID_STEPS) + 1
    perm = np.concatenate([seen, [0]])
    xy, heading, valid = xy[perm], heading[perm], valid[perm]
    speed = ro.v.T[perm]
    otype = setup.object_types[perm].astype(np.int64)
    sizes = np.stack([setup.params.length_m, setup.params.width_m], -1)[perm]
    key = [KIND_CODE[kind], seed, attempt]
    scenery = place_scenery(setup.layout.map.lanes, xy, heading, valid, sizes, len(perm) - 1, cfg,
                            np.random.default_rng([*key, 8]))
    if scenery.num_objects:
        xy, heading, valid, speed, otype, sizes = _with_scenery(xy, heading, valid, speed, otype, sizes, scenery)
    present = valid.copy()
    present[len(perm) - 1:-1] = True  # a scenery object stands there even while the ego does not see it
    walkers = place_walkers(setup.layout.map.lanes, xy, heading, present, sizes, len(otype) - 1, cfg,
                            np.random.default_rng([*key, 11]), DT_S)
    if walkers.num_objects:
        xy, heading, valid, speed, otype, sizes = _with_walkers(xy, heading, valid, speed, otype, sizes, walkers)
    n_sim = len(perm) - 1  # simulated agents before the scenery rows
    a = len(otype)
    rot, trans = setup.rotation, setup.translation
    theta = float(np.arctan2(rot[1, 0], rot[0, 0]))
    pos = xy @ rot.T + trans
    hdg = wrap_angle(heading + theta)
    vel = speed[..., None] * np.stack([np.cos(hdg), np.sin(hdg)], -1)
    if cfg.position_noise_m > 0:
        noise = rng_noise.normal(0.0, cfg.position_noise_m, pos.shape)
        noise[-1] = 0.0
        pos = pos + noise
    static = otype == ObjectType.STATIC
    still = static.copy()
    still[n_sim:n_sim + scenery.num_objects] = True  # scenery never moves
    walking = np.zeros(a, bool)
    walking[n_sim + scenery.num_objects:-1] = True  # sidewalk walkers: never focal (no driver reacts to them)
    ego = a - 1
    cur = NUM_OBSERVED_STEPS - 1
    moving = valid.all(axis=1) & ~still & ~walking
    moving[ego] = False
    dist_future = np.linalg.norm(pos[:, cur:] - pos[ego, cur:][None], axis=-1).min(axis=1)
    score = np.where(moving, dist_future - 50.0 * (otype == ObjectType.VEHICLE), np.inf)
    focal = int(np.argmin(score))
    if cfg.partial_track_prob > 0:
        exempt = np.zeros(a, bool)
        exempt[[focal, ego]] = True
        valid = _partial_windows(valid, exempt, cfg, np.random.default_rng([*key, 9]))
        rows = np.flatnonzero((valid.sum(axis=1) >= MIN_VALID_STEPS) | exempt)
        focal, ego = int(np.searchsorted(rows, focal)), len(rows) - 1
        n_sim = int((rows < n_sim).sum())
        pos, hdg, vel, valid, otype, sizes, still, walking = (
            x[rows] for x in (pos, hdg, vel, valid, otype, sizes, still, walking))
        perm = np.concatenate([perm[rows[:n_sim]], perm[-1:]])
        a = len(rows)
    pos = np.where(valid[..., None], pos, 0.0)
    hdg = np.where(valid, hdg, 0.0)
    vel = np.where(valid[..., None], vel, 0.0)
    full = valid.all(axis=1)
    moving = full & ~still
    moving[ego] = False
    near = np.linalg.norm(pos[:, cur] - pos[ego, cur], axis=-1) < cfg.scored_radius_m
    cat = np.full(a, int(TrackCategory.TRACK_FRAGMENT), np.int64)
    cat[full] = int(TrackCategory.UNSCORED_TRACK)
    cat[moving & near] = int(TrackCategory.SCORED_TRACK)
    cat[focal] = int(TrackCategory.FOCAL_TRACK)
    cat[ego] = int(TrackCategory.UNSCORED_TRACK)
    # ids name the simulated agent (stable across intent re-draws); equal widths sort like numbers
    ids = np.array([f"{10000 + int(k)}" for k in perm[:-1]] + [f"{20000 + j}" for j in range(a - n_sim - 1)]
                   + [EGO_TRACK_ID])
    tracks = Tracks(track_ids=ids, object_types=otype, categories=cat, positions=pos, headings=hdg,
                    velocities=vel, valid=valid)
    scenario = Scenario(
        scenario_id=f"synthetic-{kind.value}-{seed:06d}",
        city=CITY,
        kind=kind,
        timestamps_ns=np.arange(NUM_TOTAL_STEPS, dtype=np.int64) * TIMESTEP_NS,
        tracks=tracks,
        map=_transform_map(setup.layout.map, rot, trans),
        ego_index=ego,
        focal_index=focal,
        num_observed_steps=NUM_OBSERVED_STEPS,
    ).validate()
    scenario = apply_tracker_noise(scenario, cfg, np.random.default_rng([*key, 10]))
    n_scenery = a - n_sim - 1
    sim_index = np.concatenate([perm[:-1], np.where(walking[n_sim:-1], -2, -1), perm[-1:]]).astype(np.int64)

    def per_track(x: np.ndarray, fill) -> np.ndarray:  # simulation rows, ``fill`` for the scenery rows
        return np.concatenate([x[perm[:-1]], np.full((n_scenery, *x.shape[1:]), fill, x.dtype), x[perm[-1:]]])

    return SyntheticScene(
        scenario=scenario,
        layout=setup.layout,
        rotation=rot,
        translation=trans,
        world=setup.world,
        params=ro.params,
        state_at_current=ro.state_at_current,
        sim_index=sim_index,
        route=per_track(ro.route.T, -1),
        maneuvering=per_track(ro.maneuvering.T, False),
        style=per_track(ro.params.style, 1),
        footprint_m=sizes,
        attempt=attempt,
    )


def generate_scene(kind: str | ScenarioKind, seed: int, cfg: SyntheticConfig | None = None,
                   intent_seed: int | None = None) -> SyntheticScene:
    """Generate one scene with its simulation record (see the module docstring).

    Args:
        kind: ``"intersection"``, ``"street"`` or ``"highway"``.
        seed: non-negative scene seed.
        cfg: settings (defaults: :class:`SyntheticConfig`).
        intent_seed: ``None`` keeps the latent intents over the whole scene; an int re-draws the
            open intents at the current step (the first 50 steps do not depend on it).
    Raises:
        ValueError: unknown kind or negative seed.
        ScenarioError: no valid scene within ``cfg.max_attempts`` redraws.
    """
    kind = ScenarioKind.parse(kind)
    cfg = cfg or SyntheticConfig()
    if int(seed) < 0:
        raise ValueError(f"seed must be >= 0, got {seed}")
    seed = int(seed)
    code = KIND_CODE[kind]
    last = ""
    for attempt in range(cfg.max_attempts):
        rng = np.random.default_rng([code, seed, attempt])
        setup = sample_setup(kind, rng, cfg)
        ro = rollout(setup)
        last = check_rollout(setup, ro, cfg) or ""
        if not last:
            break
        logger.debug("synthetic %s seed %d attempt %d rejected: %s", kind.value, seed, attempt, last)
    else:
        raise ScenarioError(f"synthetic-{kind.value}-{seed:06d}: no valid scene in {cfg.max_attempts} attempts ({last})")
    if intent_seed is not None:
        ro = _resample(kind, seed, attempt, int(intent_seed), setup, ro, cfg)
    return _to_scene(kind, seed, setup, ro, cfg, attempt, np.random.default_rng([code, seed, attempt, 7]))


def _resample(kind, seed, attempt, intent_seed, setup, base: Rollout, cfg) -> Rollout:
    code = KIND_CODE[kind]
    for k in range(cfg.max_attempts):
        rng = np.random.default_rng([code, seed, attempt, 1 + intent_seed, k])
        future = redraw_intents(setup, base.state_at_current, setup.params, rng, cfg)
        ro = rollout(setup, future=future, base=base)
        problem = check_rollout(setup, ro, cfg)
        if problem is None:
            return ro
        logger.debug("synthetic %s seed %d intent %d try %d rejected: %s", kind.value, seed, intent_seed, k, problem)
    logger.warning("synthetic-%s-%06d: no valid future for intent_seed=%d; keeping the original intents",
                   kind.value, seed, intent_seed)
    return base


def generate_scenario(kind: str | ScenarioKind, seed: int, cfg: SyntheticConfig | None = None,
                      intent_seed: int | None = None) -> Scenario:
    """Generate one synthetic :class:`~mind.data.scenario.Scenario` (see :func:`generate_scene`)."""
    return generate_scene(kind, seed, cfg, intent_seed).scenario


def resample_future(kind: str | ScenarioKind, seed: int, intent_seed: int,
                    cfg: SyntheticConfig | None = None) -> Scenario:
    """The scene ``(kind, seed)`` with the same first 5 s and intents re-drawn from ``intent_seed``."""
    return generate_scenario(kind, seed, cfg, intent_seed=intent_seed)
