"""Out-of-the-box demo (``python -m mind.demo``, ``make demo``).

The main job: one closed-loop MIND episode (AIME scenario trees + contingency planning with the
planners' shipped network ``checkpoints/mind_planner.ckpt``) on a synthetic intersection with reactive
agents, rendered into ``results/demo/episode.gif`` with ``speed_accel.png`` and
``metrics.json``. Before it, the data boundary is exercised end to end:

1. generate a small synthetic scenario set (``mind.data.synthetic.generate_scenario``), one or
   more seeds per :class:`~mind.types.ScenarioKind`;
2. export it to AV2 files (``mind.data.synthetic.export_av2``) in a cache folder outside git
   (a temporary folder unless ``--cache`` is given);
3. index and load it back with :class:`~mind.data.index.ScenarioIndex` /
   :func:`~mind.data.av2.load_scenario`, logging how the map rule's kind compares with the
   generated kind;
4. render one scenario of each kind to ``results/demo/scene_<kind>.png``, plus the real AV2
   samples (``../shared/av2_samples`` or ``$MIND_AV2_SAMPLES``) when present as
   ``results/demo/av2_<id>.png``.

``--scenes-only`` skips the episode.
"""

from __future__ import annotations

import argparse
import logging
import os
import tempfile
from pathlib import Path

from mind.data.index import ScenarioIndex
from mind.types import ScenarioKind
from mind.viz.scene import save_scenario_png

logger = logging.getLogger("mind.demo")

REPO_ROOT = Path(__file__).resolve().parents[1]
#: synthetic intersection seed of the demo episode (test-split seeds start at 2,000,000)
DEMO_EPISODE_SEED = 2_000_003
AV2_SAMPLES = Path(os.environ.get("MIND_AV2_SAMPLES", REPO_ROOT.parent / "shared" / "av2_samples"))


def _synthetic_round_trip(cache: Path, out_dir: Path, seeds: int) -> list[Path]:
    """Generate, export, reload and render the synthetic set; returns the PNGs written."""
    from mind.data.synthetic import export_av2, generate_scenario

    generated = {}
    for kind in ScenarioKind:
        for seed in range(seeds):
            scen = generate_scenario(kind, seed)
            export_av2(scen, cache)
            generated[scen.scenario_id] = kind
    logger.info("generated and exported %d synthetic scenarios to %s", len(generated), cache)
    index = ScenarioIndex(cache)
    report = index.load_all()
    logger.info(
        "loaded %d of %d exported scenarios back (%d skipped)",
        len(report.scenarios),
        len(index),
        report.skipped,
    )
    written: list[Path] = []
    for kind in ScenarioKind:
        ours = [s for s in report.scenarios if generated.get(s.scenario_id) is kind]
        if not ours:
            logger.warning("no %s scenario loaded back; nothing rendered for it", kind.value)
            continue
        agree = sum(s.kind is kind for s in ours)
        logger.info("%s: map rule gives %s for %d of %d", kind.value, kind.value, agree, len(ours))
        scen = ours[0].replace(kind=kind)
        written.append(save_scenario_png(scen, out_dir / f"scene_{kind.value}.png"))
    return written


def _render_av2_samples(out_dir: Path) -> list[Path]:
    if not AV2_SAMPLES.is_dir():
        logger.info("AV2 samples folder %s not found; skipping real scenarios", AV2_SAMPLES)
        return []
    index = ScenarioIndex(AV2_SAMPLES)
    report = index.load_all()
    written = []
    for scen in report.scenarios:
        logger.info(
            "AV2 %s (%s): kind %s, %d tracks",
            scen.scenario_id,
            scen.city,
            scen.kind.value,
            scen.tracks.num_agents,
        )
        written.append(save_scenario_png(scen, out_dir / f"av2_{scen.scenario_id[:8]}.png"))
    return written


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=REPO_ROOT / "results" / "demo", help="picture folder")
    parser.add_argument(
        "--cache", type=Path, default=None, help="synthetic AV2 export folder (default: temporary)"
    )
    parser.add_argument("--seeds", type=int, default=2, help="synthetic scenarios per kind")
    parser.add_argument("--ckpt", type=Path, default=REPO_ROOT / "checkpoints" / "mind_planner.ckpt",
                        help="scene-predictor checkpoint of the closed-loop episode")
    parser.add_argument("--episode-seed", type=int, default=DEMO_EPISODE_SEED,
                        help="synthetic intersection seed of the closed-loop episode")
    parser.add_argument("--scenes-only", action="store_true", help="only render the scenario pictures")
    args = parser.parse_args(argv)
    if args.seeds < 1:
        parser.error(f"--seeds={args.seeds} must be >= 1")
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    args.out.mkdir(parents=True, exist_ok=True)
    if args.cache is None:
        with tempfile.TemporaryDirectory(prefix="mind-demo-") as tmp:
            written = _synthetic_round_trip(Path(tmp), args.out, args.seeds)
    else:
        args.cache.mkdir(parents=True, exist_ok=True)
        written = _synthetic_round_trip(args.cache, args.out, args.seeds)
    written += _render_av2_samples(args.out)
    logger.info("demo wrote %d pictures to %s", len(written), args.out)
    if args.scenes_only:
        return
    from mind.tasks.closed_loop import run_demo_episode

    logger.info("closed-loop MIND episode on synthetic intersection seed %d (%s)", args.episode_seed, args.ckpt)
    metrics = run_demo_episode(args.ckpt, args.out, seed=args.episode_seed)
    shown = {k: metrics[k] for k in sorted(metrics) if k.startswith("sim/")}
    logger.info("episode metrics: %s", shown)
    logger.info("episode written to %s (episode.gif, speed_accel.png, metrics.json)", args.out)


if __name__ == "__main__":
    main()
