"""Per-run peak memory (mind.utils.memory): it sees an allocation, and a reset forgets an earlier one."""

from __future__ import annotations

import mmap

from mind.utils.memory import peak_rss_mb, reset_peak_rss

_BLOCK = 64 * 1024 * 1024
_PAGE = mmap.PAGESIZE


def _touched_block() -> mmap.mmap:
    """A fresh anonymous 64 MiB mapping with every page written: new resident memory, whatever memory
    the allocator of this (long-lived test) process holds freed but resident from earlier tests."""
    block = mmap.mmap(-1, _BLOCK)
    block[::_PAGE] = b"\x01" * (_BLOCK // _PAGE)
    return block


def test_peak_rss_sees_an_allocation_and_a_reset_forgets_it() -> None:
    resettable = reset_peak_rss()  # Linux: the high-water mark drops to the current size (earlier tests' peaks)
    before = peak_rss_mb()
    block = _touched_block()
    grown = peak_rss_mb()
    assert grown >= before + (60 if resettable else 0)
    block.close()  # unmapped: the pages leave the resident set
    if reset_peak_rss():
        assert peak_rss_mb() < grown - 50
    else:
        assert peak_rss_mb() >= grown
