"""Relative pose embedding (RPE) between the tokens of a scene (SIMPL-style).

``rpe [B, N, N, 5]`` for token ``j`` seen from token ``i`` (``N = A + L``, agents first): cos/sin
of the direction of ``p_j - p_i`` in ``i``'s frame, cos/sin of ``yaw_j - yaw_i``, and the
distance in metres. For coincident tokens (distance below :data:`RPE_MIN_DIST_M`, e.g. the
diagonal) the direction is undefined and encoded as (0, 0). Pairs with a padding token are 0.
"""

from __future__ import annotations

from typing import Final

import numpy as np
import torch

from mind.data.batch import RPE_DIM
from mind.utils.chunks import batch_chunks

#: Tokens closer than this (metres) have no defined relative direction in the RPE.
RPE_MIN_DIST_M: Final[float] = 1e-6
#: Token pairs per chunk of scenes (a few scenes at a time stay in cache).
_RPE_CHUNK_PAIRS: Final[int] = 32768


def _rpe_block(pose: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """RPE of a few scenes, float64 math, float32 result (see :func:`relative_pose_encoding`)."""
    x, y = pose[..., 0], pose[..., 1]
    c, s = np.cos(pose[..., 2]), np.sin(pose[..., 2])
    dx = x[:, None, :] - x[:, :, None]  # [b, i, j] = x_j - x_i
    dy = y[:, None, :] - y[:, :, None]
    ci, si = c[:, :, None], s[:, :, None]
    cj, sj = c[:, None, :], s[:, None, :]
    dist = np.sqrt(dx * dx + dy * dy)
    pair = mask[:, :, None] & mask[:, None, :]
    inv = np.divide(1.0, dist, out=np.zeros_like(dist), where=pair & (dist > RPE_MIN_DIST_M))
    return np.stack(
        [(ci * dx + si * dy) * inv, (ci * dy - si * dx) * inv, (ci * cj + si * sj) * pair, (ci * sj - si * cj) * pair, dist * pair],
        axis=-1,
        dtype=np.float32,
    )


def relative_pose_encoding(pose: np.ndarray | torch.Tensor, mask: np.ndarray | torch.Tensor) -> np.ndarray | torch.Tensor:
    """SIMPL-style RPE between all tokens (CPU; numpy or torch in, same kind out).

    Args:
        pose: ``[B, N, 3]`` token (x, y, yaw) in a common frame (m, rad); computed in float64.
        mask: bool ``[B, N]`` real tokens.
    Returns:
        float32 ``[B, N, N, RPE_DIM]``; entry ``[b, i, j]`` describes token ``j`` from token ``i``:
        (cos a1, sin a1, cos a2, sin a2, distance) with ``a1`` the direction of ``p_j - p_i`` in
        ``i``'s frame and ``a2 = yaw_j - yaw_i``. Zero where either token is padding;
        (cos a1, sin a1) = 0 for coincident tokens.
    """
    is_torch = isinstance(pose, torch.Tensor)
    p = pose.detach().cpu().numpy() if is_torch else np.asarray(pose)
    m = mask.detach().cpu().numpy() if isinstance(mask, torch.Tensor) else np.asarray(mask)
    p = p.astype(np.float64, copy=False)
    b, n = p.shape[:2]
    out = np.empty((b, n, n, RPE_DIM), dtype=np.float32)
    for part in batch_chunks(b, n * n, _RPE_CHUNK_PAIRS):  # a few scenes at a time stay in cache
        out[part] = _rpe_block(p[part], m[part].astype(bool))
    return torch.from_numpy(out) if is_torch else out
