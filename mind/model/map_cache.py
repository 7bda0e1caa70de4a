"""Map-token encodings kept across network calls: the map does not move.

A map token's points and attributes are stored in the token's own frame, so its encoding
(:meth:`~mind.model.network.ScenePredictor.encode_lanes`) is the same in every scene that holds
it: in every pseudo-observation of an AIME depth and in every planning cycle of an episode, only
the scene frame and the token order change. :class:`CachedMapPredictor` wraps a network for
inference, encodes each distinct token once and reuses its encoding for as long as the weights
stay the same; its predictions equal the plain forward's to float tolerance
(``tests/model/test_map_cache.py``).
"""

from __future__ import annotations

from collections.abc import Iterator

import torch

from mind.data.batch import SceneInputs
from mind.model.network import ScenePredictor
from mind.model.outputs import JointPrediction


class CachedMapPredictor:
    """A :class:`~mind.model.network.ScenePredictor` whose map-token encodings persist across calls.

    Tokens are matched by content (a float64 random projection of the token's raw points and
    attributes, then an exact comparison of the stored token with the new one); a call whose tokens
    collide with different stored ones is encoded without the cache, so the cache never changes a
    prediction. The stored encodings are dropped when any weight of the network changes (an
    optimiser step or a ``load_state_dict``), when the input dtype or device changes, and when more
    than ``max_tokens`` distinct tokens have been stored. Under autograd (training) every call takes
    the plain path.

    Args:
        net: the network (eval mode).
        max_tokens: most distinct map tokens kept (one map's tokens are a few thousand at most).

    Call: ``(inputs, use_route=True) -> JointPrediction``, as the network (the
    :class:`~mind.tree.builder.Predictor` contract).
    """

    def __init__(self, net: ScenePredictor, max_tokens: int = 20_000) -> None:
        if not isinstance(net, ScenePredictor):
            raise TypeError(f"CachedMapPredictor wraps a ScenePredictor, got {type(net).__name__}")
        if max_tokens < 1:
            raise ValueError(f"max_tokens must be >= 1, got {max_tokens}")
        self.net = net
        self.max_tokens = int(max_tokens)
        self.hits = 0
        self.misses = 0
        self._index: dict[float, int] = {}
        self._raw: torch.Tensor | None = None  # [S, C] stored token contents
        self._feat: torch.Tensor | None = None  # [S, D] their encodings
        self._proj: torch.Tensor | None = None
        self._stamp: tuple = ()

    # -- the Predictor contract ---------------------------------------------------------------
    def __call__(self, inputs: SceneInputs, use_route: bool = True) -> JointPrediction:
        if torch.is_grad_enabled():
            return self.net(inputs, use_route=use_route)
        return self.net(inputs, use_route=use_route, lane_features=self.lane_features(inputs))

    def parameters(self) -> Iterator[torch.nn.Parameter]:
        """The wrapped network's parameters (its device is the predictor's device)."""
        return self.net.parameters()

    def clear(self) -> None:
        """Drop every stored encoding."""
        self._index, self._raw, self._feat = {}, None, None

    # -- the cache ------------------------------------------------------------------------------
    def lane_features(self, inputs: SceneInputs) -> torch.Tensor:
        """:meth:`ScenePredictor.encode_lanes` of ``inputs``' map tokens, ``[B, L, D]``, from the cache
        where it holds them (the rest are encoded in one call and stored)."""
        b, n_lanes, p, c = inputs.lane_points.shape
        rows = torch.cat([inputs.lane_points.reshape(b * n_lanes, p * c), inputs.lane_attr.reshape(b * n_lanes, -1)], -1)
        if rows.shape[0] == 0:
            return self.net.encode_lanes(inputs.lane_points, inputs.lane_attr)
        self._check_stamp(rows)
        if self._proj is None or self._proj.shape[0] != rows.shape[1] or self._proj.device != rows.device:
            gen = torch.Generator().manual_seed(0)
            self._proj = torch.randn(rows.shape[1], generator=gen, dtype=torch.float64).to(rows.device)
            self.clear()
        keys = (rows.double() * self._proj).sum(-1)  # [R]; row by row, so a token's key is the same at any position
        unique, inverse = torch.unique(keys, return_inverse=True)
        slots = [self._index.get(k, -1) for k in unique.tolist()]
        slot = torch.tensor(slots, dtype=torch.int64, device=rows.device)
        first = torch.full((len(unique),), rows.shape[0], dtype=torch.int64, device=rows.device)
        first = first.scatter_reduce(0, inverse, torch.arange(rows.shape[0], device=rows.device), reduce="amin")
        new = slot < 0
        if bool(new.any()):
            if self._raw is not None and self._raw.shape[0] + int(new.sum()) > self.max_tokens:
                self.clear()
                slot = torch.full_like(slot, -1)
                new = torch.ones_like(new)
            fresh = rows[first[new]]
            feat = self.net.encode_lanes(fresh[:, : p * c].view(-1, p, c)[None], fresh[:, p * c:][None])[0]
            start = 0 if self._raw is None else self._raw.shape[0]
            self._raw = fresh if self._raw is None else torch.cat([self._raw, fresh])
            self._feat = feat if self._feat is None else torch.cat([self._feat, feat])
            ids = torch.arange(start, start + len(fresh), device=rows.device)
            slot = slot.masked_scatter(new, ids)
            for k, i in zip(unique[new].tolist(), ids.tolist()):
                self._index[k] = i
        self.misses += int(new.sum())
        self.hits += int((~new).sum())
        per_row = slot[inverse]
        if not bool((self._raw[per_row] == rows).all()):  # a projection collision: never guess
            return self.net.encode_lanes(inputs.lane_points, inputs.lane_attr)
        return self._feat[per_row].view(b, n_lanes, -1)

    def _check_stamp(self, rows: torch.Tensor) -> None:
        stamp = (rows.dtype, rows.device, tuple(p._version for p in self.net.parameters()),
                 tuple(id(p) for p in self.net.parameters()))
        if stamp != self._stamp:
            self.clear()
            self._stamp = stamp
