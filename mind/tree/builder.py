"""One scenario-tree builder for AIME, single shot and brute-force search (paper Alg. 1).

The loop runs over depths only; everything inside is batched over nodes (one named step each:
:func:`_predict_frontier`, :func:`~mind.tree.pruning.prune_candidates`, :func:`_merge`,
:func:`_branching`, :func:`_next_frontier`, :func:`_finish`):

1. **Predict** every branch node of the current depth (the frontier) with the network, in one
   call (or ``ceil(M / chunk_size)`` calls for large frontiers). The root uses the root input;
   deeper nodes use pseudo-observations (history shifted by the branch time with the predicted
   means appended, re-expressed in the frame of the ego's predicted pose) built by the
   :class:`~mind.tree.observation.ObservationBuilder` in one vectorised call per chunk.
2. Express all ``M x K`` candidate scenarios in the root's scene frame, truncate them to the
   horizon and (optionally) add the parent's covariance at the branch time (linear Gaussian
   propagation of the positional uncertainty, as upstream).
3. **Prune**: path probability below ``prob_floor``; ego mean at the end of the prediction
   farther than ``route_deviation_m`` from the commanded route beyond its sigma. A parent keeps
   at least its most probable candidate (all its candidates pruned would end the tree there).
4. **Merge** siblings with the same interaction modality (computed over the whole path from the
   planning time to the horizon): the most probable one stays and receives the summed probability.
5. **Branching decision** per survivor by the configured rule: ``t_b < T`` makes a branch node
   (span truncated to ``t_b``, next frontier), otherwise an end node (span to ``T``). A node at
   ``max_depth`` that would still branch is abandoned (AIME) or ended at ``T`` (BF-SRCH).
6. Finally nodes not on a path to an end node are dropped and probabilities are renormalised per
   parent (``p[child] = p[parent] * w[child] / sum_siblings w``), so the leaves sum to 1.

Differences from the upstream code, on purpose: merging uses the quantised homotopy classes of
DESIGN §5 (upstream compares unquantised angle sums pairwise) and adds the merged probabilities;
the branching check compares with the sigma at the node's own first step for every depth
(upstream's non-root index arithmetic mixes absolute and relative steps); a node at ``max_depth``
is abandoned only if it would branch (DESIGN §5); covariances are accumulated as matrices.
"""

from __future__ import annotations

import logging
import operator
import time
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import torch

from mind.core.geometry import to_frame
from mind.data.batch import SceneInputs
from mind.model.outputs import JointPrediction
from mind.tree.branching import fixed_branch_times, max_sigma, no_branch_times, uncertainty_branch_times
from mind.tree.config import BranchRule, TreeConfig
from mind.tree.modality import angle_change_series, homotopy_classes, merge_by_modality
from mind.tree.node_store import NodeStore, assemble_tree
from mind.tree.observation import RootObservation
from mind.tree.pruning import extend_polyline, prune_candidates
from mind.tree.pseudo_history import pseudo_history
from mind.tree.scenario_tree import ScenarioTree
from mind.utils.chunks import batch_chunks
from mind.utils.torch_utils import module_device

logger = logging.getLogger(__name__)

#: The route polyline is continued straight past its end by this much for the deviation test,
#: so an ego mean beyond the known route is measured against the route's direction, not its end point.
_ROUTE_EXTENSION_M = 500.0
TRANSFORM_CHUNK_VALUES = 1 << 16  # predicted steps per chunk of the frame transform (_rigid_transform)


class Predictor(Protocol):
    """``forward(SceneInputs, use_route, num_steps) -> JointPrediction`` (local-frame means and
    covariances). ``num_steps``: the first steps of the horizon the caller reads (``None``: all); a
    predictor may return more, and the tree builders read only those.

    A predictor that reads only the last steps of ``agent_hist`` may say how many in an attribute
    ``history_read_steps`` (an int; ``None`` or absent: all): the builders then compute its
    pseudo-observations over those steps (and one before them) only (:func:`history_steps_to_build`).
    """

    def __call__(self, inputs: SceneInputs, use_route: bool = True, num_steps: int | None = None) -> JointPrediction: ...


@dataclass(frozen=True)
class TreeStats:
    """Counters and timings of one tree build.

    Per-depth tuples are indexed by the depth of the nodes that were *predicted* (0 = root).

    Attributes:
        method: the config's ``name``.
        network_calls: network calls per depth.
        nodes_predicted: pseudo-observations predicted per depth.
        wall_time_s: wall time per depth (inputs + network + post-processing), seconds.
        network_time_s: time inside the network per depth, seconds.
        total_wall_time_s: the whole build, seconds.
        num_candidates: predicted scenarios before pruning and merging.
        pruned_prob / pruned_route: candidates dropped by each pruning rule.
        prune_fallbacks: parents whose candidates were all pruned and that kept their best one.
        merged: candidates absorbed into a sibling of the same modality.
        abandoned: nodes at ``max_depth`` dropped because they would still branch.
        num_nodes / num_leaves: size of the resulting tree.
        capped: scenarios that would have branched but ended at the horizon (``max_branch_nodes``).
    """

    method: str
    network_calls: tuple[int, ...]
    nodes_predicted: tuple[int, ...]
    wall_time_s: tuple[float, ...]
    network_time_s: tuple[float, ...]
    total_wall_time_s: float
    num_candidates: int
    pruned_prob: int
    pruned_route: int
    prune_fallbacks: int
    merged: int
    abandoned: int
    num_nodes: int
    num_leaves: int
    capped: int = 0

    @property
    def total_network_calls(self) -> int:
        return int(sum(self.network_calls))


@dataclass(frozen=True)
class TreeResult:
    """A built tree and how it was built."""

    tree: ScenarioTree
    stats: TreeStats


@dataclass(frozen=True)
class _Frontier:
    """Branch nodes awaiting prediction (``M`` of them), root frame.

    node: int64 [M] global node index; t0: int64 [M] their t_end (the pseudo-observation's
    current step); weight: float64 [M] unnormalised path probability; current_xy: float64
    [M, A, 2] means at t0; path: float64 [M, A, T, 2] path means over steps 1..T (filled up to
    t0); cov0: float64 [M, A, 2, 2] covariance at t0; angle0: float64 [M, A] angle change from
    step 0 to t0.
    """

    node: np.ndarray
    t0: np.ndarray
    weight: np.ndarray
    current_xy: np.ndarray
    path: np.ndarray
    cov0: np.ndarray
    angle0: np.ndarray

    @property
    def size(self) -> int:
        return int(self.node.shape[0])


@dataclass(frozen=True)
class _Candidates:
    """``C`` candidate children in the root frame, truncated to ``S`` steps."""

    parent: np.ndarray  # int64 [C] frontier index
    mode: np.ndarray  # int64 [C]
    weight: np.ndarray  # float64 [C] path probability
    means: np.ndarray  # float64 [C, A, S, 2]
    covs: np.ndarray  # float64 [C, A, S, 2, 2]

def _empty_frontier(num_agents: int, horizon: int) -> _Frontier:
    """A frontier with no node (the tree is complete)."""
    return _Frontier(
        node=np.zeros(0, dtype=np.int64), t0=np.zeros(0, dtype=np.int64), weight=np.zeros(0),
        current_xy=np.zeros((0, num_agents, 2)), path=np.zeros((0, num_agents, horizon, 2)),
        cov0=np.zeros((0, num_agents, 2, 2)), angle0=np.zeros((0, num_agents)),
    )


def _seed(store: NodeStore, root_pose: np.ndarray, horizon: int) -> _Frontier:
    """Store the root node and return the first frontier (the root, predicted from the root input);
    ``root_pose [A, 3]`` in the root frame."""
    num_agents = root_pose.shape[0]
    store.add(
        parent=np.array([-1]), depth=0, t_start=np.array([0]), t_end=np.array([0]),
        weight=np.array([1.0]), mode=np.array([-1]), means=np.zeros((1, num_agents, 0, 2)),
        covs=np.zeros((1, num_agents, 0, 2, 2)),
    )
    return _Frontier(
        node=np.array([0]), t0=np.array([0]), weight=np.array([1.0]),
        current_xy=root_pose[None, :, :2].copy(), path=np.zeros((1, num_agents, horizon, 2)),
        cov0=np.zeros((1, num_agents, 2, 2)), angle0=np.zeros((1, num_agents)),
    )


def build_tree(predictor: Predictor, root: RootObservation, cfg: TreeConfig) -> TreeResult:
    """Grow a scenario tree from ``root`` with ``predictor`` under the rules of ``cfg``.

    One depth per iteration (module docstring): :func:`_predict_frontier`, then :func:`_grow`
    (pruning, merging, branching decision, next frontier); :func:`_finish` assembles the tree.

    Args:
        predictor: network (or baseline) with the :class:`Predictor` contract; it is called under
            ``torch.inference_mode`` and is not switched to eval mode here (the caller's job).
        root: the planning-time observation.
        cfg: builder settings (see :class:`~mind.tree.config.TreeConfig`).
    Returns:
        :class:`TreeResult` with the tree (root scene frame) and its stats.
    """
    t_begin = time.perf_counter()
    horizon = cfg.horizon_steps
    root_in = root.inputs
    origin0 = root_in.origin[0].detach().cpu().double().numpy()
    root_pose = root_in.agent_pose[0].detach().cpu().double().numpy()  # [A, 3]
    agent_mask = root_in.agent_mask[0].detach().cpu().numpy().astype(bool)
    track_index = root_in.agent_track_index[0].detach().cpu().numpy().astype(np.int64)
    num_agents = root_in.num_agents
    if num_agents == 0 or not agent_mask[0]:
        raise ValueError("root observation: column 0 (the ego) must be a real, currently observed agent")
    route_root = None
    if cfg.route_deviation_m is not None and root.route_xy is not None:
        route_root = extend_polyline(to_frame(root.route_xy, origin0), _ROUTE_EXTENSION_M)
    device = module_device(predictor)

    store = NodeStore()  # one entry per depth (parents-first order by construction)
    frontier = _seed(store, root_pose, horizon)
    counts = dict(candidates=0, pruned_prob=0, pruned_route=0, fallbacks=0, merged=0, abandoned=0, capped=0)
    calls: list[int] = []
    predicted: list[int] = []
    wall: list[float] = []
    net_time: list[float] = []
    abandoned_pool: list[tuple[np.ndarray, ...]] = []

    for depth in range(cfg.max_depth):
        if frontier.size == 0:
            break
        t_depth = time.perf_counter()
        cand, n_calls, t_net = _predict_frontier(predictor, root, frontier, cfg, origin0, device, depth)
        calls.append(n_calls)
        predicted.append(frontier.size)
        net_time.append(t_net)
        frontier, n_children = _grow(store, frontier, cand, depth, route_root, agent_mask, cfg, counts, abandoned_pool)
        wall.append(time.perf_counter() - t_depth)
        logger.debug(
            "%s depth %d: %d nodes predicted in %d call(s), %d children (%d branch)",
            cfg.name, depth, predicted[-1], n_calls, n_children, frontier.size,
        )

    tree = _finish(store, abandoned_pool, root_pose, agent_mask, track_index, origin0, cfg, counts)
    stats = TreeStats(
        method=cfg.name,
        network_calls=tuple(calls),
        nodes_predicted=tuple(predicted),
        wall_time_s=tuple(wall),
        network_time_s=tuple(net_time),
        total_wall_time_s=time.perf_counter() - t_begin,
        num_candidates=counts["candidates"],
        pruned_prob=counts["pruned_prob"],
        pruned_route=counts["pruned_route"],
        prune_fallbacks=counts["fallbacks"],
        merged=counts["merged"],
        abandoned=counts["abandoned"],
        num_nodes=tree.num_nodes,
        num_leaves=tree.num_leaves,
        capped=counts["capped"],
    )
    return TreeResult(tree=tree, stats=stats)


def _grow(store: NodeStore, frontier: _Frontier, cand: _Candidates, depth: int, route_root: np.ndarray | None,
          agent_mask: np.ndarray, cfg: TreeConfig, counts: dict[str, int],
          abandoned_pool: list[tuple[np.ndarray, ...]]) -> tuple[_Frontier, int]:
    """One depth after prediction: prune, merge, decide branching, store the survivors (steps 3-5 of
    the module docstring). Updates ``counts`` and ``abandoned_pool``; returns the next frontier and
    the number of children stored."""
    horizon = cfg.horizon_steps
    counts["candidates"] += len(cand.weight)
    t_start_c = frontier.t0[cand.parent]  # [C]
    steps_left = horizon - t_start_c  # [C] >= 1
    keep, n_fallback, n_low, n_route = prune_candidates(cand.weight, cand.parent, cand.means, cand.covs, steps_left,
                                                        route_root, frontier.size, cfg)
    counts["fallbacks"] += n_fallback
    counts["pruned_prob"] += n_low
    counts["pruned_route"] += n_route
    sel, weight, series = _merge(frontier, cand, np.flatnonzero(keep), steps_left, agent_mask, cfg, counts)
    t_s = t_start_c[sel]
    t_b, branch, drop = _branching(cand, sel, weight, t_s, depth, agent_mask, cfg, counts)
    t_end = np.where(branch, t_b, horizon)
    if drop.any():
        counts["abandoned"] += int(drop.sum())
        abandoned_pool.append((frontier.node[cand.parent[sel[drop]]], t_s[drop], weight[drop],
                               cand.mode[sel[drop]], cand.means[sel[drop]], cand.covs[sel[drop]]))
    live = ~drop
    span = int((t_end - t_s)[live].max()) if live.any() else 0
    new_index = store.add(
        parent=frontier.node[cand.parent[sel[live]]], depth=depth + 1, t_start=t_s[live], t_end=t_end[live],
        weight=weight[live], mode=cand.mode[sel[live]],
        means=cand.means[sel[live], :, :span], covs=cand.covs[sel[live], :, :span],
    )
    nb = np.flatnonzero(branch)
    if not nb.size:
        return _empty_frontier(frontier.path.shape[1], horizon), int(live.sum())
    node = new_index[(np.cumsum(live) - 1)[nb]]
    return _next_frontier(frontier, cand, sel, weight, series, t_s, t_b, nb, node), int(live.sum())


def _merge(frontier: _Frontier, cand: _Candidates, sel: np.ndarray, steps_left: np.ndarray, agent_mask: np.ndarray,
           cfg: TreeConfig, counts: dict[str, int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Interaction modality over the whole path (prefix + this span up to the horizon) of the kept
    candidates ``sel [C']``; with ``cfg.merge`` siblings of one modality become the most probable one
    with the summed probability. Returns the surviving candidates, their weights and their angle-change
    series ``[C'', A, S]``."""
    start_xy = frontier.current_xy[cand.parent[sel]]  # [C', A, 2]
    seq = np.concatenate([start_xy[:, :, None, :], cand.means[sel]], axis=2)  # [C', A, 1+S, 2]
    series = angle_change_series(seq, ego_index=0)  # [C', A, S]
    full_change = frontier.angle0[cand.parent[sel]] + series[np.arange(len(sel)), :, steps_left[sel] - 1]
    weight = cand.weight[sel]
    if cfg.merge:
        modality = np.where(agent_mask[None, :], homotopy_classes(full_change, cfg.delta_rad), 0)
        merged = merge_by_modality(modality, weight, group=cand.parent[sel])
        counts["merged"] += len(sel) - len(merged.keep)
        sel, weight, series = sel[merged.keep], merged.prob, series[merged.keep]
    return sel, weight, series


def _branching(cand: _Candidates, sel: np.ndarray, weight: np.ndarray, t_s: np.ndarray, depth: int,
               agent_mask: np.ndarray, cfg: TreeConfig, counts: dict[str, int]
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Branching decision of the survivors ``sel`` (starting at ``t_s``) by the configured rule: branch
    times ``[C'']``, which branch (``t_b < T``, not at ``max_depth``, within ``max_branch_nodes``, most
    probable first) and which are abandoned (at ``max_depth`` and still branching)."""
    horizon = cfg.horizon_steps
    if cfg.branching is BranchRule.UNCERTAINTY:
        t_b = uncertainty_branch_times(
            max_sigma(cand.covs[sel]), agent_mask, t_s, horizon, cfg.beta, cfg.check_stride_steps
        )
    elif cfg.branching is BranchRule.FIXED:
        t_b = fixed_branch_times(t_s, horizon, cfg.branch_interval_steps)
    else:
        t_b = no_branch_times(t_s, horizon)
    wants_branch = t_b < horizon
    at_bound = depth + 1 >= cfg.max_depth
    branch = wants_branch & ~at_bound
    if cfg.max_branch_nodes is not None and int(branch.sum()) > cfg.max_branch_nodes:
        cand_b = np.flatnonzero(branch)  # compute budget: only the most probable branch
        order = cand_b[np.argsort(-weight[cand_b], kind="stable")]
        branch[order[cfg.max_branch_nodes :]] = False
        counts["capped"] += len(order) - cfg.max_branch_nodes
    drop = wants_branch & at_bound & cfg.abandon_at_max_depth
    return t_b, branch, drop


def _next_frontier(frontier: _Frontier, cand: _Candidates, sel: np.ndarray, weight: np.ndarray, series: np.ndarray,
                   t_s: np.ndarray, t_b: np.ndarray, nb: np.ndarray, node: np.ndarray) -> _Frontier:
    """The branch nodes ``nb`` (indices into the survivors ``sel``, stored as ``node``) as the next frontier:
    their path means written up to the branch time, the state at it and the angle change so far."""
    src = sel[nb]
    par = cand.parent[src]
    rel_tb = t_b[nb] - t_s[nb]  # steps of the branch node's span
    path = frontier.path[par].copy()
    steps = np.arange(cand.means.shape[2])
    tgt = t_s[nb][:, None] + steps[None, :]  # absolute step - 1
    write = steps[None, :] < rel_tb[:, None]
    m_i, s_i = np.nonzero(write)
    path[m_i, :, tgt[m_i, s_i]] = cand.means[src[m_i], :, s_i]
    return _Frontier(
        node=node,
        t0=t_b[nb],
        weight=weight[nb],
        current_xy=cand.means[src, :, rel_tb - 1],
        path=path,
        cov0=cand.covs[src, :, rel_tb - 1],
        angle0=frontier.angle0[par] + series[nb, :, rel_tb - 1],
    )


def _finish(store: NodeStore, abandoned_pool: list[tuple[np.ndarray, ...]], root_pose: np.ndarray,
            agent_mask: np.ndarray, track_index: np.ndarray, origin0: np.ndarray, cfg: TreeConfig,
            counts: dict[str, int]) -> ScenarioTree:
    """The tree of the stored nodes on a path to an end node (step 6 of the module docstring). When no
    scenario ended (all reached ``max_depth`` still branching) the abandoned nodes are kept as end nodes
    truncated to the horizon, with a warning."""
    horizon = cfg.horizon_steps
    tree_arrays = store.finish(horizon)
    is_end = (tree_arrays["t_end"] == horizon) & (np.arange(len(tree_arrays["t_end"])) > 0)
    if not is_end.any() and abandoned_pool:
        logger.warning(
            "%s: every scenario reached max_depth=%d still branching; keeping %d abandoned nodes as end "
            "nodes truncated to the horizon", cfg.name, cfg.max_depth, sum(len(p[0]) for p in abandoned_pool),
        )
        for parent, t_s, w, mode, means, covs in abandoned_pool:
            store.add(parent=parent, depth=cfg.max_depth, t_start=t_s, t_end=np.full(len(t_s), horizon),
                      weight=w, mode=mode, means=means[:, :, : horizon - int(t_s.min())],
                      covs=covs[:, :, : horizon - int(t_s.min())])
        counts["abandoned"] = 0
        tree_arrays = store.finish(horizon)
        is_end = (tree_arrays["t_end"] == horizon) & (np.arange(len(tree_arrays["t_end"])) > 0)
    return assemble_tree(tree_arrays, is_end, root_pose, agent_mask, track_index, origin0, cfg)


def history_steps_to_build(predictor: Predictor, root_steps: int) -> int:
    """History steps of the pseudo-observations fed to ``predictor``: the ``history_read_steps`` it declares
    plus one (so that velocities derived from position differences see the step before the first read
    one, as in the whole window), at most the root history's ``root_steps``; all of them when it
    declares none. The steps it reads are the same as in the whole window."""
    declared = getattr(predictor, "history_read_steps", None)
    if declared is None:
        return root_steps
    try:
        read = operator.index(declared)  # ints and integer scalars (numpy, torch)
    except TypeError:
        read = 0
    if isinstance(declared, bool) or read < 1:
        raise ValueError(f"predictor.history_read_steps must be a positive int or None, got {declared!r}")
    return min(root_steps, read + 1)


def _predict_frontier(
    predictor: Predictor,
    root: RootObservation,
    frontier: _Frontier,
    cfg: TreeConfig,
    origin0: np.ndarray,
    device: torch.device,
    depth: int,
) -> tuple[_Candidates, int, float]:
    """Predict all frontier nodes (chunked) and return their candidate children in the root frame."""
    m = frontier.size
    horizon = cfg.horizon_steps
    steps = int((horizon - frontier.t0).max())
    history_steps = history_steps_to_build(predictor, root.history.num_steps)
    means_parts, covs_parts, prob_parts = [], [], []
    calls, t_net = 0, 0.0
    for lo in range(0, m, cfg.chunk_size):
        hi = min(m, lo + cfg.chunk_size)
        if depth == 0:
            inputs = root.inputs
        else:
            history = pseudo_history(root.history, origin0, frontier.t0[lo:hi], frontier.path[lo:hi], cfg,
                                     num_steps=history_steps)
            if history_steps == root.history.num_steps:  # the builder's own window, as for the root's inputs
                inputs = root.builder(history)
            else:
                inputs = root.builder(history, num_steps=history_steps)
            if inputs.batch_size != hi - lo or inputs.num_agents != root.inputs.num_agents:
                raise ValueError(
                    f"observation builder returned {inputs.batch_size} scenes x {inputs.num_agents} agents, "
                    f"expected {hi - lo} x {root.inputs.num_agents}"
                )
        inputs_dev = inputs.to(device)
        t0 = time.perf_counter()
        with torch.inference_mode():
            out = predictor(inputs_dev, use_route=cfg.use_route, num_steps=steps)
            if device.type == "cuda":
                torch.cuda.synchronize(device)
            t_net += time.perf_counter() - t0
            calls += 1
            if out.means.shape[3] < steps:
                raise ValueError(
                    f"tree.horizon_steps={horizon}: the predictor gives only {out.means.shape[3]} steps, "
                    f"{steps} are needed"
                )
            # local frame of each agent of scene b -> root frame, in one rotation + translation
            pose = _agent_pose_in_root(
                inputs.agent_pose.detach().cpu().double().numpy(), inputs.origin.detach().cpu().double().numpy(), origin0
            )
            means, covs = _rigid_transform(out.means[..., :steps, :], out.covs[..., :steps, :, :], pose)
            probs = out.probs.double().cpu().numpy()
        means_parts.append(means)
        covs_parts.append(covs)
        prob_parts.append(probs)
    # (one chunk, the usual case, is used as it is: the arrays are this function's own)
    means, covs, probs = (parts[0] if len(parts) == 1 else np.concatenate(parts)
                          for parts in (means_parts, covs_parts, prob_parts))  # [M, K, A, S, 2] / [M, K]
    if cfg.accumulate_covariance:
        covs += frontier.cov0[:, None, :, None]
    k = means.shape[1]
    parent = np.repeat(np.arange(m), k)
    cand = _Candidates(
        parent=parent,
        mode=np.tile(np.arange(k), m),
        weight=frontier.weight[parent] * probs.reshape(-1),
        means=means.reshape(m * k, *means.shape[2:]),
        covs=covs.reshape(m * k, *covs.shape[2:]),
    )
    return cand, calls, t_net


def _agent_pose_in_root(agent_pose: np.ndarray, origins: np.ndarray, origin0: np.ndarray) -> np.ndarray:
    """Agent poses ``[B, A, 3]`` given in each scene frame ``origins [B, 3]`` -> the root frame ``origin0``.

    Composed in float64 (map-frame coordinates can be large).
    """
    dtheta = origins[:, 2] - origin0[2]  # [B]
    c, s = np.cos(dtheta)[:, None], np.sin(dtheta)[:, None]
    c0, s0 = np.cos(origin0[2]), np.sin(origin0[2])
    d = origins[:, :2] - origin0[:2]
    tx = (c0 * d[:, 0] + s0 * d[:, 1])[:, None]
    ty = (-s0 * d[:, 0] + c0 * d[:, 1])[:, None]
    x, y = agent_pose[..., 0], agent_pose[..., 1]
    return np.stack([c * x - s * y + tx, s * x + c * y + ty, agent_pose[..., 2] + dtheta[:, None]], -1)


def _rigid_transform(means: torch.Tensor, covs: torch.Tensor, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Local-frame ``means [B, K, A, S, 2]`` / ``covs [B, K, A, S, 2, 2]`` into the frame where the
    agents' poses are ``pose [B, A, 3]``, as float64 arrays.

    The elementwise 2x2 algebra runs on the predictor's device in the outputs' dtype, a few scenes at
    a time (:data:`TRANSFORM_CHUNK_VALUES` steps per chunk) so that its temporaries stay in cache;
    each chunk is converted into the float64 result as soon as it is done.
    """
    out_means = np.empty(means.shape, dtype=np.float64)
    out_covs = np.empty(covs.shape, dtype=np.float64)
    pose_t = torch.as_tensor(pose, dtype=means.dtype, device=means.device)
    for part in batch_chunks(means.shape[0], means[:1].numel() // 2, TRANSFORM_CHUNK_VALUES):
        dst_means, dst_covs = torch.from_numpy(out_means[part]), torch.from_numpy(out_covs[part])
        if means.device.type == "cpu":  # each entry written (and converted) in place
            _rigid_transform_block(means[part], covs[part], pose_t[part], dst_means, dst_covs)
        else:  # on an accelerator: the chunk's result there, then one copy each to the host
            m = torch.empty(dst_means.shape, dtype=means.dtype, device=means.device)
            c = torch.empty(dst_covs.shape, dtype=means.dtype, device=means.device)
            _rigid_transform_block(means[part], covs[part], pose_t[part], m, c)
            dst_means.copy_(m)
            dst_covs.copy_(c)
    return out_means, out_covs


def _rigid_transform_block(
    means: torch.Tensor, covs: torch.Tensor, pose: torch.Tensor, out_means: torch.Tensor, out_covs: torch.Tensor
) -> None:
    """:func:`_rigid_transform` of a few scenes, in ``means``' dtype and device, each entry written
    (and converted) straight into ``out_means [B, K, A, S, 2]`` / ``out_covs [B, K, A, S, 2, 2]``."""
    p = pose[:, None, :, None]  # [B, 1, A, 1, 3]
    c, s = torch.cos(p[..., 2]), torch.sin(p[..., 2])
    x, y = means[..., 0], means[..., 1]
    out_means[..., 0].copy_(c * x - s * y + p[..., 0])
    out_means[..., 1].copy_(s * x + c * y + p[..., 1])
    a, d = covs[..., 0, 0], covs[..., 1, 1]
    b = 0.5 * (covs[..., 0, 1] + covs[..., 1, 0])
    cc, ss, cs = c * c, s * s, c * s
    out_covs[..., 0, 0].copy_(cc * a - 2 * cs * b + ss * d)
    out_covs[..., 1, 1].copy_(ss * a + 2 * cs * b + cc * d)
    xy = cs * (a - d) + (cc - ss) * b
    out_covs[..., 0, 1].copy_(xy)
    out_covs[..., 1, 0].copy_(xy)
