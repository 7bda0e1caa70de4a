"""What a scenario tree grows from: the root observation and the pseudo-observation builder.

A tree builder needs (a) the network input of the planning-time scene, (b) the agent histories
behind it, in the map frame and in the same agent order (column 0 = ego), to shift them by a
branch time and append predicted means (AIME's UpdateObser), and (c) a function that turns a
stack of such histories of the same scene into a :class:`~mind.data.batch.SceneInputs` batch in
one vectorised call (the features module's ``build_from_states``; the map and route stay those
of the scene, re-expressed in each pseudo-observation's frame, the ego's pose at its current step).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Protocol

import numpy as np
import torch

from mind.data.batch import SceneInputs
from mind.data.features import (
    FeatureConfig,
    MapTokens,
    build_from_states,
    build_map_tokens,
    build_scene_inputs,
    scenario_route_polyline,
)
from mind.data.scenario import Scenario


@dataclass(frozen=True)
class AgentHistory:
    """Stacked histories of ``M`` (pseudo-)observations of one scene, map frame.

    The last step ``H - 1`` is each observation's current step.

    Attributes:
        positions: float64 ``[M, A, H, 2]`` metres.
        headings: float64 ``[M, A, H]`` radians.
        velocities: float64 ``[M, A, H, 2]`` m/s.
        valid: bool ``[M, A, H]``.
    """

    positions: np.ndarray
    headings: np.ndarray
    velocities: np.ndarray
    valid: np.ndarray

    def __post_init__(self) -> None:
        m, a, h = self.valid.shape
        for name, shape in (
            ("positions", (m, a, h, 2)),
            ("headings", (m, a, h)),
            ("velocities", (m, a, h, 2)),
        ):
            if getattr(self, name).shape != shape:
                raise ValueError(f"AgentHistory.{name} has shape {getattr(self, name).shape}, expected {shape}")

    @property
    def num_scenes(self) -> int:
        return int(self.valid.shape[0])

    @property
    def num_agents(self) -> int:
        return int(self.valid.shape[1])

    @property
    def num_steps(self) -> int:
        return int(self.valid.shape[2])


class ObservationBuilder(Protocol):
    """Builds network inputs for ``M`` pseudo-observations of one scene in one vectorised call.

    The returned batch must keep the agent columns of the history (column 0 = ego), put each
    scene frame at the ego's current pose (``origin``), and carry the scene's map and route.
    """

    def __call__(self, history: AgentHistory, num_steps: int | None = None) -> SceneInputs:
        """``num_steps``: the history steps of the inputs, ``None`` for the feature window (a shorter
        history is left-padded as unobserved); a tree builder passes the steps its predictor reads,
        with a history of exactly that many steps."""


@dataclass(frozen=True)
class RootObservation:
    """The planning-time observation a scenario tree grows from.

    Attributes:
        inputs: the root network input (batch of one); its scene frame is the tree's common frame.
        history: the histories behind ``inputs`` (``M = 1``), map frame, same agent columns.
        builder: turns pseudo-observation histories into network inputs.
        route_xy: float64 ``[R, 2]`` the commanded ego route in the map frame, or ``None``
            (no route-deviation pruning).
    """

    inputs: SceneInputs
    history: AgentHistory
    builder: ObservationBuilder
    route_xy: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.inputs.batch_size != 1:
            raise ValueError(f"RootObservation.inputs must hold one scene, got a batch of {self.inputs.batch_size}")
        if self.history.num_scenes != 1:
            raise ValueError(f"RootObservation.history must hold one scene, got {self.history.num_scenes}")
        if self.history.num_agents != self.inputs.num_agents:
            raise ValueError(
                f"RootObservation.history has {self.history.num_agents} agents but inputs has "
                f"{self.inputs.num_agents}; the agent columns must match"
            )
        if self.route_xy is not None:
            route = np.asarray(self.route_xy, dtype=np.float64)
            if route.ndim != 2 or route.shape[1] != 2 or route.shape[0] < 1 or not np.all(np.isfinite(route)):
                raise ValueError(f"RootObservation.route_xy must be a finite [R >= 1, 2] array, got {route.shape}")
            object.__setattr__(self, "route_xy", route)


@dataclass(frozen=True)
class FeatureObservationBuilder:
    """:class:`ObservationBuilder` backed by :func:`mind.data.features.build_from_states`.

    Attributes:
        tokens: map tokens of the scene (computed once, reused for every pseudo-observation).
        cfg: feature settings (``FeatureConfig``).
        agent_types: int64 ``[A]``; track_index: int64 ``[A]``; scored: bool ``[A]`` per column.
        route: float64 ``[Q, 2]`` route polyline in the map frame, or ``None``.
        kind: scenario kind index or name.
    """

    tokens: MapTokens
    cfg: FeatureConfig
    agent_types: np.ndarray
    track_index: np.ndarray
    scored: np.ndarray
    route: np.ndarray | None = None
    kind: object = 0

    def __call__(self, history: AgentHistory, num_steps: int | None = None) -> SceneInputs:
        """Network inputs of ``history``'s scenes: over the feature window (``num_steps=None``; a
        shorter history is left-padded as unobserved), or over its last ``num_steps`` steps (the
        steps a tree builder's predictor reads; the same values as those steps of the whole window)."""
        cfg = self.cfg
        if num_steps is not None:
            if not 1 <= num_steps <= cfg.history_steps:
                raise ValueError(f"FeatureObservationBuilder: num_steps={num_steps} must be in "
                                 f"[1, {cfg.history_steps}] (the feature window)")
            cfg = replace(cfg, history_steps=int(num_steps))
        return build_from_states(
            self.tokens,
            history.positions,
            history.headings,
            history.valid,
            self.agent_types,
            cfg,
            velocities=history.velocities,
            track_index=self.track_index,
            scored=self.scored,
            route=self.route,
            kind=self.kind,
        )


def root_observation_from_scenario(
    scenario: Scenario,
    feature_cfg: FeatureConfig,
    route: np.ndarray | None = None,
    map_tokens: MapTokens | None = None,
    derive_route: bool = True,
) -> RootObservation:
    """Root observation of a scenario at its current step, with a features-backed builder.

    Args:
        scenario: the scene (its ``current_step`` is the planning time).
        feature_cfg: feature settings (the network's).
        route: commanded ego route polyline ``[Q, 2]`` in the map frame; ``None`` derives it from
            the ego's ground-truth future when ``derive_route`` is set (Table II protocol), else no
            route command.
        map_tokens: precomputed map tokens of ``scenario.map``.
        derive_route: see ``route``.
    """
    tokens = map_tokens if map_tokens is not None else build_map_tokens(scenario.map, feature_cfg)
    if route is None and derive_route:
        route = scenario_route_polyline(scenario, tokens, feature_cfg)
    inputs = build_scene_inputs([scenario], feature_cfg, route_override=[route], map_tokens=[tokens])
    if route is None:  # no route command at all: keep the network input unconditioned
        inputs = inputs.replace(route_mask=torch.zeros_like(inputs.route_mask))
    track_index = inputs.agent_track_index[0].numpy()
    sel = np.maximum(track_index, 0)
    t = scenario.tracks
    cur = scenario.current_step
    h = feature_cfg.history_steps
    steps = np.arange(cur - h + 1, cur + 1)
    inside = steps >= 0
    steps_c = np.maximum(steps, 0)
    real = (track_index >= 0)[:, None]
    history = AgentHistory(
        positions=t.positions[sel][:, steps_c][None],
        headings=t.headings[sel][:, steps_c][None],
        velocities=t.velocities[sel][:, steps_c][None],
        valid=(t.valid[sel][:, steps_c] & inside[None] & real)[None],
    )
    builder = FeatureObservationBuilder(
        tokens=tokens,
        cfg=feature_cfg,
        agent_types=inputs.agent_type[0].numpy(),
        track_index=track_index,
        scored=inputs.scored_mask[0].numpy(),
        route=route,
        kind=int(inputs.kind[0]),
    )
    return RootObservation(inputs=inputs, history=history, builder=builder, route_xy=route)
