"""mind.utils.chunks: batch slices that cover the batch in order within the value budget."""

from __future__ import annotations

import itertools

import pytest

from mind.utils.chunks import batch_chunks


@pytest.mark.parametrize(("batch", "per_item", "budget"), list(itertools.product([0, 1, 7, 64], [0, 1, 5, 100], [1, 10, 64])))
def test_slices_cover_the_batch_in_order_within_the_budget(batch: int, per_item: int, budget: int) -> None:
    parts = batch_chunks(batch, per_item, budget)
    covered = [i for part in parts for i in range(batch)[part]]
    assert covered == list(range(batch))
    size = max(1, budget // max(1, per_item))
    assert all(1 <= part.stop - part.start <= size for part in parts)
    # every slice but the last is full, so there are as few as the budget allows
    assert len(parts) == -(-batch // size)


def test_bad_arguments_are_refused() -> None:
    with pytest.raises(ValueError, match="batch_chunks"):
        batch_chunks(-1, 1, 1)
    with pytest.raises(ValueError, match="values_per_chunk"):
        batch_chunks(3, 1, 0)
