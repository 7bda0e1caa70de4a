"""Scenes of synthetic traffic on a real map as :class:`~mind.data.scenario.Scenario` objects.

:func:`generate_real_map_scene` runs :func:`mind.data.synthetic.real_map.simulate_real_map` on the
map at ``source`` and writes the result in the AV2 conventions the procedural generator uses
(:mod:`mind.data.synthetic.generator`): the real map's own frame (positions in metres as in the
map file), headings wrapped to ``[-pi, pi)``, velocities = simulated speed along the heading,
agents seen at fewer than ``MIN_VALID_STEPS`` steps dropped, the ego ``"AV"`` last, track
categories as AV2 assigns them (focal: the fully observed moving agent that comes closest to the
ego in the future, vehicles first; scored: other fully observed moving agents within
``scored_radius_m`` of the ego now; fragments: partially observed tracks). The scenario id is
``av2map-<map id>-<seed:06d>``, the city ``"synthetic"``, the kind derived from the map around
the ego path (:func:`mind.data.scenario_kind.scenario_kind`).

Observation noise: ``observe`` (a callable ``(Scenario, numpy.random.Generator) -> Scenario``,
e.g. a tracker-noise model applied to the observed history) is applied last when given, with the
generator ``default_rng([REAL_MAP_CODE, crc32(map id), seed, attempt, 7])``;
:func:`tracker_observation` gives the procedural generator's tracker model
(:mod:`mind.data.synthetic.tracker`, settings ``SyntheticConfig.tracker_*``) as one.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mind.data.scenario import Scenario, Tracks
from mind.data.scenario_kind import scenario_kind
from mind.data.synthetic.checks import MIN_VALID_STEPS
from mind.data.synthetic.real_map import (
    REAL_MAP_CODE,
    RealMapConfig,
    RealMapDraw,
    map_seed,
    simulate_real_map,
)
from mind.data.synthetic.real_map_layout import RealMapLayout, RealMapRoutes, real_map_layout
from mind.data.synthetic.rollout import local_tracks
from mind.types import (
    EGO_TRACK_ID,
    NUM_OBSERVED_STEPS,
    NUM_TOTAL_STEPS,
    ObjectType,
    ScenarioKind,
    TrackCategory,
    wrap_angle,
)

CITY = "synthetic"
TIMESTEP_NS = 100_000_000
Observe = Callable[[Scenario, np.random.Generator], Scenario]


@dataclass(frozen=True)
class RealMapScene:
    """A scenario on a real map with the simulation that produced it.

    Attributes:
        scenario: the scenario (map frame = the real map's frame).
        draw: the accepted simulation (setup, rollout, attempt, repairs).
        sim_index: int64 ``[A]`` simulation index of each track (ego last).
        route: int64 ``[A, T]`` route followed at each step (into ``draw.layout.layout.routes``).
        style: int64 ``[A]`` latent style (0 timid, 1 normal, 2 aggressive).
        footprint_m: float64 ``[A, 2]`` (length, width).
    """

    scenario: Scenario
    draw: RealMapDraw
    sim_index: np.ndarray
    route: np.ndarray
    style: np.ndarray
    footprint_m: np.ndarray


def tracker_observation(settings: Any) -> Observe | None:
    """The tracker-noise model of the procedural generator with ``settings`` (a
    :class:`~mind.data.synthetic.SyntheticConfig`) as an ``observe`` callable, or ``None`` when its
    noise is off (or this version of the generator has no tracker model)."""
    try:
        from mind.data.synthetic import tracker
    except ImportError:
        return None
    if settings is None or not tracker.tracker_noise_enabled(settings):
        return None
    return lambda scenario, rng: tracker.apply_tracker_noise(scenario, settings, rng)


def scene_id(map_id: str, seed: int) -> str:
    return f"av2map-{map_id}-{int(seed):06d}"


def to_scenario(draw: RealMapDraw, seed: int, cfg: RealMapConfig) -> RealMapScene:
    """The AV2-schema scenario of an accepted draw (see the module docstring)."""
    setup, ro = draw.setup, draw.rollout
    xy, heading, valid = local_tracks(setup, ro)
    seen = np.flatnonzero(valid[1:].sum(axis=1) >= MIN_VALID_STEPS) + 1
    perm = np.concatenate([seen, [0]])
    a = len(perm)
    pos, hdg, valid = xy[perm], wrap_angle(heading[perm]), valid[perm]
    speed = ro.v.T[perm]
    vel = speed[..., None] * np.stack([np.cos(hdg), np.sin(hdg)], -1)
    pos = np.where(valid[..., None], pos, 0.0)
    hdg = np.where(valid, hdg, 0.0)
    vel = np.where(valid[..., None], vel, 0.0)
    otype = setup.object_types[perm].astype(np.int64)
    ego, cur = a - 1, NUM_OBSERVED_STEPS - 1
    full = valid.all(axis=1)
    moving = full & (otype != ObjectType.STATIC)
    moving[ego] = False
    dist_future = np.linalg.norm(pos[:, cur:] - pos[ego, cur:][None], axis=-1).min(axis=1)
    score = np.where(moving, dist_future - 50.0 * (otype == ObjectType.VEHICLE), np.inf)
    focal = int(np.argmin(score))
    near = np.linalg.norm(pos[:, cur] - pos[ego, cur], axis=-1) < cfg.scored_radius_m
    cat = np.full(a, int(TrackCategory.TRACK_FRAGMENT), np.int64)
    cat[full] = int(TrackCategory.UNSCORED_TRACK)
    cat[moving & near] = int(TrackCategory.SCORED_TRACK)
    cat[focal] = int(TrackCategory.FOCAL_TRACK)
    cat[ego] = int(TrackCategory.UNSCORED_TRACK)
    ids = np.array([f"{10000 + int(k)}" for k in perm[:-1]] + [EGO_TRACK_ID])
    tracks = Tracks(track_ids=ids, object_types=otype, categories=cat, positions=pos, headings=hdg,
                    velocities=vel, valid=valid)
    scenario = Scenario(
        scenario_id=scene_id(draw.layout.map_id, seed),
        city=CITY,
        kind=ScenarioKind.INTERSECTION,
        timestamps_ns=np.arange(NUM_TOTAL_STEPS, dtype=np.int64) * TIMESTEP_NS,
        tracks=tracks,
        map=draw.layout.map,
        ego_index=ego,
        focal_index=focal,
        num_observed_steps=NUM_OBSERVED_STEPS,
    ).validate()
    scenario = scenario.replace(kind=scenario_kind(scenario))
    sizes = np.stack([setup.params.length_m, setup.params.width_m], -1)
    return RealMapScene(scenario=scenario, draw=draw, sim_index=perm, route=ro.route.T[perm],
                        style=ro.params.style[perm], footprint_m=sizes[perm])


def generate_real_map_scene(source: Path | str | RealMapLayout, seed: int, cfg: RealMapConfig | None = None,
                            routes: RealMapRoutes | None = None, observe: Observe | None = None) -> RealMapScene:
    """One scene of synthetic traffic on the AV2 map at ``source``.

    Args:
        source: a ``log_map_archive_*.json``, an AV2 scenario folder (only its map is read), or a
            layout from :func:`real_map_layout`.
        seed: non-negative scene seed.
        cfg: scene settings (defaults: :class:`RealMapConfig`).
        routes: route-table settings (defaults: :class:`RealMapRoutes`); ignored for a layout.
        observe: optional observation model applied to the scenario (see the module docstring).
    Raises:
        FileNotFoundError: no map at ``source``.
        ScenarioError: the map cannot be read, or no valid scene within ``cfg.max_attempts`` draws.
        ValueError: negative seed, or a map without lane routes.
    """
    cfg = cfg or RealMapConfig()
    rl = source if isinstance(source, RealMapLayout) else real_map_layout(str(source), routes or RealMapRoutes())
    draw = simulate_real_map(rl, seed, cfg)
    scene = to_scenario(draw, seed, cfg)
    if observe is not None:
        rng = np.random.default_rng([REAL_MAP_CODE, map_seed(rl.map_id), int(seed), draw.attempt, 7])
        scene = RealMapScene(scenario=observe(scene.scenario, rng).validate(), draw=scene.draw,
                             sim_index=scene.sim_index, route=scene.route, style=scene.style,
                             footprint_m=scene.footprint_m)
    return scene


def generate_real_map_scenario(source: Path | str | RealMapLayout, seed: int, cfg: RealMapConfig | None = None,
                               routes: RealMapRoutes | None = None, observe: Observe | None = None) -> Scenario:
    """One :class:`Scenario` on a real map (see :func:`generate_real_map_scene`)."""
    return generate_real_map_scene(source, seed, cfg, routes, observe).scenario
