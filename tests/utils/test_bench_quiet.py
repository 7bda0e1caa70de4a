"""benchmarks.quiet: the wait for a quiet machine before timing."""

from __future__ import annotations

import pytest

from benchmarks import quiet


def test_waits_until_the_load_falls_and_gives_up_after_the_timeout(monkeypatch) -> None:
    loads = iter([3.0, 2.0, 0.5, 0.4])
    monkeypatch.setattr(quiet.os, "getloadavg", lambda: (next(loads), 0.0, 0.0))
    monkeypatch.setattr(quiet.time, "sleep", lambda s: None)
    assert quiet.wait_for_quiet(1.0, timeout_s=60.0) == 0.5  # polled until below 1
    monkeypatch.setattr(quiet.os, "getloadavg", lambda: (2.5, 0.0, 0.0))
    clock = iter(range(0, 1000, 10))
    monkeypatch.setattr(quiet.time, "monotonic", lambda: float(next(clock)))
    assert quiet.wait_for_quiet(1.0, timeout_s=30.0) == 2.5  # timed out: times anyway
    assert quiet.wait_for_quiet(None) == 2.5  # no wait asked
    with pytest.raises(ValueError, match="quiet-load"):
        quiet.wait_for_quiet(0.0)
