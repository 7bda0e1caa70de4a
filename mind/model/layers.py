"""Building blocks of the scene predictor (SIMPL-style encoder, paper §VI-A).

- :class:`MLP`: Linear-LayerNorm-GELU stacks.
- :class:`AgentHistoryEncoder`: 1-D convolutional residual blocks over time with a feature
  pyramid (LaneGCN/SIMPL ``ActorNet``), one feature per agent from its local-frame history.
- :class:`PolylineEncoder`: PointNet-style encoder of a set/sequence of points (lanes, route).
- :class:`SymmetricFusionLayer` / :class:`FusionTransformer`: SIMPL's symmetric fusion
  transformer (SFT). Every ordered token pair (i, j) gets a memory vector built from
  ``[node_i, edge_ij, node_j]``; token i attends over its memories ``m_i*``; edges are
  updated with a residual from the memories in every layer but the last. Optionally each
  token attends to its ``M`` nearest real tokens only (:func:`nearest_neighbors`; a CPU
  budget option, ``0`` = full attention as in SIMPL); the neighbour set is fixed per scene.

The fusion attention is computed exactly but cheaply: since keys and values are linear
maps of the memory (``k_ij = W_k m_ij``, ``v_ij = W_v m_ij``), the key projection is folded
into the query (``q_i . W_k m_ij = (W_k^T q_i) . m_ij``) and the value projection is applied
after aggregation (``sum_j a_ij W_v m_ij = W_v sum_j a_ij m_ij``). This never materialises
per-pair keys/values, which is what makes a 200-token scene affordable on a CPU.
The key bias is dropped (it is constant over j and cancels in the softmax); the value bias
passes through unchanged because attention weights sum to one.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

_MASK_FILL = -1e9  # finite "minus infinity": an all-masked row softmaxes to uniform, never NaN


class MLP(nn.Module):
    """``num_layers`` Linear layers; LayerNorm + GELU between them (not after the last).

    Input ``[..., in_dim]`` -> output ``[..., out_dim]``.
    """

    def __init__(self, in_dim: int, hidden_dim: int, out_dim: int, num_layers: int = 2) -> None:
        super().__init__()
        if num_layers < 1:
            raise ValueError(f"MLP num_layers must be >= 1, got {num_layers}")
        dims = [in_dim] + [hidden_dim] * (num_layers - 1) + [out_dim]
        layers: list[nn.Module] = []
        for i in range(num_layers):
            layers.append(nn.Linear(dims[i], dims[i + 1]))
            if i < num_layers - 1:
                layers += [nn.LayerNorm(dims[i + 1]), nn.GELU()]
        self.net = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)


class ResidualMLP(nn.Module):
    """Pre-norm residual block ``x + Linear(GELU(Linear(LN(x))))``, ``[..., d] -> [..., d]``."""

    def __init__(self, dim: int, hidden_dim: int, dropout: float = 0.0) -> None:
        super().__init__()
        self.norm = nn.LayerNorm(dim)
        self.fc1 = nn.Linear(dim, hidden_dim)
        self.fc2 = nn.Linear(hidden_dim, dim)
        self.drop = nn.Dropout(dropout)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x + self.drop(self.fc2(F.gelu(self.fc1(self.norm(x)))))


class _Conv1dBlock(nn.Module):
    """Residual block of two 1-D convolutions (kernel 3) with GroupNorm(1) = per-sample norm.

    ``[N, c_in, T] -> [N, c_out, ceil(T / stride)]``.
    """

    def __init__(self, c_in: int, c_out: int, stride: int) -> None:
        super().__init__()
        self.conv1 = nn.Conv1d(c_in, c_out, kernel_size=3, stride=stride, padding=1, bias=False)
        self.norm1 = nn.GroupNorm(1, c_out)
        self.conv2 = nn.Conv1d(c_out, c_out, kernel_size=3, padding=1, bias=False)
        self.norm2 = nn.GroupNorm(1, c_out)
        self.skip: nn.Module = nn.Identity()
        if stride != 1 or c_in != c_out:
            self.skip = nn.Sequential(
                nn.Conv1d(c_in, c_out, kernel_size=1, stride=stride, bias=False), nn.GroupNorm(1, c_out)
            )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out = F.gelu(self.norm1(self.conv1(x)))
        out = self.norm2(self.conv2(out))
        return F.gelu(out + self.skip(x))


class AgentHistoryEncoder(nn.Module):
    """1-D conv residual blocks over time with a top-down feature pyramid (SIMPL ``ActorNet``).

    Scales ``i = 0..S-1`` have ``channels[i]`` channels and stride 1 then 2 (time halves at
    every scale). Each scale is projected to ``out_dim`` by a 1x1 conv; coarse scales are
    upsampled and summed into finer ones; the feature at the last (current) time step is the
    agent's token.

    Args:
        in_dim: input features per step (``AGENT_FEAT_DIM``).
        channels: channel count per pyramid scale.
        out_dim: token size ``D``.
        blocks_per_scale: residual blocks per scale.
    Input ``[N, T, in_dim]`` -> ``[N, out_dim]``.
    """

    def __init__(
        self, in_dim: int, channels: tuple[int, ...], out_dim: int, blocks_per_scale: int = 2
    ) -> None:
        super().__init__()
        if not channels:
            raise ValueError("AgentHistoryEncoder channels must not be empty")
        self.groups = nn.ModuleList()
        c_prev = in_dim
        for i, c in enumerate(channels):
            blocks = [_Conv1dBlock(c_prev, c, stride=1 if i == 0 else 2)]
            blocks += [_Conv1dBlock(c, c, stride=1) for _ in range(blocks_per_scale - 1)]
            self.groups.append(nn.Sequential(*blocks))
            c_prev = c
        self.lateral = nn.ModuleList(
            [nn.Sequential(nn.Conv1d(c, out_dim, 1, bias=False), nn.GroupNorm(1, out_dim)) for c in channels]
        )
        self.output = _Conv1dBlock(out_dim, out_dim, stride=1)

    def forward(self, hist: torch.Tensor) -> torch.Tensor:
        x = hist.transpose(1, 2)  # [N, C, T]
        feats = []
        for group in self.groups:
            x = group(x)
            feats.append(x)
        out = self.lateral[-1](feats[-1])
        for i in range(len(feats) - 2, -1, -1):  # top-down over pyramid scales (not over agents)
            out = F.interpolate(out, size=feats[i].shape[-1], mode="linear", align_corners=False)
            out = out + self.lateral[i](feats[i])
        out = self.output(out)
        return out[..., -1]


class PolylineEncoder(nn.Module):
    """PointNet-style encoder: per-point MLP, max-pool, concat pooled to each point, MLP, max-pool.

    Args:
        point_dim: features per point.
        out_dim: output size ``D``.
        hidden_dim: width of the point MLPs.
        attr_dim: optional per-polyline attributes concatenated before the output MLP (0: none).
    Input points ``[..., P, point_dim]``, point mask ``[..., P]`` (optional), attrs
    ``[..., attr_dim]`` -> ``[..., out_dim]``.
    """

    def __init__(self, point_dim: int, out_dim: int, hidden_dim: int, attr_dim: int = 0) -> None:
        super().__init__()
        self.point_mlp = MLP(point_dim, hidden_dim, hidden_dim, num_layers=2)
        self.point_mlp2 = MLP(2 * hidden_dim, hidden_dim, hidden_dim, num_layers=2)
        self.attr_dim = attr_dim
        self.out = MLP(hidden_dim + attr_dim, out_dim, out_dim, num_layers=2)

    @staticmethod
    def _masked_max(x: torch.Tensor, mask: torch.Tensor | None) -> torch.Tensor:
        if mask is None:
            return x.max(dim=-2).values
        x = x.masked_fill(~mask[..., None], _MASK_FILL)
        pooled = x.max(dim=-2).values
        return torch.where(mask.any(-1, keepdim=True), pooled, torch.zeros_like(pooled))

    def forward(
        self, points: torch.Tensor, mask: torch.Tensor | None = None, attrs: torch.Tensor | None = None
    ) -> torch.Tensor:
        h = self.point_mlp(points)  # [..., P, H]
        pooled = self._masked_max(h, mask)
        h = self.point_mlp2(torch.cat([h, pooled[..., None, :].expand_as(h)], dim=-1))
        pooled = self._masked_max(h, mask)
        if self.attr_dim:
            if attrs is None:
                raise ValueError(f"PolylineEncoder built with attr_dim={self.attr_dim} needs attrs")
            pooled = torch.cat([pooled, attrs], dim=-1)
        return self.out(pooled)


class SymmetricFusionLayer(nn.Module):
    """One SFT layer over ``N`` tokens with pairwise edge features.

    Args:
        d_model: token size ``D``.
        d_edge: edge size ``E``.
        num_heads: attention heads (``D`` must be divisible).
        d_ffn: feed-forward width.
        dropout: dropout on attention output and FFN.
        update_edge: whether this layer updates the edges (off for the last layer).

    Forward:
        node ``[B, N, D]``; edge ``[B, N, M, E]`` (edge ``ij`` = token j seen from token i);
        key_mask bool ``[B, N]`` (True = real token); neighbors: ``None`` for full attention
        (``M = N``) or int64 ``[B, N, M]`` token indices of each token's keys; num_queries:
        ``Q`` to update only the first ``Q`` tokens (all ``N`` stay keys), ``None`` for all;
        num_edge_rows: ``R`` to return the updated edges of the first ``R`` query tokens only (the
        rows the next layer reads), ``None`` for all -> (node ``[B, Q, D]``, edge ``[B, R, M, E]``).
    """

    def __init__(
        self,
        d_model: int,
        d_edge: int,
        num_heads: int,
        d_ffn: int,
        dropout: float = 0.0,
        update_edge: bool = True,
    ) -> None:
        super().__init__()
        if d_model % num_heads != 0:
            raise ValueError(f"d_model={d_model} must be divisible by num_heads={num_heads}")
        self.d_model, self.num_heads, self.head_dim = d_model, num_heads, d_model // num_heads
        self.update_edge = update_edge
        # memory m_ij = GELU(LN(W_i x_i + W_e e_ij + W_j x_j + b)) == Linear on [x_i, e_ij, x_j]
        self.mem_src = nn.Linear(d_model, d_model)
        self.mem_edge = nn.Linear(d_edge, d_model, bias=False)
        self.mem_tgt = nn.Linear(d_model, d_model, bias=False)
        self.mem_norm = nn.LayerNorm(d_model)
        self.q_proj = nn.Linear(d_model, d_model)
        self.k_weight = nn.Parameter(torch.empty(d_model, d_model))
        self.v_proj = nn.Linear(d_model, d_model)
        self.out_proj = nn.Linear(d_model, d_model)
        nn.init.xavier_uniform_(self.k_weight)
        self.norm1 = nn.LayerNorm(d_model)
        self.ffn = nn.Sequential(
            nn.Linear(d_model, d_ffn), nn.GELU(), nn.Dropout(dropout), nn.Linear(d_ffn, d_model)
        )
        self.norm2 = nn.LayerNorm(d_model)
        self.drop = nn.Dropout(dropout)
        if update_edge:
            self.edge_proj = nn.Sequential(nn.Linear(d_model, d_edge), nn.LayerNorm(d_edge), nn.GELU())
            self.edge_norm = nn.LayerNorm(d_edge)

    def forward(
        self,
        node: torch.Tensor,
        edge: torch.Tensor,
        key_mask: torch.Tensor,
        neighbors: torch.Tensor | None = None,
        num_queries: int | None = None,
        num_edge_rows: int | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        tgt = self.mem_tgt(node)  # every token is a key
        if num_queries is not None:  # only the first tokens are updated (their rows of edge / neighbors)
            node, edge = node[:, :num_queries], edge[:, :num_queries]
            neighbors = None if neighbors is None else neighbors[:, :num_queries]
        b, n, d = node.shape
        h, dh = self.num_heads, self.head_dim
        if neighbors is None:
            tgt_j, mask_j = tgt[:, None], key_mask[:, None, :]  # [B, 1, N, D], [B, 1, N]
        else:
            tgt_j, mask_j = gather_neighbors(tgt, neighbors), gather_neighbors(key_mask, neighbors)
        memory = self.mem_edge(edge).add_(self.mem_src(node)[:, :, None]).add_(tgt_j)  # in place: no copies
        memory = F.gelu(self.mem_norm(memory))  # [B, N(i), M(j), D]
        q = self.q_proj(node).view(b, n, h, dh) / math.sqrt(dh)
        q_mem = torch.einsum("bnhc,hcd->bnhd", q, self.k_weight.view(h, dh, d))  # [B, N, H, D]
        scores = q_mem @ memory.transpose(-1, -2)  # [B, N(i), H, M(j)]
        scores = scores.masked_fill(~mask_j[:, :, None, :].expand_as(scores), _MASK_FILL)
        attn = torch.softmax(scores, dim=-1)
        agg = attn @ memory  # [B, N, H, D]
        w_v = self.v_proj.weight.view(h, dh, d)
        values = torch.einsum("bnhd,hcd->bnhc", agg, w_v).reshape(b, n, d) + self.v_proj.bias
        node = self.norm1(node + self.drop(self.out_proj(values)))
        node = self.norm2(node + self.drop(self.ffn(node)))
        if self.update_edge:
            if num_edge_rows is not None:  # only these rows' edges are read after this layer
                edge, memory = edge[:, :num_edge_rows], memory[:, :num_edge_rows]
            edge = self.edge_norm(edge + self.edge_proj(memory))
        return node, edge


def gather_neighbors(x: torch.Tensor, neighbors: torch.Tensor) -> torch.Tensor:
    """Per-token neighbour features: ``x [B, N, ...]``, ``neighbors [B, N, M]`` -> ``[B, N, M, ...]``.

    Feature rows are copied whole by one ``index_select`` over the flattened batch (several times
    faster on CPU than an element-wise ``gather`` with an expanded index; the same values)."""
    b, n, m = neighbors.shape
    if x.dim() == 2:  # one value per token (masks): a plain gather
        return x.gather(1, neighbors.reshape(b, n * m)).view(b, n, m)
    rows = neighbors + (torch.arange(b, device=neighbors.device) * x.shape[1]).view(b, 1, 1)
    return x.reshape(b * x.shape[1], *x.shape[2:]).index_select(0, rows.reshape(-1)).view(b, n, m, *x.shape[2:])


def gather_pairs(x: torch.Tensor, neighbors: torch.Tensor) -> torch.Tensor:
    """Pair features of each token's neighbours: ``x [B, N, N, C]``, ``neighbors [B, N, M]`` ->
    ``[B, N, M, C]`` (entry ``[b, i, k]`` is ``x[b, i, neighbors[b, i, k]]``), rows copied by one
    ``index_select`` as in :func:`gather_neighbors`."""
    b, n, m = neighbors.shape
    rows = neighbors + (torch.arange(b * n, device=neighbors.device) * x.shape[2]).view(b, n, 1)
    return x.reshape(b * n * x.shape[2], *x.shape[3:]).index_select(0, rows.reshape(-1)).view(b, n, m, *x.shape[3:])


def nearest_neighbors(distance: torch.Tensor, key_mask: torch.Tensor, num_neighbors: int) -> torch.Tensor | None:
    """Indices of the ``num_neighbors`` closest real tokens of every token.

    Args:
        distance: ``[B, N, N]`` (m) token-pair distances.
        key_mask: bool ``[B, N]``.
        num_neighbors: ``M``; 0 or ``>= N`` means all tokens (returns ``None``).
    Returns:
        int64 ``[B, N, M]`` or ``None`` for full attention. Padding tokens sort last (and stay
        masked); ties break by index, so the result is deterministic.
    """
    n = distance.shape[-1]
    if num_neighbors <= 0 or num_neighbors >= n:
        return None
    dist = distance.masked_fill(~key_mask[:, None, :], float("inf"))
    return torch.topk(dist, num_neighbors, dim=-1, largest=False, sorted=True).indices


class FusionTransformer(nn.Module):
    """Stack of :class:`SymmetricFusionLayer`; the last layer does not update edges.

    Forward: node ``[B, N, D]``, edge ``[B, N, M, E]``, key_mask ``[B, N]``, neighbors (optional
    int64 ``[B, N, M]``, see :func:`nearest_neighbors`), num_outputs (optional ``Q``) -> node
    ``[B, Q, D]``: the first ``Q`` tokens (all ``N`` when ``None``). The last layer updates only
    those, with every token as a key, and the layer before it updates only their rows of the
    edges, so asking for the agent tokens alone skips the map tokens' last update and their last
    edge update, which nothing reads.
    """

    def __init__(
        self, d_model: int, d_edge: int, num_heads: int, num_layers: int, d_ffn: int, dropout: float
    ) -> None:
        super().__init__()
        self.layers = nn.ModuleList(
            [
                SymmetricFusionLayer(
                    d_model, d_edge, num_heads, d_ffn, dropout, update_edge=i < num_layers - 1
                )
                for i in range(num_layers)
            ]
        )

    def forward(
        self,
        node: torch.Tensor,
        edge: torch.Tensor,
        key_mask: torch.Tensor,
        neighbors: torch.Tensor | None = None,
        num_outputs: int | None = None,
    ) -> torch.Tensor:
        last = len(self.layers) - 1
        for i, layer in enumerate(self.layers):
            node, edge = layer(node, edge, key_mask, neighbors, num_queries=num_outputs if i == last else None,
                               num_edge_rows=num_outputs if i == last - 1 else None)
        return node if num_outputs is None else node[:, :num_outputs]  # (a no-op unless there are no layers)
