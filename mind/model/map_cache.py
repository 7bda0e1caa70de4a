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

import torch
from torch import nn

from mind.data.batch import SceneInputs
from mind.model.network import ScenePredictor
from mind.model.outputs import JointPrediction
from mind.utils.rows import group_rows


class CachedMapPredictor(nn.Module):
    """A :class:`~mind.model.network.ScenePredictor` whose map-token encodings persist across calls.

    Tokens are matched by content: an exact integer key of each token's raw float32 bits
    (:func:`mind.utils.rows.group_rows`, the same at any position and on any device), then a bitwise
    comparison of the stored token with the new one; a call
    whose tokens collide with different stored ones is encoded without the cache, so the cache
    never changes a prediction. The stored encodings are dropped when a weight of the map encoder
    (``net.lane_encoder``, the only weights they depend on) changes through autograd-visible in-place
    ops or is replaced, or the encoder itself is (an optimiser step,
    ``load_state_dict``, ``param.data = ...``), and when the input dtype or device changes; a
    write through ``param.data.<op>_()`` is invisible to that check, so call :meth:`clear` after
    one. Under autograd (training) or autocast every call takes the plain path. A network compiled
    in place (``load_predictor(compile=True)``) is cached too; its forward with precomputed map
    features is its own compiled shape family.

    Args:
        net: the network (eval mode).
        max_tokens: most distinct map tokens kept (one map's tokens are a few thousand at most);
            tokens beyond it are encoded per call.

    Call: ``(inputs, use_route=True, num_steps=None) -> JointPrediction``, as the network (the
    :class:`~mind.tree.builder.Predictor` contract). ``hits`` / ``misses`` count distinct tokens
    per call found in / added to the cache.
    """

    def __init__(self, net: ScenePredictor, max_tokens: int = 20_000) -> None:
        super().__init__()
        if not isinstance(net, ScenePredictor):
            raise TypeError(f"CachedMapPredictor wraps a ScenePredictor, got {type(net).__name__}")
        if max_tokens < 1:
            raise ValueError(f"max_tokens must be >= 1, got {max_tokens}")
        self.net = net
        self.max_tokens = int(max_tokens)
        self.hits = 0
        self.misses = 0
        self._index: dict[int, int] = {}
        self._bits: torch.Tensor | None = None  # [S, C] int32 bits of the stored tokens
        self._feat: torch.Tensor | None = None  # [S, D] their encodings
        self._columns = -1  # values per token of the stored keys
        self._stamp: tuple = ()

    # -- the Predictor contract ---------------------------------------------------------------
    @property
    def history_read_steps(self) -> int | None:
        return self.net.history_read_steps

    def forward(self, inputs: SceneInputs, use_route: bool = True, num_steps: int | None = None) -> JointPrediction:
        if torch.is_grad_enabled() or torch.is_autocast_enabled(inputs.lane_points.device.type):
            return self.net(inputs, use_route=use_route, num_steps=num_steps)
        return self.net(inputs, use_route=use_route, lane_features=self.lane_features(inputs), num_steps=num_steps)

    def clear(self) -> None:
        """Drop every stored encoding."""
        self._index, self._bits, self._feat = {}, None, None

    # -- the cache ------------------------------------------------------------------------------
    def lane_features(self, inputs: SceneInputs) -> torch.Tensor:
        """:meth:`ScenePredictor.encode_lanes` of ``inputs``' map tokens, ``[B, L, D]``, from the cache
        where it holds them (the rest are encoded in one call and stored)."""
        b, n_lanes, p, c = inputs.lane_points.shape
        if b * n_lanes == 0:
            return self.net.encode_lanes(inputs.lane_points, inputs.lane_attr)
        rows = torch.cat([inputs.lane_points.reshape(b * n_lanes, p * c), inputs.lane_attr.reshape(b * n_lanes, -1)], -1)
        if rows.dtype != torch.float32:  # keys are over float32 bits
            return self.net.encode_lanes(inputs.lane_points, inputs.lane_attr)
        self._check_stamp(rows)
        bits = rows.contiguous().view(torch.int32)
        if self._columns != bits.shape[1]:  # keys of another token width: the stored ones do not compare
            self._columns = bits.shape[1]
            self.clear()
        unique, first, inverse = group_rows(bits)  # distinct int64 keys (exact in any order), their rows
        slot = torch.tensor([self._index.get(k, -1) for k in unique.tolist()], dtype=torch.int64, device=rows.device)
        new = slot < 0
        n_new = int(new.sum())
        stored = 0 if self._bits is None else self._bits.shape[0]
        if n_new and stored + n_new > self.max_tokens:
            self.clear()
            slot, new, n_new, stored = torch.full_like(slot, -1), torch.ones_like(new), len(unique), 0
            if n_new > self.max_tokens:  # more distinct tokens in one call than the cache holds
                return self.net.encode_lanes(inputs.lane_points, inputs.lane_attr)
        if n_new:
            fresh = rows[first[new]]
            feat = self.net.encode_lanes(fresh[:, : p * c].view(1, n_new, p, c), fresh[:, p * c:][None])[0]
            self._bits = bits[first[new]] if self._bits is None else torch.cat([self._bits, bits[first[new]]])
            self._feat = feat if self._feat is None else torch.cat([self._feat, feat])
            ids = torch.arange(stored, stored + n_new, device=rows.device)
            slot = slot.masked_scatter(new, ids)
            self._index.update(zip(unique[new].tolist(), ids.tolist()))
        per_row = slot[inverse]
        if not bool((self._bits[per_row] == bits).all()):  # a key collision: never guess
            return self.net.encode_lanes(inputs.lane_points, inputs.lane_attr)
        self.misses += n_new
        self.hits += len(unique) - n_new
        return self._feat[per_row].view(b, n_lanes, -1)

    def _check_stamp(self, rows: torch.Tensor) -> None:
        # the stored encodings are encode_lanes' outputs: only the map encoder's weights (and the buffer
        # lane_scale, fixed by the config) make them, so only those are watched (walking every
        # parameter of the network cost more than a small network's map encoding)
        encoder = self.net.lane_encoder
        params = list(encoder.parameters())
        stamp = (rows.device, id(encoder), tuple(p._version for p in params), tuple(p.data_ptr() for p in params),
                 tuple(id(p) for p in params))
        if stamp != self._stamp:
            self.clear()
            self._stamp = stamp
