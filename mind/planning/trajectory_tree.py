"""Trajectory-tree problems as flat step graphs (DESIGN §6, paper §V).

A policy's scenario sub-tree becomes one trajectory tree: a trunk up to the first branch time,
then one segment per child scenario, recursively. Every segment (tree node) covers a run of
planning steps; every step ``s`` carries the control ``u_s`` applied to its parent step's state
and the state ``x_s`` it produces. The whole batch of trees (all policies of a planning cycle)
is stored as one *step graph*:

- ``step_parent [S]``: parent step (``-1`` = the step follows the tree's root state ``x0``);
- ``step_tree [S]``, ``step_time [S]`` (1-based; step ``t`` ends at ``t * dt_s``),
  ``step_segment [S]``, ``step_weight [S]`` (the segment's scenario probability);
- steps are sorted by time, so the steps of time ``t`` over all segments and trees form the
  contiguous *layer* ``layer_offsets[t-1]:layer_offsets[t]``; the solver's only Python loops
  run over these layers.

Per-step targets: the scenario's ego-decision Gaussian, every agent's Gaussian and footprint
radius, the target speed; per tree: the reference route polyline.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np
import torch

from mind.core.state import STATE_DIM
from mind.utils.validate import check_number


def _as_tensor(value: Any, dtype: torch.dtype, device: torch.device | None) -> torch.Tensor:
    return torch.as_tensor(np.asarray(value) if not isinstance(value, torch.Tensor) else value).to(
        dtype=dtype, device=device
    )


def footprint_radius(sizes: np.ndarray | torch.Tensor) -> np.ndarray | torch.Tensor:
    """Area-equivalent disc radius ``sqrt(length * width / pi)`` for sizes ``[..., 2]`` (m)."""
    if isinstance(sizes, torch.Tensor):
        return torch.sqrt(sizes[..., 0].clamp_min(0) * sizes[..., 1].clamp_min(0) / math.pi)
    sizes = np.asarray(sizes, dtype=np.float64)
    return np.sqrt(np.clip(sizes[..., 0], 0, None) * np.clip(sizes[..., 1], 0, None) / math.pi)


@dataclass(frozen=True)
class TrajectoryTreeProblem:
    """A batch of ``B`` trajectory trees as one step graph (module docstring).

    ``S`` steps, ``N`` segments, ``A`` agents (padded; ``agent_valid`` marks real ones), ``P``
    route points, ``T`` time layers. All tensors share one dtype/device.

    Attributes:
        x0: ``[B, 6]`` root state of each tree.
        step_parent, step_tree, step_time, step_segment: int64 ``[S]``.
        step_weight: ``[S]`` probability of the step's scenario.
        layer_offsets: ``T + 1`` ints; layer ``t`` is ``layer_offsets[t-1]:layer_offsets[t]``.
        seg_parent, seg_tree, seg_t_start, seg_num_steps: int64 ``[N]`` (``seg_t_start`` is the
            time index of the state the segment starts from; its steps are
            ``seg_t_start + 1 .. seg_t_start + seg_num_steps``). seg_prob: ``[N]``.
        input_step: int64 ``[S]``: step index of each row of the segment-major per-step input
            given to :meth:`from_segments` (row ``r`` of the input is step ``input_step[r]``).
        ego_mean: ``[S, 2]`` m; ego_cov: ``[S, 2, 2]`` m².
        agent_mean: ``[S, A, 2]``; agent_cov: ``[S, A, 2, 2]``; agent_radius: ``[S, A]`` m
            (area-equivalent disc); agent_half_size: ``[S, A, 2]`` half (length, width) m;
            agent_heading: ``[S, A]`` rad, ``nan`` where unknown (the cost then uses the disc);
            agent_valid: bool ``[S, A]``.
        route: ``[B, P, 2]`` reference polyline of each tree (m).
        target_speed: ``[S]`` m/s.
        dt_s: step length in seconds.
    """

    x0: torch.Tensor
    step_parent: torch.Tensor
    step_tree: torch.Tensor
    step_time: torch.Tensor
    step_segment: torch.Tensor
    step_weight: torch.Tensor
    layer_offsets: tuple[int, ...]
    seg_parent: torch.Tensor
    seg_tree: torch.Tensor
    seg_prob: torch.Tensor
    seg_t_start: torch.Tensor
    seg_num_steps: torch.Tensor
    input_step: torch.Tensor
    ego_mean: torch.Tensor
    ego_cov: torch.Tensor
    agent_mean: torch.Tensor
    agent_cov: torch.Tensor
    agent_radius: torch.Tensor
    agent_half_size: torch.Tensor
    agent_heading: torch.Tensor
    agent_valid: torch.Tensor
    route: torch.Tensor
    target_speed: torch.Tensor
    dt_s: float

    # ------------------------------------------------------------------ sizes
    @property
    def num_trees(self) -> int:
        return int(self.x0.shape[0])

    @property
    def num_steps(self) -> int:
        return int(self.step_parent.shape[0])

    @property
    def num_layers(self) -> int:
        return len(self.layer_offsets) - 1

    @property
    def num_segments(self) -> int:
        return int(self.seg_parent.shape[0])

    @property
    def dtype(self) -> torch.dtype:
        return self.x0.dtype

    @property
    def device(self) -> torch.device:
        return self.x0.device

    @property
    def parent_aug(self) -> torch.Tensor:
        """``[S]`` parent index into the stacked state array ``[x0 (B rows); steps (S rows)]``."""
        return torch.where(self.step_parent >= 0, self.step_parent + self.num_trees, self.step_tree)

    def layer(self, t: int) -> slice:
        """Steps of time index ``t`` (1-based)."""
        return slice(self.layer_offsets[t - 1], self.layer_offsets[t])

    def leaf_counts(self) -> torch.Tensor:
        """Number of leaf segments per tree, int64 ``[B]``."""
        has_child = torch.zeros(self.num_segments, dtype=torch.bool, device=self.device)
        has_child[self.seg_parent[self.seg_parent >= 0]] = True
        return torch.bincount(self.seg_tree[~has_child], minlength=self.num_trees)

    def to(self, device: torch.device | str | None = None, dtype: torch.dtype | None = None) -> TrajectoryTreeProblem:
        """Copy to another device and/or floating dtype (integer fields keep their dtype)."""
        changes: dict[str, Any] = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, torch.Tensor):
                target_dtype = dtype if (dtype is not None and value.is_floating_point()) else value.dtype
                changes[f.name] = value.to(device=device, dtype=target_dtype)
        return replace(self, **changes)

    # ------------------------------------------------------------------ checks
    def validate(self) -> TrajectoryTreeProblem:
        """Check every field's shape, dtype and device, the masks and the step graph; ``self`` if sound.

        Sizes are read from ``x0`` (``B``), ``step_parent`` (``S``), ``seg_parent`` (``N``),
        ``agent_mean`` (``A``), ``route`` (``P``) and ``layer_offsets`` (``T``). Index fields must be
        int64, ``agent_valid`` bool, the others of ``x0``'s floating dtype, all on ``x0``'s device. The
        step graph must be sorted by time: layer ``t`` holds exactly the steps of time ``t``, a step's
        parent is a step of the previous layer of the same tree (``-1`` only at time 1), and every
        index points into its range. Values of the Gaussians are not looked at (non-finite ones are
        kept: the solver flags those trees). Called by :meth:`from_segments`.

        Raises:
            ValueError: ``TrajectoryTreeProblem.<field>: ...`` naming the field and what is wrong.
        """
        def fail(name: str, what: str) -> None:
            raise ValueError(f"TrajectoryTreeProblem.{name}: {what}")

        for f in fields(self):
            value = getattr(self, f.name)
            if f.name not in ("layer_offsets", "dt_s") and not isinstance(value, torch.Tensor):
                fail(f.name, f"expected a torch.Tensor, got {type(value).__name__}")
        if self.x0.ndim != 2 or self.x0.shape[1] != STATE_DIM or not self.x0.is_floating_point():
            fail("x0", f"shape {tuple(self.x0.shape)} dtype {self.x0.dtype}, expected floating [B, {STATE_DIM}]")
        for name in ("step_parent", "seg_parent", "agent_mean", "route"):
            if getattr(self, name).ndim < 1:
                fail(name, f"shape {tuple(getattr(self, name).shape)} has no leading dimension")
        b, s, n = self.num_trees, self.num_steps, self.num_segments
        a = int(self.agent_mean.shape[1]) if self.agent_mean.ndim == 3 else -1
        p = int(self.route.shape[1]) if self.route.ndim == 3 else -1
        expected = {
            "step_parent": (s,), "step_tree": (s,), "step_time": (s,), "step_segment": (s,), "step_weight": (s,),
            "seg_parent": (n,), "seg_tree": (n,), "seg_prob": (n,), "seg_t_start": (n,), "seg_num_steps": (n,),
            "input_step": (s,), "ego_mean": (s, 2), "ego_cov": (s, 2, 2), "agent_mean": (s, a, 2),
            "agent_cov": (s, a, 2, 2), "agent_radius": (s, a), "agent_half_size": (s, a, 2), "agent_heading": (s, a),
            "agent_valid": (s, a), "route": (b, p, 2), "target_speed": (s,),
        }
        for name, want in expected.items():
            value = getattr(self, name)
            if tuple(value.shape) != want:
                fail(name, f"shape {tuple(value.shape)}, expected {want} (B={b}, S={s}, N={n}, A={a}, P={p})")
            if value.device != self.x0.device:
                fail(name, f"on {value.device}, expected x0's device {self.x0.device}")
            want_dtype = torch.int64 if name in _INDEX_FIELDS else torch.bool if name == "agent_valid" else self.x0.dtype
            if value.dtype != want_dtype:
                fail(name, f"dtype {value.dtype}, expected {want_dtype}")
        if p < 2:
            fail("route", f"has {p} points, expected at least 2")
        check_number("TrajectoryTreeProblem.dt_s", self.dt_s, finite=True, gt=0.0)
        self._validate_graph(fail)
        return self

    def _validate_graph(self, fail: Callable[[str, str], None]) -> None:
        """The step-graph part of :meth:`validate` (layers, parents, trees, segments, input order)."""
        b, s, n = self.num_trees, self.num_steps, self.num_segments
        offsets = self.layer_offsets
        if (len(offsets) < 2 or offsets[0] != 0 or offsets[-1] != s
                or any(hi <= lo for lo, hi in zip(offsets[:-1], offsets[1:], strict=False))):
            fail("layer_offsets", f"{offsets} must rise strictly from 0 to the {s} steps")
        counts = torch.tensor([hi - lo for lo, hi in zip(offsets[:-1], offsets[1:], strict=False)], device=self.x0.device)
        layer_time = torch.repeat_interleave(torch.arange(1, self.num_layers + 1, device=self.x0.device), counts)
        if not torch.equal(self.step_time, layer_time):
            fail("step_time", "steps must be sorted by time, layer t holding the steps of time t")
        for name, value, size in (("step_tree", self.step_tree, b), ("seg_tree", self.seg_tree, b),
                                  ("step_segment", self.step_segment, n), ("input_step", self.input_step, s)):
            if bool(((value < 0) | (value >= size)).any()):
                fail(name, f"index outside [0, {size})")
        parent, has = self.step_parent, self.step_parent >= 0
        if bool(((parent < -1) | (parent >= s)).any()):
            fail("step_parent", f"index outside [-1, {s})")
        par = parent[has]
        if not (torch.equal(self.step_time[par] + 1, self.step_time[has])
                and torch.equal(self.step_tree[par], self.step_tree[has])
                and bool((self.step_time[~has] == 1).all())):
            fail("step_parent", "a step's parent must be a step of the previous time in the same tree (-1 at time 1)")
        if not torch.equal(self.seg_tree[self.step_segment], self.step_tree):
            fail("step_segment", "a step's segment must belong to the step's tree")
        if not torch.equal(torch.sort(self.input_step).values, torch.arange(s, device=self.x0.device)):
            fail("input_step", "must be a permutation of the steps")
        if bool((self.seg_num_steps < 1).any()) or int(self.seg_num_steps.sum()) != s:
            fail("seg_num_steps", f"every segment needs >= 1 step and they must add up to the {s} steps")

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_segments(
        cls,
        *,
        x0: Any,
        parent: Any,
        num_steps: Any,
        prob: Any,
        ego_mean: Any,
        ego_cov: Any,
        route: Any,
        target_speed: Any,
        agent_mean: Any | None = None,
        agent_cov: Any | None = None,
        agent_size: Any | None = None,
        agent_valid: Any | None = None,
        agent_heading: Any | None = None,
        dt_s: float = 0.2,
        dtype: torch.dtype = torch.float64,
        device: torch.device | str | None = None,
    ) -> TrajectoryTreeProblem:
        """Build the step graph from a generic segment description (a forest: one tree per root).

        Per-step inputs are given in *segment-major* order: the ``num_steps[0]`` rows of segment 0,
        then those of segment 1, ... (``R = sum(num_steps)`` rows).

        Args:
            x0: ``[B, 6]`` (or ``[6]`` for one tree) root states, in the order of the root segments.
            parent: ``[N]`` parent segment (``-1`` = root); parents must precede their children.
            num_steps: ``[N]`` steps per segment (>= 1).
            prob: ``[N]`` scenario probability of each segment (weight of its steps), in [0, 1].
            ego_mean: ``[R, 2]``; ego_cov: ``[R, 2, 2]`` ego-decision Gaussian per step.
            route: ``[P, 2]`` shared or ``[B, P, 2]`` per-tree reference polyline (P >= 2).
            target_speed: scalar, ``[B]`` or ``[R]`` m/s.
            agent_mean: ``[R, A, 2]``; agent_cov: ``[R, A, 2, 2]`` (omit both for no agents).
            agent_size: ``[A, 2]`` or ``[B, A, 2]`` (length, width) in m; default 4.6 x 1.9.
            agent_valid: bool ``[R, A]`` (default: all valid).
            agent_heading: ``[R, A]`` heading of each agent's box per step (rad; ``nan`` = unknown,
                the default): the collision cost then uses its oriented footprint, else a disc.
            dt_s: step length in seconds.
        Returns:
            The problem (checked by :meth:`validate`); NaN values in the Gaussians are kept (the
            solver flags those trees).
        Raises:
            ValueError: naming the argument and what is wrong.
        """
        parent_np, n_np, prob_np = _check_segments(parent, num_steps, prob)
        graph = _StepGraph.build(parent_np, n_np)
        n_trees, n_rows = graph.n_trees, graph.n_rows
        x0_t = _as_tensor(x0, dtype, device)
        if x0_t.ndim == 1:
            x0_t = x0_t[None]
        if x0_t.shape != (n_trees, STATE_DIM):
            raise ValueError(f"from_segments: x0 must be [{n_trees}, {STATE_DIM}] (one per root), got {tuple(x0_t.shape)}")
        order_t = torch.as_tensor(graph.order, device=device)
        step_tree_t = torch.as_tensor(graph.seg_tree[graph.row_seg][graph.order], device=device)
        ego_mean_t = _rows("ego_mean", ego_mean, n_rows, (2,), dtype, device)[order_t]
        ego_cov_t = _rows("ego_cov", ego_cov, n_rows, (2, 2), dtype, device)[order_t]
        agents = _agent_steps(agent_mean, agent_cov, agent_size, agent_valid, agent_heading, n_rows, n_trees, order_t,
                              step_tree_t, dtype, device)
        route_t, speed_t = _route_and_speed(route, target_speed, n_trees, n_rows, order_t, step_tree_t, dtype, device)
        if not (isinstance(dt_s, (int, float)) and math.isfinite(dt_s) and dt_s > 0):
            raise ValueError(f"from_segments: dt_s must be a finite positive number, got {dt_s!r}")

        def long(a: np.ndarray) -> torch.Tensor:
            return torch.as_tensor(np.ascontiguousarray(a), dtype=torch.int64, device=device)

        return cls(
            x0=x0_t.contiguous(),
            step_parent=long(graph.step_parent),
            step_tree=step_tree_t.to(torch.int64),
            step_time=long(graph.step_time),
            step_segment=long(graph.row_seg[graph.order]),
            step_weight=_as_tensor(prob_np[graph.row_seg[graph.order]], dtype, device),
            layer_offsets=graph.layer_offsets,
            seg_parent=long(parent_np),
            seg_tree=long(graph.seg_tree),
            seg_prob=_as_tensor(prob_np, dtype, device),
            seg_t_start=long(graph.t_start),
            seg_num_steps=long(n_np),
            input_step=long(graph.input_step),
            ego_mean=ego_mean_t.contiguous(),
            ego_cov=ego_cov_t.contiguous(),
            **agents,
            route=route_t.contiguous(),
            target_speed=speed_t.contiguous(),
            dt_s=float(dt_s),
        ).validate()


_INDEX_FIELDS = frozenset({"step_parent", "step_tree", "step_time", "step_segment", "seg_parent", "seg_tree",
                           "seg_t_start", "seg_num_steps", "input_step"})


def _check_segments(parent: Any, num_steps: Any, prob: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``parent``, ``num_steps``, ``prob`` of :meth:`TrajectoryTreeProblem.from_segments` as checked
    int64 / int64 / float64 arrays ``[N]``."""
    parent_np = np.asarray(parent, dtype=np.int64).reshape(-1)
    n_np = np.asarray(num_steps, dtype=np.int64).reshape(-1)
    prob_np = np.asarray(prob, dtype=np.float64).reshape(-1)
    n_seg = parent_np.shape[0]
    if n_seg == 0:
        raise ValueError("from_segments: parent is empty (a tree needs at least one segment)")
    if n_np.shape[0] != n_seg or prob_np.shape[0] != n_seg:
        raise ValueError(
            f"from_segments: parent, num_steps, prob must have the same length, got "
            f"{n_seg}, {n_np.shape[0]}, {prob_np.shape[0]}"
        )
    idx = np.arange(n_seg)
    if np.any(parent_np < -1) or np.any(parent_np >= idx):
        bad = int(np.flatnonzero((parent_np < -1) | (parent_np >= idx))[0])
        raise ValueError(
            f"from_segments: parent[{bad}] = {parent_np[bad]} must be -1 or the index of an earlier segment"
        )
    if np.any(n_np < 1):
        raise ValueError(f"from_segments: num_steps must be >= 1, got {n_np.tolist()}")
    if not np.all(np.isfinite(prob_np)) or np.any(prob_np < 0) or np.any(prob_np > 1 + 1e-9):
        raise ValueError(f"from_segments: prob must be finite and in [0, 1], got {prob_np.tolist()}")
    return parent_np, n_np, prob_np


@dataclass(frozen=True)
class _StepGraph:
    """The step graph of a segment forest (numpy): ``N`` segments, ``R`` rows / steps.

    ``seg_tree``, ``t_start`` ``[N]``; ``row_seg [R]`` segment of each segment-major input row;
    ``order [R]`` (step ``s`` is input row ``order[s]``) and its inverse ``input_step [R]``;
    ``step_parent``, ``step_time`` ``[R]`` in step order; ``layer_offsets`` ``T + 1`` ints.
    """

    n_trees: int
    n_rows: int
    seg_tree: np.ndarray
    t_start: np.ndarray
    row_seg: np.ndarray
    order: np.ndarray
    input_step: np.ndarray
    step_parent: np.ndarray
    step_time: np.ndarray
    layer_offsets: tuple[int, ...]

    @classmethod
    def build(cls, parent_np: np.ndarray, n_np: np.ndarray) -> _StepGraph:
        """Tree and start time per segment (propagated depth by depth, parents precede children), then
        the rows in segment-major order sorted by time into steps."""
        n_seg = parent_np.shape[0]
        idx = np.arange(n_seg)
        roots = np.flatnonzero(parent_np < 0)
        n_trees = roots.shape[0]
        seg_tree = np.full(n_seg, -1, dtype=np.int64)
        seg_tree[roots] = np.arange(n_trees)
        t_start = np.zeros(n_seg, dtype=np.int64)
        has_parent = parent_np >= 0
        safe_parent = np.where(has_parent, parent_np, 0)
        for _ in range(n_seg):
            new_tree = np.where(has_parent, seg_tree[safe_parent], seg_tree)
            new_start = np.where(has_parent, t_start[safe_parent] + n_np[safe_parent], 0)
            if np.array_equal(new_tree, seg_tree) and np.array_equal(new_start, t_start):
                break
            seg_tree, t_start = new_tree, new_start

        # rows in segment-major order -> steps sorted by time
        n_rows = int(n_np.sum())
        offsets = np.cumsum(n_np) - n_np
        row_seg = np.repeat(idx, n_np)
        local = np.arange(n_rows) - offsets[row_seg]
        row_time = t_start[row_seg] + local + 1
        first_parent_row = np.where(has_parent, offsets[safe_parent] + n_np[safe_parent] - 1, -1)
        row_parent = np.where(local > 0, np.arange(n_rows) - 1, first_parent_row[row_seg])
        order = np.argsort(row_time, kind="stable")  # step s is input row order[s]
        input_step = np.empty(n_rows, dtype=np.int64)
        input_step[order] = np.arange(n_rows)
        step_parent = np.where(row_parent[order] >= 0, input_step[np.maximum(row_parent[order], 0)], -1)
        step_time = row_time[order]
        n_layers = int(step_time.max())
        counts = np.bincount(step_time, minlength=n_layers + 1)[1:]
        layer_offsets = tuple(int(v) for v in np.concatenate(([0], np.cumsum(counts))))
        return cls(n_trees=n_trees, n_rows=n_rows, seg_tree=seg_tree, t_start=t_start, row_seg=row_seg, order=order,
                   input_step=input_step, step_parent=step_parent, step_time=step_time, layer_offsets=layer_offsets)


def _rows(name: str, value: Any, n_rows: int, tail: tuple[int, ...], dtype: torch.dtype,
          device: torch.device | str | None) -> torch.Tensor:
    """A per-step input ``[R, *tail]`` (segment-major) as a tensor, its shape checked."""
    arr = _as_tensor(value, dtype, device)
    if arr.shape != (n_rows, *tail):
        raise ValueError(f"from_segments: {name} must be [{n_rows}, {', '.join(map(str, tail))}] "
                         f"(one row per step, segment-major), got {tuple(arr.shape)}")
    return arr


def _agent_steps(agent_mean: Any | None, agent_cov: Any | None, agent_size: Any | None, agent_valid: Any | None,
                 agent_heading: Any | None, n_rows: int, n_trees: int, order_t: torch.Tensor, step_tree_t: torch.Tensor,
                 dtype: torch.dtype, device: torch.device | str | None) -> dict[str, torch.Tensor]:
    """The agent fields of the problem in step order (``agent_mean``, ``agent_cov``, ``agent_radius``,
    ``agent_half_size``, ``agent_heading``, ``agent_valid``) from the inputs of
    :meth:`TrajectoryTreeProblem.from_segments`."""
    if agent_mean is None:
        n_agents = 0
        agent_mean_t = torch.zeros(n_rows, 0, 2, dtype=dtype, device=device)
        agent_cov_t = torch.zeros(n_rows, 0, 2, 2, dtype=dtype, device=device)
    else:
        agent_mean_raw = _as_tensor(agent_mean, dtype, device)
        if agent_mean_raw.ndim != 3:
            raise ValueError(f"from_segments: agent_mean must be [{n_rows}, A, 2], got {tuple(agent_mean_raw.shape)}")
        n_agents = int(agent_mean_raw.shape[1])
        agent_mean_t = _rows("agent_mean", agent_mean_raw, n_rows, (n_agents, 2), dtype, device)[order_t]
        if agent_cov is None:
            raise ValueError("from_segments: agent_cov is required when agent_mean is given")
        agent_cov_t = _rows("agent_cov", agent_cov, n_rows, (n_agents, 2, 2), dtype, device)[order_t]
    if agent_valid is None:
        valid_t = torch.ones(n_rows, n_agents, dtype=torch.bool, device=device)
    else:
        valid_t = torch.as_tensor(np.asarray(agent_valid) if not isinstance(agent_valid, torch.Tensor) else agent_valid)
        valid_t = valid_t.to(dtype=torch.bool, device=device)
        if valid_t.shape != (n_rows, n_agents):
            raise ValueError(f"from_segments: agent_valid must be [{n_rows}, {n_agents}], got {tuple(valid_t.shape)}")
        valid_t = valid_t[order_t]
    if agent_size is None:
        sizes = torch.tensor([4.6, 1.9], dtype=dtype, device=device).expand(n_trees, n_agents, 2)
    else:
        sizes = _as_tensor(agent_size, dtype, device)
        if sizes.ndim == 2:
            sizes = sizes.expand(n_trees, *sizes.shape)
        if sizes.shape != (n_trees, n_agents, 2):
            raise ValueError(f"from_segments: agent_size must be [{n_agents}, 2] or [{n_trees}, {n_agents}, 2], "
                             f"got {tuple(sizes.shape)}")
    radius_t = footprint_radius(sizes)[step_tree_t]
    half_t = 0.5 * sizes.clamp_min(0)[step_tree_t]
    if agent_heading is None:
        heading_t = torch.full((n_rows, n_agents), math.nan, dtype=dtype, device=device)
    else:
        heading_t = _rows("agent_heading", agent_heading, n_rows, (n_agents,), dtype, device)[order_t]
    return dict(agent_mean=agent_mean_t.contiguous(), agent_cov=agent_cov_t.contiguous(),
                agent_radius=radius_t.contiguous(), agent_half_size=half_t.contiguous(),
                agent_heading=heading_t.contiguous(), agent_valid=valid_t.contiguous())


def _route_and_speed(route: Any, target_speed: Any, n_trees: int, n_rows: int, order_t: torch.Tensor,
                     step_tree_t: torch.Tensor, dtype: torch.dtype, device: torch.device | str | None
                     ) -> tuple[torch.Tensor, torch.Tensor]:
    """``route [B, P, 2]`` and ``target_speed [S]`` (step order) from the inputs of
    :meth:`TrajectoryTreeProblem.from_segments`."""
    route_t = _as_tensor(route, dtype, device)
    if route_t.ndim == 2:
        route_t = route_t.expand(n_trees, *route_t.shape)
    if route_t.ndim != 3 or route_t.shape[0] != n_trees or route_t.shape[2] != 2 or route_t.shape[1] < 2:
        raise ValueError(f"from_segments: route must be [P, 2] or [{n_trees}, P, 2] with P >= 2, got {tuple(route_t.shape)}")
    speed_t = _as_tensor(target_speed, dtype, device)
    if speed_t.ndim == 0:
        speed_t = speed_t.expand(n_rows)[order_t]
    elif speed_t.shape == (n_trees,) and n_trees != n_rows:
        speed_t = speed_t[step_tree_t]
    elif speed_t.shape == (n_rows,):
        speed_t = speed_t[order_t]
    else:
        raise ValueError(f"from_segments: target_speed must be a scalar, [{n_trees}] or [{n_rows}], got {tuple(speed_t.shape)}")
    return route_t, speed_t
