"""Exact de-duplication of float32 rows by integer keys of their bits.

``torch.unique(x, dim=0)`` sorts rows lexicographically element by element, which on CPU costs
tens of milliseconds for a few thousand map tokens. Here each row gets an int64 key, the sum of
its raw float32 bits weighted by fixed random coefficients small enough for the sum never to
overflow (so the key is exact and the same in any order, on any device); ``torch.unique`` of the
1-D keys then groups the rows, and a bitwise comparison of every row with its group's first row
rules out a key collision, so a result is never a guess.
"""

from __future__ import annotations

import functools
import math

import torch


@functools.cache
def _coefficients(num_columns: int) -> torch.Tensor:
    top = 2 ** (62 - 31 - math.ceil(math.log2(num_columns + 1)))  # |sum| < 2^62: no int64 overflow
    return torch.randint(1, top, (num_columns,), generator=torch.Generator().manual_seed(0), dtype=torch.int64)


def row_keys(bits: torch.Tensor) -> torch.Tensor:
    """int64 ``[R]`` keys of the int32 bit patterns ``bits [R, C]`` (``rows.view(torch.int32)``): equal
    rows have equal keys; different rows share one rarely (callers compare the bits)."""
    if bits.dtype != torch.int32 or bits.dim() != 2:
        raise ValueError(f"row_keys expects int32 [R, C] bits, got {bits.dtype} {tuple(bits.shape)}")
    return (bits.long() * _coefficients(bits.shape[1]).to(bits.device)).sum(-1)


def group_rows(bits: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Rows of ``bits [R, C]`` (int32) grouped by :func:`row_keys`: ``(keys, first, inverse)``, the
    int64 ``[U]`` distinct keys (sorted), the index of each one's first row and the int64 ``[R]`` group
    of every row. Rows of one group are equal unless their key collides (callers compare the bits)."""
    keys, inverse = torch.unique(row_keys(bits), return_inverse=True)
    order = torch.arange(bits.shape[0], device=bits.device)
    first = torch.full((len(keys),), bits.shape[0], dtype=torch.int64, device=bits.device)
    return keys, first.scatter_reduce(0, inverse, order, reduce="amin"), inverse


def unique_rows(rows: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor] | None:
    """The distinct rows of a float32 ``[R, C]`` tensor, compared by their bits.

    Returns:
        ``(first, inverse)``: int64 ``[U]`` index of each distinct row's first occurrence (in the
        order of their keys) and int64 ``[R]`` the distinct row of every row, so that
        ``rows[first][inverse]`` equals ``rows`` bit for bit; ``None`` when two different rows share
        a key (the caller takes its plain path).
    """
    if rows.dtype != torch.float32 or rows.dim() != 2:
        raise ValueError(f"unique_rows expects a float32 [R, C] tensor, got {rows.dtype} {tuple(rows.shape)}")
    bits = rows.contiguous().view(torch.int32)
    _, first, inverse = group_rows(bits)
    if not bool((bits[first][inverse] == bits).all()):
        return None
    return first, inverse
