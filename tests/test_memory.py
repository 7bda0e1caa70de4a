"""Per-run peak memory (mind.utils.memory): it sees an allocation, and a reset forgets an earlier one."""

from __future__ import annotations

import numpy as np

from mind.utils.memory import peak_rss_mb, reset_peak_rss


def test_peak_rss_sees_an_allocation_and_a_reset_forgets_it() -> None:
    resettable = reset_peak_rss()  # Linux: the high-water mark drops to the current size (earlier tests' peaks)
    before = peak_rss_mb()
    block = np.ones(64 * 1024 * 1024 // 8)  # 64 MiB, touched
    grown = peak_rss_mb()
    assert grown >= before + (60 if resettable else 0)
    del block
    if reset_peak_rss():
        assert peak_rss_mb() < grown - 50
    else:
        assert peak_rss_mb() >= grown
