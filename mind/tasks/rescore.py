"""Second stage of the tuning procedure: a study's best trials scored again on more episodes.

    python -m mind.tasks.rescore multirun/tune_aime [--top 10] [--episodes 25] [--jobs 2] [--dry-run]

A study of 5 + 5 episodes per trial ranks speed and comfort; it cannot see collision shares of a few
per cent, and its best trial is the luckiest of many. This command takes the study's ``--top``
complete trials by ``sim/score`` and runs each one again with ``+tuning=rescore``: the trial's own
overrides on ``--episodes`` `rescore` and as many `rescore_slow` episodes (``scenario=rescore_both``,
tuning seeds that no first-stage trial ran, conf/task/closed_loop.yaml), every planner the same
way. Each trial is one job in ``multirun/rescore_<study>/<trial>`` with its record, so a stopped
run resumes (a complete job is read back, a job stopped part-way goes on after its last episode).
The dir's ``rescore.json`` names the study, the trials and the settings; the report is the tuning
report of that dir (``python -m mind.report.tuning
multirun/rescore_<study>``): the chosen values are the best re-scored trial's.
"""

from __future__ import annotations

import argparse
import json
import logging
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from omegaconf import OmegaConf
from tqdm import tqdm

from mind.report.records import atomic_write_json
from mind.report.tuning import NOT_PARAMS, PROVENANCE, read_study, write_report

log = logging.getLogger(__name__)
REPO_ROOT = Path(__file__).resolve().parents[2]
#: overrides of a trial that the second stage sets itself (``+tuning=``: a second-stage study scored
#: again, a third stage on more episodes, carries its trials' own values only)
_SET_HERE = ("planner=", "scenario=", "task.num_episodes=", "+tuning=")


@dataclass(frozen=True)
class Candidate:
    """One first-stage trial to score again.

    Attributes:
        trial: its number in the study (its dir name).
        score: its first-stage ``sim/score``.
        planner: the planner config it ran (``planner=<name>``).
        overrides: its sampled values as ``key=value`` overrides, in the study's order.
    """

    trial: int
    score: float
    planner: str
    overrides: tuple[str, ...]


def best_trials(study: Path | str, top: int) -> list[Candidate]:
    """The ``top`` complete trials of the study in ``study`` by ``sim/score`` (ties: the earlier trial).

    Raises ``ValueError`` naming the study when it has no complete trial or a trial's record does not
    name its planner."""
    study = Path(study)
    if top < 1:
        raise ValueError(f"--top must be >= 1, got {top}")
    frame = read_study(study)
    done = frame[frame["status"] == "complete"].dropna(subset=["sim/score"])
    if done.empty:
        raise ValueError(f"{study}: no complete trial to score again")
    ranked = done.sort_values(["sim/score", "trial"], ascending=[False, True]).head(top)
    out = []
    for _, row in ranked.iterrows():
        job = study / str(int(row["trial"]))
        record = json.loads((job / "record.json").read_text())
        planner = ((record.get("config") or {}).get("planner") or {}).get("name")
        if not planner:
            raise ValueError(f"{job / 'record.json'}: the trial's config names no planner (planner.name)")
        overrides = tuple(str(o) for o in OmegaConf.load(job / ".hydra" / "overrides.yaml")
                          if not str(o).startswith(NOT_PARAMS + _SET_HERE))
        out.append(Candidate(trial=int(row["trial"]), score=float(row["sim/score"]), planner=str(planner),
                             overrides=overrides))
    return out


def rescore_command(candidate: Candidate, out_dir: Path, episodes: int, extra: tuple[str, ...] = ()) -> list[str]:
    """The ``evaluate.py`` command that scores ``candidate`` again into ``out_dir/<trial>``."""
    return [sys.executable, str(REPO_ROOT / "evaluate.py"), "-m", "+tuning=rescore", f"planner={candidate.planner}",
            *candidate.overrides, f"task.num_episodes={episodes}",
            # one sweep per trial (a sweep's end check reads every job of its dir, so trials that run at
            # the same time keep apart), its one job in the sweep dir itself
            f"hydra.sweep.dir={(out_dir / str(candidate.trial)).as_posix()}", "hydra.sweep.subdir=.", *extra]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("study", type=Path, help="the first-stage study's sweep dir (multirun/tune_<planner>)")
    parser.add_argument("--top", type=int, default=10, help="best trials to score again")
    parser.add_argument("--episodes", type=int, default=25, help="episodes of each part of rescore_both per trial")
    parser.add_argument("--jobs", type=int, default=2, help="trials run at a time (one torch thread each)")
    parser.add_argument("--out", type=Path, default=None, help="sweep dir (default: multirun/rescore_<study>)")
    parser.add_argument("--report", type=Path, default=Path("results/tuning"), help="where the report goes")
    parser.add_argument("--dry-run", action="store_true", help="print the commands, run nothing")
    parser.add_argument("overrides", nargs="*", help="Hydra overrides for every job (a smoke run's shorter episodes)")
    args = parser.parse_intermixed_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    candidates = best_trials(args.study, args.top)
    out_dir = args.out or Path("multirun") / f"rescore_{args.study.name}"
    commands = [rescore_command(c, out_dir, args.episodes, tuple(args.overrides)) for c in candidates]
    if args.dry_run:
        for cmd in commands:
            print(" ".join(cmd))
        return 0
    out_dir.mkdir(parents=True, exist_ok=True)
    atomic_write_json(out_dir / PROVENANCE, {"study": args.study.as_posix(), "top": args.top, "episodes": args.episodes,
                                             "trials": [c.trial for c in candidates], "overrides": list(args.overrides),
                                             **({"out": args.out.as_posix()} if args.out else {})})
    log.info("scoring again the best %d trials of %s (%s) into %s", len(candidates), args.study,
             ", ".join(f"{c.trial}: {c.score:.3f}" for c in candidates), out_dir)

    def run(cmd: list[str]) -> int:
        done = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        if done.returncode != 0:
            log.error("%s exited with %d: %s", " ".join(cmd[2:]), done.returncode, done.stderr.strip()[-2000:])
        return done.returncode

    with ThreadPoolExecutor(max(1, args.jobs)) as pool:
        codes = list(tqdm(pool.map(run, commands), total=len(commands), desc=f"rescore {args.study.name}", unit="trial"))
    failed = [c.trial for c, code in zip(candidates, codes) if code != 0]
    if failed:
        log.error("trials %s failed (their records in %s say why); run the command again to resume", failed, out_dir)
        return 1
    for path in write_report(out_dir, args.report):
        print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
