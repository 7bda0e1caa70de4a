"""Wait for a quiet machine before timing: the latency targets are stated for a machine whose 1-min load
average is below 1, and a paused job keeps the average up for a minute or two after it stops."""

from __future__ import annotations

import argparse
import logging
import os
import time

log = logging.getLogger("benchmarks.quiet")


def add_argument(parser: argparse.ArgumentParser) -> None:
    """``--quiet-load L [--quiet-timeout S]``: wait until the 1-min load average is below ``L`` first."""
    parser.add_argument("--quiet-load", type=float, default=None,
                        help="wait until the 1-min load average is below this before timing (default: no wait)")
    parser.add_argument("--quiet-timeout", type=float, default=300.0,
                        help="seconds to wait at most for --quiet-load (then time anyway, and say so)")


def wait_for_quiet(max_load: float | None, timeout_s: float = 300.0, poll_s: float = 5.0) -> float:
    """Block until ``os.getloadavg()[0] < max_load`` or ``timeout_s`` passed; returns the load then.

    ``max_load=None`` returns the current load at once. A timeout logs a warning (the report prints the
    load it started at, so a noisy run is visible there too).
    """
    load = os.getloadavg()[0]
    if max_load is None:
        return load
    if max_load <= 0:
        raise ValueError(f"--quiet-load must be > 0, got {max_load}")
    start = time.monotonic()
    while load >= max_load:
        waited = time.monotonic() - start
        if waited >= timeout_s:
            log.warning("1-min load average still %.2f after %.0f s (wanted < %.2f): timing anyway", load, waited, max_load)
            return load
        log.info("waiting for a quiet machine: 1-min load average %.2f (wanted < %.2f)", load, max_load)
        time.sleep(poll_s)
        load = os.getloadavg()[0]
    return load
