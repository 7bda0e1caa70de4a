"""Command line: write synthetic scenarios as AV2 folders.

``python -m mind.data.generate kind=intersection num_scenes=20 seed=0 out_dir=DIR`` writes
``DIR/synthetic-<kind>-<seed + i>/`` for ``i < num_scenes`` (config: ``conf/generate.yaml``).
``kind=av2_map map=<log_map_archive_*.json or an AV2 scenario folder>`` puts the generator's
agents on that real map (:mod:`mind.data.synthetic.real_map`; only the map of a scenario folder
is read) and writes ``DIR/av2map-<map id>-<seed + i>/``; ``real_map.*`` and ``real_map_routes.*``
set :class:`~mind.data.synthetic.real_map.RealMapConfig` and
:class:`~mind.data.synthetic.real_map_layout.RealMapRoutes`, and the tracker noise of
``synthetic.tracker_*`` (when on) applies to the observed histories as on procedural scenes. A scene that cannot be generated or
written is counted and skipped with a warning; the run ends with a summary line and exits
non-zero only when no scene was written.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from pathlib import Path
from typing import Any, Final

import hydra
from hydra.errors import InstantiationException
from hydra.utils import instantiate
from omegaconf import DictConfig
from tqdm import tqdm

from mind.data.scenario import Scenario, ScenarioError
from mind.data.synthetic import SyntheticConfig, export_av2, generate_scenario
from mind.types import ScenarioKind

logger = logging.getLogger(__name__)

CONFIG_DIR = str(Path(__file__).resolve().parents[2] / "conf")
#: ``kind`` value that selects synthetic traffic on a real AV2 map.
REAL_MAP_KIND: Final[str] = "av2_map"


def _settings(cfg: DictConfig, key: str) -> Any:
    try:
        return instantiate(cfg[key])
    except InstantiationException as err:  # a bad `<key>.*` value: report the validation message
        raise ValueError(f"{key}: {err.__cause__ or err}") from err


def _scene_source(cfg: DictConfig) -> tuple[str, Callable[[int], str], Callable[[int], Scenario]]:
    """``(label, folder name of seed, scenario of seed)`` of the configured kind; validates the settings."""
    kind = str(cfg.kind)
    if kind == REAL_MAP_KIND:
        from mind.data.synthetic.real_map_layout import real_map_layout
        from mind.data.synthetic.real_map_output import (
            generate_real_map_scenario,
            scene_id,
            tracker_observation,
        )

        if cfg.get("map") is None:
            raise ValueError(f"map: kind={REAL_MAP_KIND} needs map=<log_map_archive_*.json or an AV2 scenario folder>")
        scene_cfg = _settings(cfg, "real_map")
        observe = tracker_observation(_settings(cfg, "synthetic"))  # the synthetic.tracker_* noise, if on
        layout = real_map_layout(str(cfg.map), _settings(cfg, "real_map_routes"))
        return (f"{REAL_MAP_KIND} {layout.map_id[:8]}", lambda seed: scene_id(layout.map_id, seed),
                lambda seed: generate_real_map_scenario(layout, seed, scene_cfg, observe=observe))
    try:
        family = ScenarioKind.parse(kind)
    except ValueError as err:
        raise ValueError(f"{err} or {REAL_MAP_KIND!r}") from err
    settings: SyntheticConfig = _settings(cfg, "synthetic")
    return (f"synthetic {family.value}", lambda seed: f"synthetic-{family.value}-{seed:06d}",
            lambda seed: generate_scenario(family, seed, settings))


def run(cfg: DictConfig) -> tuple[int, int]:
    """Generate ``cfg.num_scenes`` scenes; returns ``(written, failed)``."""
    if int(cfg.num_scenes) < 0:
        raise ValueError(f"num_scenes: must be >= 0, got {cfg.num_scenes}")
    if int(cfg.seed) < 0:
        raise ValueError(f"seed: must be >= 0, got {cfg.seed}")
    label, folder_of, scenario_of = _scene_source(cfg)
    out_dir = Path(cfg.out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = failed = 0
    for i in tqdm(range(int(cfg.num_scenes)), desc=label, unit="scene"):
        seed = int(cfg.seed) + i
        if not cfg.overwrite and (out_dir / folder_of(seed)).is_dir():
            continue
        try:
            export_av2(scenario_of(seed), out_dir)
            written += 1
        except (ScenarioError, OSError) as err:
            failed += 1
            logger.warning("scene seed %d skipped: %s", seed, err)
    logger.info("wrote %d %s scenes to %s (%d failed)", written, label, out_dir, failed)
    return written, failed


@hydra.main(version_base="1.3", config_path=CONFIG_DIR, config_name="generate")
def main(cfg: DictConfig) -> None:
    try:
        written, failed = run(cfg)
    except (ValueError, FileNotFoundError):
        out_dir = Path(cfg.out_dir)
        if out_dir.is_dir() and not any(out_dir.iterdir()):
            out_dir.rmdir()  # the run directory Hydra made for a run that never started
        raise
    if written == 0 and failed > 0:
        raise SystemExit(f"no scene written ({failed} failed)")


if __name__ == "__main__":
    main()
