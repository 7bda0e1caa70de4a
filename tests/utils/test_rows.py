"""Exact row de-duplication by keys of the float32 bits (mind.utils.rows)."""

from __future__ import annotations

import pytest
import torch

from mind.utils import rows as rows_mod
from mind.utils.rows import group_rows, row_keys, unique_rows


def test_unique_rows_groups_equal_rows_like_torch_unique() -> None:
    g = torch.Generator().manual_seed(0)
    distinct = torch.randn(37, 85, generator=g)
    picks = torch.randint(0, 37, (400,), generator=g)
    rows = distinct[picks]
    first, inverse = unique_rows(rows)
    assert torch.equal(rows[first][inverse], rows)
    assert len(first) == len(torch.unique(rows, dim=0)) == len(torch.unique(picks))
    # each group's index is its first occurrence
    for j, i in enumerate(first.tolist()):
        assert (inverse[:i] != j).all() and inverse[i] == j


def test_keys_are_the_same_in_any_order_and_differ_for_one_changed_bit() -> None:
    rows = torch.randn(50, 12, generator=torch.Generator().manual_seed(1))
    bits = rows.view(torch.int32)
    perm = torch.randperm(50, generator=torch.Generator().manual_seed(2))
    assert torch.equal(row_keys(bits)[perm], row_keys(bits[perm]))
    flipped = bits.clone()
    flipped[3, 7] ^= 1  # one bit of one value: another row, another key
    assert row_keys(flipped)[3] != row_keys(bits)[3]
    # -0.0 and 0.0 compare equal as floats but are different tokens bit for bit
    signed = torch.tensor([[0.0, 1.0], [-0.0, 1.0]])
    assert len(unique_rows(signed)[0]) == 2


def test_a_key_collision_returns_none_instead_of_a_guess(monkeypatch) -> None:
    rows = torch.randn(6, 4, generator=torch.Generator().manual_seed(3))
    monkeypatch.setattr(rows_mod, "row_keys", lambda bits: torch.zeros(bits.shape[0], dtype=torch.int64))
    assert unique_rows(rows) is None
    keys, first, inverse = group_rows(rows.view(torch.int32))
    assert len(keys) == 1 and first.tolist() == [0] and inverse.tolist() == [0] * 6


def test_bad_input_is_refused() -> None:
    with pytest.raises(ValueError, match="float32"):
        unique_rows(torch.zeros(3, 2, dtype=torch.float64))
    with pytest.raises(ValueError, match="int32"):
        row_keys(torch.zeros(3, 2))
