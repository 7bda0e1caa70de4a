"""Splitting a batch into chunks that keep elementwise temporaries in cache.

Several hot paths (the inference decode, the tree builder's frame transform, the relative pose
encoding) do many elementwise passes over a batch of scenes; done a few scenes at a time, each pass's
temporaries stay in the CPU cache, and every scene is still computed on its own, so the result is the
one-pass result.
"""

from __future__ import annotations


def batch_chunks(batch: int, values_per_item: int, values_per_chunk: int) -> list[slice]:
    """Slices ``[lo:hi)`` covering ``range(batch)`` in order, each with at most
    ``max(1, values_per_chunk // values_per_item)`` items (one item per slice at least).

    Args:
        batch: number of items (scenes) along the leading axis, ``>= 0``.
        values_per_item: elements one item holds (its temporaries' size); ``<= 0`` counts as 1.
        values_per_chunk: the elements a chunk may hold, ``>= 1``.
    """
    if batch < 0 or values_per_chunk < 1:
        raise ValueError(f"batch_chunks: batch must be >= 0 and values_per_chunk >= 1, got {batch}, {values_per_chunk}")
    size = max(1, values_per_chunk // max(1, values_per_item))
    return [slice(lo, min(batch, lo + size)) for lo in range(0, batch, size)]
