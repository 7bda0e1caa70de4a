"""Command line: write synthetic scenarios as AV2 folders.

``python -m mind.data.generate kind=intersection num_scenes=20 seed=0 out_dir=DIR`` writes
``DIR/synthetic-<kind>-<seed + i>/`` for ``i < num_scenes`` (config: ``conf/generate.yaml``).
A scene that cannot be generated or written is counted and skipped with a warning; the run
ends with a summary line and exits non-zero only when no scene was written.
"""

from __future__ import annotations

import logging
from pathlib import Path

import hydra
from hydra.errors import InstantiationException
from hydra.utils import instantiate
from omegaconf import DictConfig
from tqdm import tqdm

from mind.data.scenario import ScenarioError
from mind.data.synthetic import SyntheticConfig, export_av2, generate_scenario
from mind.types import ScenarioKind

logger = logging.getLogger(__name__)

CONFIG_DIR = str(Path(__file__).resolve().parents[2] / "conf")


def run(cfg: DictConfig) -> tuple[int, int]:
    """Generate ``cfg.num_scenes`` scenes; returns ``(written, failed)``."""
    kind = ScenarioKind.parse(cfg.kind)
    if int(cfg.num_scenes) < 0:
        raise ValueError(f"num_scenes: must be >= 0, got {cfg.num_scenes}")
    if int(cfg.seed) < 0:
        raise ValueError(f"seed: must be >= 0, got {cfg.seed}")
    try:
        settings: SyntheticConfig = instantiate(cfg.synthetic)
    except InstantiationException as err:  # a bad `synthetic.*` value: report the validation message
        raise ValueError(f"synthetic: {err.__cause__ or err}") from err
    out_dir = Path(cfg.out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = failed = 0
    for i in tqdm(range(int(cfg.num_scenes)), desc=f"synthetic {kind.value}", unit="scene"):
        seed = int(cfg.seed) + i
        if not cfg.overwrite and (out_dir / f"synthetic-{kind.value}-{seed:06d}").is_dir():
            continue
        try:
            export_av2(generate_scenario(kind, seed, settings), out_dir)
            written += 1
        except (ScenarioError, OSError) as err:
            failed += 1
            logger.warning("scene seed %d skipped: %s", seed, err)
    logger.info("wrote %d %s scenes to %s (%d failed)", written, kind.value, out_dir, failed)
    return written, failed


@hydra.main(version_base="1.3", config_path=CONFIG_DIR, config_name="generate")
def main(cfg: DictConfig) -> None:
    try:
        written, failed = run(cfg)
    except ValueError:
        out_dir = Path(cfg.out_dir)
        if out_dir.is_dir() and not any(out_dir.iterdir()):
            out_dir.rmdir()  # the run directory Hydra made for a run that never started
        raise
    if written == 0 and failed > 0:
        raise SystemExit(f"no scene written ({failed} failed)")


if __name__ == "__main__":
    main()
