"""Run every benchmark in sequence (``make bench`` / ``python -m benchmarks.run_all``).

Each writes ``results/benchmarks/<name>.md`` and ``.json``. ``--ckpt`` is passed to the benchmarks
that use the predictor (default: the shipped ``checkpoints/mind_cpu.ckpt`` when present).
"""

from __future__ import annotations

import argparse
import logging
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DEFAULT_CKPT = REPO / "checkpoints" / "mind_cpu.ckpt"
log = logging.getLogger("benchmarks.run_all")


def commands(ckpt: Path | None, quick: bool) -> list[list[str]]:
    with_ckpt = ["--ckpt", str(ckpt)] if ckpt is not None else []
    return [
        ["benchmarks.bench_data", *(["--quick"] if quick else [])],
        # the committed realism report: the av2_like world against the AV2 samples
        ["benchmarks.realism", "--preset", "av2_like", "--tracker-steps", "observed",
         *(["--scenes", "60", "--out", "/tmp/mind-quick-realism"] if quick else [])],
        ["benchmarks.bench_model", *(["--quick"] if quick else [])],
        ["benchmarks.bench_planner", *(["--repeats", "3"] if quick else [])],
        ["benchmarks.ipopt_reference"],
        ["benchmarks.bench_tree", *with_ckpt, *(["--max-scenes", "1", "--bf-depth", "2"] if quick else [])],
        ["benchmarks.bench_closed_loop", *with_ckpt, *(["--cycles", "3", "--synthetic", "1"] if quick else [])],
        *([["benchmarks.bench_reuse", *with_ckpt,
            *(["--repeats", "1", "--out", "/tmp/mind-quick-reuse"] if quick else [])]] if ckpt is not None else []),
        ["benchmarks.bench_scaling", *with_ckpt,
         *(["--agents", "8,32", "--lanes", "32", "--repeats", "2", "--out", "/tmp/mind-quick-scaling"] if quick else [])],
        # Table II diagnostics on the shipped network (Table II's settings): only with a checkpoint
        *([["benchmarks.tree_drift", *with_ckpt, *(["--sequences", "2"] if quick else [])]] if ckpt is not None else []),
        *([["benchmarks.reprediction", *with_ckpt, *(["--sequences", "1", "--variants", "1:1", "9:2"] if quick else [])]]
          if ckpt is not None else []),
    ]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ckpt", type=Path, default=DEFAULT_CKPT if DEFAULT_CKPT.is_file() else None)
    parser.add_argument("--quick", action="store_true", help="smoke-sized runs")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    failed = []
    for cmd in commands(args.ckpt, args.quick):
        start = time.perf_counter()
        log.info("running python -m %s", " ".join(cmd))
        proc = subprocess.run([sys.executable, "-m", *cmd], cwd=REPO)
        log.info("%s finished in %.0f s (exit %d)", cmd[0], time.perf_counter() - start, proc.returncode)
        if proc.returncode != 0:
            failed.append(cmd[0])
    if failed:
        log.error("failed benchmarks: %s", ", ".join(failed))
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
