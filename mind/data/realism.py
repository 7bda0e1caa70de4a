"""Realism statistics: the quantities by which a scenario source is compared with real traffic.

Every function maps scenarios to samples of one named quantity (1-D float64 arrays); the realism
benchmark (``python -m benchmarks.realism``) draws them from generated scenes and from real
Argoverse 2 scenes and measures, per quantity, how far apart the two distributions are
(:func:`normalised_w1`). Quantities, per object group where motion differs by type
(:data:`GROUPS`):

* **kinematics** of moving objects at 10 Hz: speed (m/s), longitudinal and lateral acceleration
  (m/s², from the tracks' velocities), longitudinal jerk (m/s³), yaw rate (rad/s) and path
  curvature (1/m) while moving;
* **stops**: per track the share of valid steps stopped, and stop durations (s);
* **tracks**: path length (m) of moving objects, the observed share of the scenario's steps per
  track, agents per group within :data:`NEIGHBOURHOOD_M` of the ego at the current step, the
  share of vehicles that never move (parked) and of static-type tracks;
* **map** within :data:`NEIGHBOURHOOD_M` of the ego: lane width (m), lane-segment length (m),
  lane segments, intersection connectors and crosswalks per scene;
* **tracker signature**: the position second difference of slow objects (m; smooth motion gives
  millimetres, tracker jitter centimetres), the heading change per step of slow objects (rad;
  a flipped heading shows as ~pi) and the gap between reported velocity and the central finite
  difference of positions (m/s).

The network's own inputs are compared channel by channel with :func:`input_channels`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Final

import numpy as np

from mind.data.scenario import Scenario
from mind.types import DT_S, ObjectType, wrap_angle

#: Object groups whose motion is compared separately.
GROUPS: Final[dict[str, tuple[ObjectType, ...]]] = {
    "vehicle": (ObjectType.VEHICLE, ObjectType.BUS),
    "pedestrian": (ObjectType.PEDESTRIAN,),
    "cyclist": (ObjectType.CYCLIST, ObjectType.MOTORCYCLIST),
    "static": (ObjectType.STATIC, ObjectType.BACKGROUND, ObjectType.CONSTRUCTION, ObjectType.RIDERLESS_BICYCLE,
               ObjectType.UNKNOWN),
}
MOVING_GROUPS: Final[tuple[str, ...]] = ("vehicle", "pedestrian", "cyclist")
NEIGHBOURHOOD_M: Final[float] = 50.0
MOVING_MPS: Final[float] = 1.0  # faster: moving (heading, yaw rate and curvature are defined)
STOPPED_MPS: Final[float] = 0.3  # slower: stopped
PARKED_MAX_MPS: Final[float] = 0.5  # a vehicle never faster than this is parked
MIN_SOURCES: Final[int] = 3  # fewest real tracks (or scenes) behind a scored quantity (source_counts)


@dataclass(frozen=True)
class Summary:
    """Summary of one sample: count, mean, std and the 5 / 50 / 95 % quantiles."""

    n: int
    mean: float
    std: float
    p5: float
    p50: float
    p95: float

    @staticmethod
    def of(x: np.ndarray) -> Summary:
        x = np.asarray(x, dtype=np.float64)
        if len(x) == 0:
            nan = float("nan")
            return Summary(0, nan, nan, nan, nan, nan)
        q = np.quantile(x, [0.05, 0.5, 0.95])
        return Summary(len(x), float(x.mean()), float(x.std()), float(q[0]), float(q[1]), float(q[2]))

    def as_dict(self) -> dict[str, float]:
        return {k: (round(v, 6) if isinstance(v, float) else v) for k, v in self.__dict__.items()}


def normalised_w1(synthetic: np.ndarray, real: np.ndarray) -> float:
    """Wasserstein-1 distance between two samples divided by the real sample's spread (its
    standard deviation; its mean absolute value, or 1, when that is 0). 0: the same distribution.
    ``nan`` when either sample is empty."""
    from scipy.stats import wasserstein_distance

    synthetic, real = np.asarray(synthetic, dtype=np.float64), np.asarray(real, dtype=np.float64)
    if len(synthetic) == 0 or len(real) == 0:
        return float("nan")
    spread = float(real.std())
    if spread <= 1e-12:
        spread = float(np.abs(real).mean()) or 1.0
    return float(wasserstein_distance(synthetic, real) / spread)


# ------------------------------------------------------------------------------------------------
# per-scenario building blocks
# ------------------------------------------------------------------------------------------------


def _group_rows(sc: Scenario, group: str) -> np.ndarray:
    types = np.asarray(sc.tracks.object_types)
    rows = np.flatnonzero(np.isin(types, [int(t) for t in GROUPS[group]]))
    return rows[rows != sc.ego_index] if group != "vehicle" else rows


def _pairs(valid: np.ndarray) -> np.ndarray:
    """bool ``[A, T-1]``: steps t with t and t+1 valid."""
    return valid[:, 1:] & valid[:, :-1]


def _kinematics(sc: Scenario, rows: np.ndarray) -> dict[str, np.ndarray]:
    t = sc.tracks
    pos, vel, head, valid = t.positions[rows], t.velocities[rows], t.headings[rows], t.valid[rows]
    speed = np.linalg.norm(vel, axis=-1)
    out: dict[str, list[np.ndarray]] = {k: [] for k in ("speed", "lon_accel", "lat_accel", "lon_jerk", "yaw_rate",
                                                        "curvature", "path_length")}
    out["speed"].append(speed[valid])
    pair = _pairs(valid)
    acc = (vel[:, 1:] - vel[:, :-1]) / DT_S  # [A, T-1, 2]
    h = head[:, :-1]
    lon = acc[..., 0] * np.cos(h) + acc[..., 1] * np.sin(h)
    lat = -acc[..., 0] * np.sin(h) + acc[..., 1] * np.cos(h)
    moving = pair & (speed[:, :-1] > MOVING_MPS) & (speed[:, 1:] > MOVING_MPS)
    out["lon_accel"].append(lon[pair])
    out["lat_accel"].append(lat[moving])
    jerk_ok = pair[:, 1:] & pair[:, :-1]
    out["lon_jerk"].append(((lon[:, 1:] - lon[:, :-1]) / DT_S)[jerk_ok])
    yaw_rate = wrap_angle(head[:, 1:] - head[:, :-1]) / DT_S
    out["yaw_rate"].append(yaw_rate[moving])
    step = pos[:, 1:] - pos[:, :-1]
    dist = np.linalg.norm(step, axis=-1)
    turn = wrap_angle(np.arctan2(step[:, 1:, 1], step[:, 1:, 0]) - np.arctan2(step[:, :-1, 1], step[:, :-1, 0]))
    arc = 0.5 * (dist[:, 1:] + dist[:, :-1])
    curv_ok = jerk_ok & (dist[:, 1:] > MOVING_MPS * DT_S) & (dist[:, :-1] > MOVING_MPS * DT_S)
    out["curvature"].append(np.abs(turn[curv_ok] / arc[curv_ok]))
    length = np.where(pair, dist, 0.0).sum(axis=1)
    top = np.where(valid, speed, 0.0).max(axis=1, initial=0.0)
    out["path_length"].append(length[top > MOVING_MPS])
    return {k: np.concatenate(v) if v else np.zeros(0) for k, v in out.items()}


def _stops(sc: Scenario, rows: np.ndarray) -> dict[str, np.ndarray]:
    t = sc.tracks
    speed = np.linalg.norm(t.velocities[rows], axis=-1)
    valid = t.valid[rows]
    n_valid = valid.sum(axis=1)
    stopped = valid & (speed < STOPPED_MPS)
    share = stopped.sum(axis=1)[n_valid > 0] / n_valid[n_valid > 0]
    durations = []
    for run in stopped:  # run lengths of True, vectorised per track
        d = np.diff(np.concatenate([[0], run.astype(np.int8), [0]]))
        starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
        durations.append((ends - starts) * DT_S)
    return {"stop_share": share, "stop_duration_s": np.concatenate(durations) if durations else np.zeros(0)}


def _tracker(sc: Scenario, rows: np.ndarray) -> dict[str, np.ndarray]:
    t = sc.tracks
    pos, vel, head, valid = t.positions[rows], t.velocities[rows], t.headings[rows], t.valid[rows]
    speed = np.linalg.norm(vel, axis=-1)
    triple = valid[:, 2:] & valid[:, 1:-1] & valid[:, :-2]
    slow = triple & (speed[:, 1:-1] < MOVING_MPS)
    second = np.linalg.norm(pos[:, 2:] - 2 * pos[:, 1:-1] + pos[:, :-2], axis=-1)
    fd = (pos[:, 2:] - pos[:, :-2]) / (2 * DT_S)
    gap = np.linalg.norm(vel[:, 1:-1] - fd, axis=-1)
    pair = _pairs(valid) & (speed[:, :-1] < MOVING_MPS)
    dhead = np.abs(wrap_angle(head[:, 1:] - head[:, :-1]))
    return {"jitter_slow_m": second[slow], "heading_step_slow_rad": dhead[pair], "velocity_fd_gap_mps": gap[triple]}


def _neighbourhood(sc: Scenario) -> dict[str, np.ndarray]:
    t, cur, e = sc.tracks, sc.current_step, sc.ego_index
    ego = t.positions[e, cur]
    near = t.valid[:, cur] & (np.linalg.norm(t.positions[:, cur] - ego, axis=-1) <= NEIGHBOURHOOD_M)
    near[e] = False
    types = np.asarray(t.object_types)
    out = {f"agents_near_{g}": np.array([float((near & np.isin(types, [int(x) for x in GROUPS[g]])).sum())])
           for g in GROUPS}
    veh = np.isin(types, [int(x) for x in GROUPS["vehicle"]])
    veh[e] = False
    speed = np.linalg.norm(t.velocities, axis=-1)
    seen = t.valid.any(axis=1)
    max_speed = np.where(t.valid, speed, 0.0).max(axis=1)
    if (veh & seen).any():
        out["parked_vehicle_share"] = np.array([float((veh & seen & (max_speed < PARKED_MAX_MPS)).sum() / (veh & seen).sum())])
    else:
        out["parked_vehicle_share"] = np.zeros(0)
    others = seen.copy()
    others[e] = False
    static = np.isin(types, [int(x) for x in GROUPS["static"]])
    out["static_type_share"] = np.array([float((static & others).sum() / max(others.sum(), 1))])
    out["observed_share"] = t.valid[others].mean(axis=1)
    return out


def _map(sc: Scenario) -> dict[str, np.ndarray]:
    lanes = sc.map.lanes
    ego = sc.tracks.positions[sc.ego_index, sc.current_step]
    n = lanes.num_lanes
    cw = sc.map.crosswalks.polygons.mean(axis=1)  # [C, 2] crosswalk centres
    cw_near = np.array([float((np.linalg.norm(cw - ego, axis=-1) <= NEIGHBOURHOOD_M).sum())])
    if n == 0:
        empty = np.zeros(0)
        return {"lane_width_m": empty, "lane_length_m": empty, "lanes_near": np.array([0.0]),
                "connectors_near": np.array([0.0]), "crosswalks_near": cw_near}
    centre = lanes.centerlines.resample(10)  # [L, 10, 2]
    left = lanes.left_boundaries.resample(10)
    right = lanes.right_boundaries.resample(10)
    near = (np.linalg.norm(centre - ego, axis=-1) <= NEIGHBOURHOOD_M).any(axis=1)
    width = np.linalg.norm(left - right, axis=-1).mean(axis=1)
    length = np.linalg.norm(np.diff(centre, axis=1), axis=-1).sum(axis=1)
    inter = np.asarray(lanes.is_intersection, dtype=bool)
    return {"lane_width_m": width[near], "lane_length_m": length[near],
            "lanes_near": np.array([float((near & ~inter).sum())]),
            "connectors_near": np.array([float((near & inter).sum())]), "crosswalks_near": cw_near}


# ------------------------------------------------------------------------------------------------
# all quantities
# ------------------------------------------------------------------------------------------------


def scenario_quantities(sc: Scenario) -> dict[str, np.ndarray]:
    """Every quantity of one scenario (module docstring), keyed ``<quantity>[/<group>]``."""
    out: dict[str, np.ndarray] = {}
    for g in MOVING_GROUPS:
        rows = _group_rows(sc, g)
        for name, x in _kinematics(sc, rows).items():
            out[f"{name}/{g}"] = x
        for name, x in _tracker(sc, rows).items():
            out[f"{name}/{g}"] = x
        if g == "vehicle":
            for name, x in _stops(sc, rows).items():
                out[f"{name}/{g}"] = x
    out.update(_neighbourhood(sc))
    out.update(_map(sc))
    return out


def collect(scenarios: Sequence[Scenario], fn: Callable[[Scenario], dict[str, np.ndarray]] = scenario_quantities
            ) -> dict[str, np.ndarray]:
    """Samples of every quantity pooled over ``scenarios``."""
    pooled: dict[str, list[np.ndarray]] = {}
    for sc in scenarios:
        for name, x in fn(sc).items():
            pooled.setdefault(name, []).append(np.asarray(x, dtype=np.float64).reshape(-1))
    return {k: np.concatenate(v) for k, v in pooled.items()}


def source_counts(scenarios: Sequence[Scenario], tracker_view: Callable[[Scenario], Scenario] | None = None
                  ) -> dict[str, int]:
    """How many independent sources each quantity's values come from: tracks for the per-track
    and per-step quantities (kinematics, stops, tracker signature), scenes for the rest.

    A distance divided by the spread of values that all come from one or two tracks says little
    about the world (one cyclist's three slow steps have a spread of 1e-5 rad);
    ``benchmarks.realism`` scores a quantity only when its real values come from at least
    :data:`MIN_SOURCES` sources.

    Args:
        scenarios: the sample.
        tracker_view: the part of a scenario on which the tracker's signature is measured
            (``None``: all of it).
    """
    counts: dict[str, int] = {}

    def add(name: str, x: np.ndarray) -> None:
        if len(x):
            counts[name] = counts.get(name, 0) + 1

    for sc in scenarios:
        view = tracker_view(sc) if tracker_view is not None else sc
        for g in MOVING_GROUPS:
            for r in _group_rows(sc, g):
                rows = np.array([r])
                per_track = {**_kinematics(sc, rows), **_tracker(view, rows), **(_stops(sc, rows) if g == "vehicle" else {})}
                for name, x in per_track.items():
                    add(f"{name}/{g}", x)
        for name, x in {**_neighbourhood(sc), **_map(sc)}.items():
            add(name, x)
    return counts


def input_channels(inputs) -> dict[str, np.ndarray]:
    """The network inputs of a :class:`~mind.data.batch.SceneInputs` batch, channel by channel,
    over the real (unmasked) entries: agent history (x, y, cos, sin, vx, vy of valid steps),
    lane points (x, y, dx, dy), lane attributes (width), route points (x, y) and the agents'
    poses in the scene frame."""
    hist = inputs.agent_hist.numpy()
    ok = (hist[..., 6] > 0.5) & inputs.agent_mask.numpy()[..., None]
    out = {f"input/agent_hist/{c}": hist[..., k][ok] for k, c in enumerate(("x", "y", "cos", "sin", "vx", "vy"))}
    lanes = inputs.lane_points.numpy()
    lm = inputs.lane_mask.numpy()
    out.update({f"input/lane_points/{c}": lanes[..., k][lm].reshape(-1) for k, c in enumerate(("x", "y", "dx", "dy"))})
    out["input/lane_attr/width_m"] = inputs.lane_attr.numpy()[..., 3][lm]
    rm = inputs.route_mask.numpy()
    route = inputs.route_points.numpy()[rm]
    out["input/route/x"], out["input/route/y"] = route[..., 0].reshape(-1), route[..., 1].reshape(-1)
    pose = inputs.agent_pose.numpy()
    am = inputs.agent_mask.numpy()
    am[:, 0] = False  # the ego is the frame origin
    out["input/agent_pose/distance_m"] = np.linalg.norm(pose[..., :2], axis=-1)[am]
    return out
