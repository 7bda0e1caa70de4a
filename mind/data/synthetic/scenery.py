"""Scenery beside the lanes: parked vehicles, static objects and standing pedestrians.

AV2 scenes are full of objects that never move: about half of their vehicles are parked at the
curb, and static objects and waiting pedestrians stand beside the road. :func:`place_scenery`
adds them to a simulated scene after the rollout, outside every lane, so the drivers never
react to them: curb slots of :data:`SLOT_M` along the outer edge of every lane without a right
neighbour (outside intersections) hold, at random, a parked vehicle or a static object (with
``(parked_vehicles_per_100m + static_objects_per_100m) * SLOT_M / 100`` per slot); a sidewalk
row :data:`SIDEWALK_M` further out holds standing pedestrians (:data:`PED_SLOT_M` apart). A
candidate is kept when it lies within ``scenery_radius_m`` of the ego's path, clear of every
lane (its box does not reach any lane's half width) and its box never overlaps an agent's
box at any step, nor an earlier kept object's; it is observed at the steps where the ego is
within ``view_range_m``. Everything is in the layout's local frame.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Final

import numpy as np
from scipy.spatial import cKDTree

from mind.data.scenario import LaneGraph
from mind.data.synthetic.checks import oriented_box_overlaps
from mind.data.synthetic.config import SyntheticConfig
from mind.types import BOX_SIZE_M, ObjectType

logger = logging.getLogger(__name__)

#: Curb slot length per parked box (m): a 4.6 m car and its gaps.
SLOT_M: Final[float] = 6.5
#: Radius (m) of a walker's quarter turn off the sidewalk, away from the road.
WALKER_TURN_RADIUS_M: Final[float] = 1.0
#: Slot length per standing pedestrian on the sidewalk (m).
PED_SLOT_M: Final[float] = 3.0
#: Lateral distance of the sidewalk row beyond the curb row's outer side (m).
SIDEWALK_M: Final[float] = 1.5
#: Clearance kept between a scenery box and any lane's half width (m).
LANE_CLEARANCE_M: Final[float] = 0.1
_POINTS_PER_LANE: Final[int] = 64
#: A sidewalk walker is kept when it is on its sidewalk and seen at least this many steps.
MIN_WALKER_STEPS: Final[int] = 10


@dataclass(frozen=True)
class Scenery:
    """Objects that never move: ``P`` rows in the layout's local frame.

    Attributes:
        xy: float64 ``[P, 2]`` box centres (m).
        heading: float64 ``[P]`` (rad).
        object_types: int64 ``[P]`` :class:`~mind.types.ObjectType` (VEHICLE parked, STATIC, PEDESTRIAN).
        size_m: float64 ``[P, 2]`` (length, width).
        valid: bool ``[P, T]`` observed steps (the ego within ``view_range_m``).
    """

    xy: np.ndarray
    heading: np.ndarray
    object_types: np.ndarray
    size_m: np.ndarray
    valid: np.ndarray

    @staticmethod
    def empty(num_steps: int) -> Scenery:
        return Scenery(np.zeros((0, 2)), np.zeros(0), np.zeros(0, np.int64), np.zeros((0, 2)),
                       np.zeros((0, num_steps), bool))

    @property
    def num_objects(self) -> int:
        return int(len(self.heading))


def scenery_enabled(cfg: SyntheticConfig) -> bool:
    """Whether ``cfg`` asks for any scenery object."""
    return cfg.parked_vehicles_per_100m + cfg.static_objects_per_100m + cfg.standing_pedestrians_per_100m > 0


def _edge_slots(lanes: LaneGraph, spacing_m: float, offset_m: np.ndarray | float,
                rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Slot centres ``[S, 2]`` and headings ``[S]`` every ``spacing_m`` along the right edge of the
    outer non-intersection lanes, pushed ``offset_m`` outwards (to the right of the lane)."""
    outer = np.flatnonzero(~np.asarray(lanes.is_intersection, bool) & (np.asarray(lanes.right_neighbors) < 0))
    if len(outer) == 0:
        return np.zeros((0, 2)), np.zeros(0)
    edge = lanes.right_boundaries.resample(_POINTS_PER_LANE)[outer]  # [L, K, 2]
    seg = np.diff(edge, axis=1)
    cum = np.concatenate([np.zeros((len(outer), 1)), np.cumsum(np.linalg.norm(seg, axis=-1), axis=1)], axis=1)
    n_slots = int(np.ceil(cum[:, -1].max() / spacing_m)) + 1
    s = rng.uniform(0.0, spacing_m, (len(outer), 1)) + spacing_m * np.arange(n_slots)[None]  # [L, J]
    ok = s < cum[:, -1:] - 0.5 * spacing_m
    k = np.clip((cum[:, None, :] <= s[..., None]).sum(-1) - 1, 0, _POINTS_PER_LANE - 2)  # [L, J] segment index
    rows = np.arange(len(outer))[:, None]
    u = (s - cum[rows, k]) / np.maximum(cum[rows, k + 1] - cum[rows, k], 1e-9)
    p = edge[rows, k] + u[..., None] * seg[rows, k]
    tangent = seg[rows, k] / np.maximum(np.linalg.norm(seg[rows, k], axis=-1, keepdims=True), 1e-9)
    normal = np.stack([tangent[..., 1], -tangent[..., 0]], -1)  # to the right of the driving direction
    centre = p + np.asarray(offset_m) * normal
    return centre[ok], np.arctan2(tangent[..., 1], tangent[..., 0])[ok]


def _clear_of_lanes(lanes: LaneGraph, xy: np.ndarray, half_width_m: np.ndarray) -> np.ndarray:
    """bool ``[S]``: a box of half width ``half_width_m`` at ``xy`` stays outside every lane.

    A point is clear when ``|xy - c| - h > half_width_m + LANE_CLEARANCE_M`` for every lane sample
    ``c`` of half width ``h``. Only samples within ``half_width_m + LANE_CLEARANCE_M + max(h)`` can
    break that, so a KD-tree query finds the pairs within the largest such reach (a superset: a
    farther sample passes the test on its own) and the test runs on those alone (the same answer
    as the full ``[S, L, K]`` distance table, without building it).
    """
    if len(xy) == 0:
        return np.zeros(0, bool)
    centre = lanes.centerlines.resample(_POINTS_PER_LANE).reshape(-1, 2)  # [L*K, 2]
    lane_half = 0.5 * np.linalg.norm(lanes.left_boundaries.resample(_POINTS_PER_LANE)
                                     - lanes.right_boundaries.resample(_POINTS_PER_LANE), axis=-1).reshape(-1)
    half_width_m = np.broadcast_to(np.asarray(half_width_m, float), (len(xy),))
    reach = half_width_m + LANE_CLEARANCE_M + lane_half.max() + 1e-6  # [S] (the slack keeps ties inside)
    pairs = cKDTree(xy).sparse_distance_matrix(cKDTree(centre), float(reach.max()), output_type="ndarray")
    rows, cols = pairs["i"].astype(np.int64), pairs["j"].astype(np.int64)
    margin = np.full(len(xy), np.inf)
    np.minimum.at(margin, rows, np.linalg.norm(xy[rows] - centre[cols], axis=-1) - lane_half[cols])
    return margin - half_width_m - LANE_CLEARANCE_M > 0


def place_scenery(lanes: LaneGraph, xy: np.ndarray, heading: np.ndarray, valid: np.ndarray, sizes: np.ndarray,
                  ego: int, cfg: SyntheticConfig, rng: np.random.Generator) -> Scenery:
    """Parked vehicles, static objects and standing pedestrians beside the lanes (module docstring).

    Args:
        lanes: the layout's lane graph (local frame).
        xy: float ``[A, T, 2]`` agent box centres (m); heading ``[A, T]`` (rad); valid bool ``[A, T]``.
        sizes: float ``[A, 2]`` agent (length, width) (m).
        ego: row of the ego in the arrays.
        cfg: densities and distances (:class:`SyntheticConfig`).
        rng: the scenery's own random stream.
    Returns:
        :class:`Scenery` with ``P >= 0`` objects, none overlapping an agent or each other.
    """
    num_steps = valid.shape[1]
    if not scenery_enabled(cfg):
        return Scenery.empty(num_steps)
    car_l, car_w = BOX_SIZE_M[ObjectType.VEHICLE]
    ped_l, ped_w = BOX_SIZE_M[ObjectType.PEDESTRIAN]
    curb_xy, curb_h = _edge_slots(lanes, SLOT_M, cfg.curb_gap_m + 0.5 * car_w, rng)
    side_xy, side_h = _edge_slots(lanes, PED_SLOT_M, cfg.curb_gap_m + car_w + SIDEWALK_M + 0.5 * ped_w, rng)
    fill = (cfg.parked_vehicles_per_100m + cfg.static_objects_per_100m) * SLOT_M / 100.0
    static_share = cfg.static_objects_per_100m / max(cfg.parked_vehicles_per_100m + cfg.static_objects_per_100m, 1e-9)
    curb_on = rng.random(len(curb_xy)) < fill
    curb_type = np.where(rng.random(len(curb_xy)) < static_share, int(ObjectType.STATIC), int(ObjectType.VEHICLE))
    side_on = rng.random(len(side_xy)) < cfg.standing_pedestrians_per_100m * PED_SLOT_M / 100.0
    cand_xy = np.concatenate([curb_xy[curb_on], side_xy[side_on]])
    cand_h = np.concatenate([curb_h[curb_on], side_h[side_on]])
    # a parked car may face either way; a pedestrian any way
    n_curb = int(curb_on.sum())
    cand_h = cand_h + np.concatenate([np.pi * (rng.random(n_curb) < 0.2), rng.uniform(-np.pi, np.pi, int(side_on.sum()))])
    cand_type = np.concatenate([curb_type[curb_on], np.full(int(side_on.sum()), int(ObjectType.PEDESTRIAN))]).astype(np.int64)
    size = np.where((cand_type == ObjectType.PEDESTRIAN)[:, None], [ped_l, ped_w], [car_l, car_w]).astype(np.float64)
    ego_xy = xy[ego][valid[ego]]  # [T', 2]
    near = np.linalg.norm(cand_xy[:, None] - ego_xy[None], axis=-1).min(axis=1, initial=np.inf) <= cfg.scenery_radius_m
    half = np.where(cand_type == ObjectType.PEDESTRIAN, 0.5 * np.hypot(size[:, 0], size[:, 1]), 0.5 * size[:, 1])
    keep = near & _clear_of_lanes(lanes, cand_xy, half)
    cand_xy, cand_h, cand_type, size = cand_xy[keep], cand_h[keep], cand_type[keep], size[keep]
    p = len(cand_h)
    if p == 0:
        return Scenery.empty(num_steps)
    a = xy.shape[0]
    # overlaps with the agents at any step, then among the scenery (the later one of a pair goes)
    pos = np.concatenate([xy, np.repeat(cand_xy[:, None], num_steps, axis=1)])
    hdg = np.concatenate([heading, np.repeat(cand_h[:, None], num_steps, axis=1)])
    ok = np.concatenate([valid, np.ones((p, num_steps), bool)])
    hits = oriented_box_overlaps(pos, hdg, ok, np.concatenate([sizes, size]), first_new=a)
    kept = np.ones(p, bool)
    agent_hit = hits[(hits[:, 0] < a) & (hits[:, 1] >= a)]
    kept[agent_hit[:, 1] - a] = False
    pairs = np.unique(hits[hits[:, 0] >= a][:, :2] - a, axis=0)
    for i, j in pairs:  # few pairs (slots at lane corners), in order
        if kept[i] and kept[j]:
            kept[j] = False
    cand_xy, cand_h, cand_type, size = cand_xy[kept], cand_h[kept], cand_type[kept], size[kept]
    seen = np.linalg.norm(cand_xy[:, None] - xy[ego][None], axis=-1) <= cfg.view_range_m  # [P, T]
    seen &= valid[ego][None]
    logger.debug("scenery: %d of %d candidates kept", len(cand_h), p)
    return Scenery(cand_xy, cand_h, cand_type, size, seen)


#: Spacing of the candidate start points of sidewalk walkers along the sidewalk row (m).
WALKER_SLOT_M: Final[float] = 5.0


@dataclass(frozen=True)
class Walkers:
    """Pedestrians walking along the sidewalk row: ``W`` rows in the layout's local frame.

    Attributes:
        xy: float64 ``[W, T, 2]`` box centres (m) (zeros where not valid).
        heading: float64 ``[W, T]`` direction of motion (rad).
        speed: float64 ``[W, T]`` (m/s).
        size_m: float64 ``[W, 2]`` (length, width).
        valid: bool ``[W, T]`` steps on the sidewalk and observed (the ego within ``view_range_m``).
    """

    xy: np.ndarray
    heading: np.ndarray
    speed: np.ndarray
    size_m: np.ndarray
    valid: np.ndarray

    @staticmethod
    def empty(num_steps: int) -> Walkers:
        return Walkers(np.zeros((0, num_steps, 2)), np.zeros((0, num_steps)), np.zeros((0, num_steps)),
                       np.zeros((0, 2)), np.zeros((0, num_steps), bool))

    @property
    def num_objects(self) -> int:
        return int(len(self.size_m))


def _nearest_distance(paths: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Distance ``[W]`` from each path of ``paths [W, T, 2]`` to its nearest point of ``points [P, 2]``
    (``inf`` without points): the minimum of ``np.linalg.norm`` over the ``[W, T, P]`` table, to the
    bit (the square root is monotone, so it is taken of the smallest squared distance only)."""
    dx = paths[:, :, None, 0] - points[None, None, :, 0]
    dy = paths[:, :, None, 1] - points[None, None, :, 1]
    return np.sqrt((dx * dx + dy * dy).min(axis=(1, 2), initial=np.inf))


def _sidewalk_paths(lanes: LaneGraph, offset_m: float, s0: np.ndarray, lane_row: np.ndarray, ds: np.ndarray,
                    lateral: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points ``[W, T, 2]`` at arc lengths ``s0[:, None] + ds`` along the right edge of lanes ``lane_row``
    (indices into the outer lanes), ``offset_m + lateral`` to the right of it, and whether each lies on
    the edge's length ``[W, T]``."""
    outer = np.flatnonzero(~np.asarray(lanes.is_intersection, bool) & (np.asarray(lanes.right_neighbors) < 0))
    edge = lanes.right_boundaries.resample(_POINTS_PER_LANE)[outer][lane_row]  # [W, K, 2]
    seg = np.diff(edge, axis=1)
    cum = np.concatenate([np.zeros((len(edge), 1)), np.cumsum(np.linalg.norm(seg, axis=-1), axis=1)], axis=1)
    s = s0[:, None] + ds  # [W, T]
    on = (s >= 0.0) & (s <= cum[:, -1:])
    k = np.clip((cum[:, None, :] <= s[..., None]).sum(-1) - 1, 0, _POINTS_PER_LANE - 2)  # [W, T]
    rows = np.arange(len(edge))[:, None]
    u = (s - cum[rows, k]) / np.maximum(cum[rows, k + 1] - cum[rows, k], 1e-9)
    p = edge[rows, k] + u[..., None] * seg[rows, k]
    tangent = seg[rows, k] / np.maximum(np.linalg.norm(seg[rows, k], axis=-1, keepdims=True), 1e-9)
    normal = np.stack([tangent[..., 1], -tangent[..., 0]], -1)
    return p + (offset_m + lateral)[..., None] * normal, on


def place_walkers(lanes: LaneGraph, xy: np.ndarray, heading: np.ndarray, valid: np.ndarray, sizes: np.ndarray,
                  ego: int, cfg: SyntheticConfig, rng: np.random.Generator, dt_s: float) -> Walkers:
    """Pedestrians walking along the sidewalk row of :func:`place_scenery` (beside the outer lanes).

    Candidates start every :data:`WALKER_SLOT_M` of sidewalk with the chance
    ``sidewalk_walkers_per_100m * WALKER_SLOT_M / 100``; each walks with or against the lane at a
    speed drawn from ``N(sidewalk_walker_speed_mps, sidewalk_walker_speed_std_mps)`` (at least
    ``sidewalk_walker_min_speed_mps``), swaying sideways by ``sidewalk_walker_sway_m`` (amplitude, m) with period
    ``sidewalk_walker_sway_period_s``; with ``sidewalk_walker_turn_prob`` it turns off the sidewalk,
    away from the road, at a random time (a quarter circle of :data:`WALKER_TURN_RADIUS_M`, then
    straight on: into a doorway, a plaza, a driveway). A walker is valid while on its sidewalk edge; it is kept when
    it lies within ``scenery_radius_m`` of the ego's path, its box stays clear of every lane at
    every step, it is valid at least :data:`MIN_WALKER_STEPS` steps, and it never overlaps any row
    of ``xy`` (agents and scenery) nor an earlier kept walker.

    Args:
        xy: float ``[A, T, 2]`` box centres (m) of every object already in the scene; heading
            ``[A, T]``; valid bool ``[A, T]``; sizes ``[A, 2]`` (length, width) (m).
        ego: row of the ego.
        dt_s: step length (s).
    """
    num_steps = valid.shape[1]
    if cfg.sidewalk_walkers_per_100m <= 0:
        return Walkers.empty(num_steps)
    ped_l, ped_w = BOX_SIZE_M[ObjectType.PEDESTRIAN]
    car_w = BOX_SIZE_M[ObjectType.VEHICLE][1]
    offset = cfg.curb_gap_m + car_w + SIDEWALK_M + 0.5 * ped_w
    outer = np.flatnonzero(~np.asarray(lanes.is_intersection, bool) & (np.asarray(lanes.right_neighbors) < 0))
    if len(outer) == 0:
        return Walkers.empty(num_steps)
    edge = lanes.right_boundaries.resample(_POINTS_PER_LANE)[outer]
    length = np.linalg.norm(np.diff(edge, axis=1), axis=-1).sum(axis=1)  # [L]
    n_slots = int(np.ceil(length.max() / WALKER_SLOT_M)) + 1
    s0 = rng.uniform(0.0, WALKER_SLOT_M, (len(outer), 1)) + WALKER_SLOT_M * np.arange(n_slots)[None]  # [L, J]
    on = (s0 < length[:, None]) & (rng.random(s0.shape) < cfg.sidewalk_walkers_per_100m * WALKER_SLOT_M / 100.0)
    lane_row, _ = np.nonzero(on)
    s0 = s0[on]
    w = len(s0)
    if w == 0:
        return Walkers.empty(num_steps)
    speed = np.maximum(rng.normal(cfg.sidewalk_walker_speed_mps, cfg.sidewalk_walker_speed_std_mps, w),
                       cfg.sidewalk_walker_min_speed_mps)
    direction = np.where(rng.random(w) < 0.5, -1.0, 1.0)
    phase = rng.uniform(0.0, 2.0 * np.pi, w)
    t = np.arange(num_steps) * dt_s
    # the current step (49) sits anywhere along the walk: shift so the walker passes s0 at a random time
    t0 = rng.uniform(0.0, t[-1], w)
    ds = direction[:, None] * speed[:, None] * (t[None] - t0[:, None])  # [W, T]
    lateral = cfg.sidewalk_walker_sway_m * np.sin(2.0 * np.pi * t[None] / cfg.sidewalk_walker_sway_period_s + phase[:, None])
    if cfg.sidewalk_walker_turn_prob > 0:  # drawn last: the streams above are unchanged without it
        turns = rng.random(w) < cfg.sidewalk_walker_turn_prob
        t_turn = rng.uniform(0.0, t[-1], w)
        walked = speed[:, None] * np.clip(t[None] - t_turn[:, None], 0.0, None)  # [W, T] m since the turn
        theta = np.minimum(walked / WALKER_TURN_RADIUS_M, 0.5 * np.pi)  # a quarter circle away from the road
        along = direction[:, None] * (speed * (t_turn - t0))[:, None] + direction[:, None] * WALKER_TURN_RADIUS_M * np.sin(theta)
        away = WALKER_TURN_RADIUS_M * (1.0 - np.cos(theta)) + np.maximum(walked - 0.5 * np.pi * WALKER_TURN_RADIUS_M, 0.0)
        after = turns[:, None] & (t[None] > t_turn[:, None])
        ds = np.where(after, along, ds)
        lateral = lateral + np.where(after, away, 0.0)
    pos, on_edge = _sidewalk_paths(lanes, offset, s0, lane_row, ds, lateral)
    # the direction of motion from the path itself (central differences; ends one-sided)
    d = np.gradient(pos, dt_s, axis=1)  # [W, T, 2]
    hdg = np.arctan2(d[..., 1], d[..., 0])
    spd = np.linalg.norm(d, axis=-1)
    ego_xy = xy[ego][valid[ego]]
    near = _nearest_distance(pos, ego_xy) <= cfg.scenery_radius_m  # [W]
    seen = on_edge & valid[ego][None] & (np.linalg.norm(pos - xy[ego][None], axis=-1) <= cfg.view_range_m)
    keep = near & (seen.sum(axis=1) >= MIN_WALKER_STEPS)
    clear = np.ones((w, num_steps), bool)
    test = keep[:, None] & on_edge
    clear[test] = _clear_of_lanes(lanes, pos[test], np.full(int(test.sum()), 0.5 * np.hypot(ped_l, ped_w)))
    keep &= clear.all(axis=1)
    pos, hdg, spd, seen = pos[keep], hdg[keep], spd[keep], seen[keep]
    w = len(pos)
    if w == 0:
        return Walkers.empty(num_steps)
    size = np.tile([ped_l, ped_w], (w, 1)).astype(np.float64)
    a = xy.shape[0]
    hits = oriented_box_overlaps(np.concatenate([xy, pos]), np.concatenate([heading, hdg]),
                                 np.concatenate([valid, on_edge[keep]]), np.concatenate([sizes, size]), first_new=a)
    kept = np.ones(w, bool)
    kept[hits[(hits[:, 0] < a) & (hits[:, 1] >= a)][:, 1] - a] = False
    for i, j in np.unique(hits[hits[:, 0] >= a][:, :2] - a, axis=0):
        if kept[i] and kept[j]:
            kept[j] = False
    pos, hdg, spd, seen, size = pos[kept], hdg[kept], spd[kept], seen[kept], size[kept]
    logger.debug("walkers: %d of %d candidates kept", len(pos), w)
    return Walkers(np.where(seen[..., None], pos, 0.0), np.where(seen, hdg, 0.0), np.where(seen, spd, 0.0), size, seen)
