"""Command line: build the feature cache of a training configuration ahead of training.

``python -m mind.data.prepare [the overrides train.py takes]`` composes ``conf/train.yaml`` with the
same overrides, so the cache it fills is the one ``python train.py`` with those overrides reads::

    python -m mind.data.prepare +data/synthetic_world=av2_like +data/real_maps=av2_samples \\
        data.synthetic.num_train=100000 data.prepare_workers=2

Every split (train, val, test) is generated and featurised scene by scene with a progress bar,
in ``data.prepare_workers`` processes; each scene is written to the cache as soon as it is built,
so a killed run loses nothing and the next run builds only the missing scenes. Bad scenes are
counted and skipped (:class:`~mind.data.datamodule.SceneDataModule`). The run ends with one line
per split and writes ``prepare.json`` into its Hydra output directory: scenes built, reused and
skipped, wall time, and the cache's size on disk.
"""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path
from typing import Any

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.utils import instantiate
from omegaconf import DictConfig

from mind.data.datamodule import SceneDataModule
from mind.data.sources import SPLITS

logger = logging.getLogger(__name__)
CONFIG_DIR = str(Path(__file__).resolve().parents[2] / "conf")


def directory_bytes(path: Path) -> int:
    """Total size (bytes) of the files under ``path`` (0 when it does not exist)."""
    return sum(f.stat().st_size for f in path.rglob("*") if f.is_file()) if path.is_dir() else 0


def prepare(datamodule: SceneDataModule) -> dict[str, Any]:
    """Fill ``datamodule``'s cache for every split; returns the report written as ``prepare.json``."""
    report: dict[str, Any] = {"cache_dir": str(datamodule.cache.dir), "splits": {}}
    t_all = time.perf_counter()
    for split in SPLITS:
        t0 = time.perf_counter()
        entries = datamodule.prepare_split(split)
        counts = datamodule.last_prepare[split]
        report["splits"][split] = {"scenes": len(entries), "built": counts.made, "reused": counts.reused,
                                   "skipped": counts.skipped, "wall_s": round(time.perf_counter() - t0, 1)}
        logger.info("%s: %d scenes (%d built, %d reused, %d skipped) in %.0f s", split, len(entries), counts.made,
                    counts.reused, counts.skipped, time.perf_counter() - t0)
    report["wall_s"] = round(time.perf_counter() - t_all, 1)
    report["cache_bytes"] = directory_bytes(datamodule.cache.dir)
    scenes = sum(s["scenes"] for s in report["splits"].values())
    report["bytes_per_scene"] = round(report["cache_bytes"] / scenes) if scenes else 0
    logger.info("cache %s: %.1f MB for %d scenes (%.1f kB per scene); %.0f s", datamodule.cache.dir,
                report["cache_bytes"] / 1e6, scenes, report["bytes_per_scene"] / 1e3, report["wall_s"])
    return report


@hydra.main(config_path=CONFIG_DIR, config_name="train", version_base="1.3")
def main(cfg: DictConfig) -> None:
    datamodule = instantiate(cfg.data)
    if not isinstance(datamodule, SceneDataModule):
        raise SystemExit(f"data: builds a {type(datamodule).__name__}, not a SceneDataModule with a feature cache")
    report = prepare(datamodule)
    out = Path(HydraConfig.get().runtime.output_dir) / "prepare.json"
    out.write_text(json.dumps(report, indent=1) + "\n")
    logger.info("wrote %s", out)


if __name__ == "__main__":
    main()
