"""Lightning data module: scenario source -> cached scene tensors -> padded batches.

Two sources:

* ``"synthetic"``: scenes from :func:`mind.data.synthetic.generate_scenario` (deterministic by
  ``(kind, seed)``); the kind ``"av2_map"`` is synthetic traffic on the real maps listed in
  ``real_maps`` (:mod:`mind.data.synthetic.real_map`; seed ``s`` on map ``s mod len(maps)``). Each split draws its scenes from its own seed range, ``[seed, seed + num)``
  per kind, and the ranges of train / val / test must not overlap, so test scenes are never
  trained on. ``num`` scenes of a split are shared between ``kinds`` in proportion to ``mix``.
* ``"av2"``: AV2-layout folders under ``root`` (:class:`mind.data.index.ScenarioIndex`,
  :func:`mind.data.av2.load_scenario`). The AV2 test split has no ground-truth future, so the
  module's test split defaults to the AV2 ``val`` split.

Features are computed once (``prepare_data``, or lazily in ``setup``) and cached on disk under a
hash of the feature config, the source config and the code versions (:mod:`mind.data.cache`); a
second run with the same configuration reads the cache and generates nothing. An AV2 scene is
cached with the identity (size, mtime) of its parquet and map JSON: a scene whose files changed is
built again, and a skip recorded in the manifest is retried once the files change, each with a
logged warning. Scenes that fail to load or build are skipped with a counted warning; their
reasons are in ``skipped_scenes`` (and in the split's manifest). ``kind`` restricts a run to one
scenario family (for synthetic data it restricts the generated mix; for AV2 it filters the cached
split).
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from multiprocessing import get_context
from pathlib import Path
from typing import Any, Final, Literal

import lightning as L
import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset
from tqdm.auto import tqdm

from mind.data.batch import SceneInputs
from mind.data.cache import CACHE_FORMAT_VERSION, CacheEntry, FeatureCache, SkippedScene, config_hash
from mind.data.features import FEATURE_CODE_VERSION, FeatureConfig, collate_scene_inputs
from mind.data.loaders import EpochShuffleSampler, ResumableDataLoader, quiet_worker_init
from mind.data.sources import (
    REAL_MAP_KIND,
    SPLITS,
    AV2Source,
    SceneJob,
    SyntheticSource,
    run_scene_job,
    synthetic_version,
)
from mind.types import ScenarioKind

logger = logging.getLogger(__name__)

_STAGE_SPLITS: Final[dict[str | None, tuple[str, ...]]] = {
    "fit": ("train", "val"),
    "validate": ("val",),
    "test": ("test",),
    "predict": ("test",),
    None: SPLITS,
}


# ------------------------------------------------------------------------------------------------
# dataset and module
# ------------------------------------------------------------------------------------------------


class CachedSceneDataset(Dataset):
    """Cached scenes of one split; item ``i`` is a :class:`SceneInputs` of batch 1."""

    def __init__(self, cache: FeatureCache, entries: Sequence[CacheEntry]) -> None:
        self.cache = cache
        self.entries = tuple(entries)

    def __len__(self) -> int:
        return len(self.entries)

    def __getitem__(self, i: int) -> SceneInputs:
        return self.cache.load(self.entries[i].scene_key)

    @property
    def scene_keys(self) -> list[str]:
        """Scene key of each item (``synthetic-<kind>-<seed>`` or the AV2 scenario id)."""
        return [e.scene_key for e in self.entries]


@dataclass
class _Counts:
    made: int = 0
    reused: int = 0
    skipped: int = 0
    reasons: list[str] = field(default_factory=list)


class SceneDataModule(L.LightningDataModule):
    """Scene tensors for training and evaluation.

    Args:
        source: ``"synthetic"`` or ``"av2"``.
        features: scene-tensor settings.
        synthetic: synthetic splits (used when ``source == "synthetic"``).
        av2: AV2 root and splits (used when ``source == "av2"``).
        cache_dir: root of the feature cache.
        kind: restrict to one scenario kind (``None``: all).
        batch_size: training batch size; ``eval_batch_size`` for val/test (default: same).
        num_workers, pin_memory: DataLoader settings.
        prepare_workers: processes used to generate/featurise scenes when filling the cache
            (0: in this process).
        shuffle_seed: seed of the train order; epoch ``e`` is a permutation seeded by
            ``shuffle_seed + e`` (:class:`EpochShuffleSampler`), and the train loader's place in
            the epoch is saved with each checkpoint, so a resumed run sees the same batches.
    """

    def __init__(
        self,
        source: Literal["synthetic", "av2"] = "synthetic",
        features: FeatureConfig | Mapping[str, Any] | None = None,
        synthetic: SyntheticSource | Mapping[str, Any] | None = None,
        av2: AV2Source | Mapping[str, Any] | None = None,
        cache_dir: str | Path = "cache/features",
        kind: str | None = None,
        batch_size: int = 32,
        eval_batch_size: int | None = None,
        num_workers: int = 0,
        pin_memory: bool = False,
        prepare_workers: int = 0,
        shuffle_seed: int = 0,
    ) -> None:
        super().__init__()
        if source not in ("synthetic", "av2"):
            raise ValueError(f"SceneDataModule.source: expected 'synthetic' or 'av2', got {source!r}")
        self.source = source
        self.features = features if isinstance(features, FeatureConfig) else FeatureConfig(**dict(features or {}))
        self.synthetic = synthetic if isinstance(synthetic, SyntheticSource) else SyntheticSource(**dict(synthetic or {}))
        self.av2 = av2 if isinstance(av2, AV2Source) else AV2Source(**dict(av2 or {}))
        self.kind = None if kind is None else ScenarioKind.parse(kind).value
        for key, value, low in (
            ("batch_size", batch_size, 1),
            ("num_workers", num_workers, 0),
            ("prepare_workers", prepare_workers, 0),
            ("shuffle_seed", shuffle_seed, 0),
            ("eval_batch_size", batch_size if eval_batch_size is None else eval_batch_size, 1),
        ):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
                raise ValueError(f"SceneDataModule.{key}: expected an integer >= {low}, got {value!r}")
        if source == "synthetic" and self.kind is not None:
            self.synthetic.plan("test", self.kind)  # fail now on a kind outside the mix
        self.batch_size = int(batch_size)
        self.eval_batch_size = int(batch_size if eval_batch_size is None else eval_batch_size)
        self.num_workers = int(num_workers)
        self.pin_memory = bool(pin_memory)
        self.prepare_workers = int(prepare_workers)
        self.shuffle_seed = int(shuffle_seed)
        self._train_loader: ResumableDataLoader | None = None
        self._train_loader_state: dict[str, Any] | None = None  # restored before the loader exists
        self.cache = FeatureCache(cache_dir, self._cache_key(), self._cache_description())
        self.datasets: dict[str, CachedSceneDataset] = {}
        self.last_prepare: dict[str, _Counts] = {}
        #: per split, the scenes that could not be loaded or featurised (filled by ``setup``)
        self.skipped_scenes: dict[str, tuple[SkippedScene, ...]] = {}

    # --- cache identity -------------------------------------------------------------------------
    def _cache_description(self) -> dict[str, Any]:
        desc: dict[str, Any] = {
            "feature_code_version": FEATURE_CODE_VERSION,
            "cache_format_version": CACHE_FORMAT_VERSION,
            "features": self.features,
            "source": self.source,
        }
        if self.source == "synthetic":
            desc["generator"] = self.synthetic.generator
            desc["generator_version"] = synthetic_version()
            if REAL_MAP_KIND in self.synthetic.kinds:  # only then, so other caches keep their keys
                desc["real_maps"] = self._real_map_files()
                desc["real_map"] = self.synthetic.real_map
        else:
            desc["root"] = str(Path(self.av2.root).resolve())
        return desc

    def _cache_key(self) -> str:
        return f"{self.source}-{config_hash(self._cache_description())}"

    def _real_map_files(self) -> tuple[str, ...]:
        """The map files of ``synthetic.real_maps`` (resolved paths; none without kind ``av2_map``)."""
        if REAL_MAP_KIND not in self.synthetic.kinds:
            return ()
        from mind.data.synthetic.real_map_layout import expand_map_sources

        return tuple(str(Path(m).resolve()) for m in expand_map_sources(self.synthetic.real_maps))

    def _split_plan(self, split: str) -> tuple[str, list[SceneJob]]:
        """Manifest name and the jobs that fill ``split``."""
        common = {"features": self.features, "cache_root": str(self.cache.root), "cache_key": self.cache.key}
        if self.source == "synthetic":
            plan = self.synthetic.plan(split, self.kind)
            maps = self._real_map_files()
            jobs = [
                SceneJob(scene_key=f"synthetic-{k}-{s}", kind=k, seed=s, generator_config=self.synthetic.generator,
                     **({"real_maps": maps, "real_map_config": self.synthetic.real_map} if k == REAL_MAP_KIND else {}),
                     **common)
                for k, s in plan
            ]
            name = f"{split}-{config_hash(plan, 12)}"
            return name, jobs
        from mind.data.av2 import scenario_source_identity
        from mind.data.index import ScenarioIndex

        folder = getattr(self.av2, f"{split}_split")
        index = ScenarioIndex(self.av2.root, splits=[folder])
        entries = list(index)[: self.av2.max_scenarios] if self.av2.max_scenarios else list(index)
        if not entries:
            raise FileNotFoundError(f"{self.av2.root}: no scenarios in split folder {folder!r} (module split {split})")
        jobs = [
            SceneJob(scene_key=e.scenario_id, folder=str(e.folder), source=scenario_source_identity(e.folder), **common)
            for e in entries
        ]
        name = f"{split}-{config_hash([folder, self.av2.max_scenarios, [e.scenario_id for e in entries]], 12)}"
        return name, jobs

    # --- Lightning hooks --------------------------------------------------------------------------
    def prepare_data(self) -> None:
        """Fill the cache for every split whose manifest is missing."""
        for split in SPLITS:
            self.prepare_split(split)

    def prepare_split(self, split: str) -> list[CacheEntry]:
        """Cached entries of ``split``, building the scenes that are not cached with the current
        source identity of their files; fills ``last_prepare`` and ``skipped_scenes``."""
        name, jobs = self._split_plan(split)
        manifest = self.cache.read_manifest(name)
        known = {} if manifest is None else {e.scene_key: e for e in manifest.entries}
        known_skips = {} if manifest is None else {s.scene_key: s for s in manifest.skipped}
        recorded = {k: e.source for k, e in known.items()} | {k: s.source for k, s in known_skips.items()}
        if manifest is not None and all(recorded.get(j.scene_key) == j.source for j in jobs):
            skips = manifest.skipped
            self.last_prepare[split] = _Counts(reused=len(manifest.entries), skipped=len(skips), reasons=[s.reason for s in skips])
            self.skipped_scenes[split] = tuple(skips)
            if skips:
                logger.warning(
                    "%s split %s: %d of %d scenes skipped (recorded in %s; retried once their files change); first: %s",
                    self.source, split, len(skips), len(jobs), self.cache.manifest_path(name), skips[0].reason,
                )
            return list(manifest.entries)
        counts = _Counts()
        results: dict[str, CacheEntry] = {}
        kept_skips: dict[str, SkippedScene] = {}
        changed: list[str] = []
        retried: list[str] = []
        todo: list[SceneJob] = []
        # reading back what an interrupted build cached (each file's source identity) takes a while
        for job in tqdm(jobs, desc=f"{self.source} {split}: cached?", unit="scene", leave=False,
                        disable=len(jobs) < 1000):
            key = job.scene_key
            if key in known_skips:
                if known_skips[key].source == job.source:
                    kept_skips[key] = known_skips[key]
                    continue
                retried.append(key)
            elif self.cache.has(key):
                # listed in this manifest, or cached by an earlier run (another manifest, or interrupted)
                entry = known[key] if key in known else self.cache.stored_entry(key)
                if entry.source == job.source:
                    results[key] = entry
                    continue
                changed.append(key)
            todo.append(job)
        counts.reused = len(results)
        if changed:
            logger.warning(
                "%s split %s: %d cached scenes changed on disk since they were cached; building them again: %s",
                self.source, split, len(changed), ", ".join(changed[:5]) + (", ..." if len(changed) > 5 else ""),
            )
        if retried:
            logger.warning(
                "%s split %s: the files of %d skipped scenes changed; trying them again: %s",
                self.source, split, len(retried), ", ".join(retried[:5]) + (", ..." if len(retried) > 5 else ""),
            )
        logger.info("preparing %s split %s: %d scenes to build, %d cached (%s)", self.source, split, len(todo), len(results), self.cache.dir)
        bar = {"total": len(todo), "desc": f"{self.source} {split}", "unit": "scene", "disable": len(todo) < 2,
               "leave": False}
        if self.prepare_workers > 0 and len(todo) > 1:
            with ProcessPoolExecutor(self.prepare_workers, mp_context=get_context("spawn")) as pool:
                chunk = max(1, min(64, len(todo) // (8 * self.prepare_workers)))
                outcomes = list(tqdm(pool.map(run_scene_job, todo, chunksize=chunk), **bar))
        else:
            outcomes = [run_scene_job(j) for j in tqdm(todo, **bar)]
        for job, (entry, reason) in zip(todo, outcomes):
            if entry is None:
                kept_skips[job.scene_key] = SkippedScene(job.scene_key, job.source, reason)
                logger.warning("skipping scene: %s", reason)
            else:
                counts.made += 1
                results[job.scene_key] = entry
        ordered = [results[j.scene_key] for j in jobs if j.scene_key in results]
        skips = [kept_skips[j.scene_key] for j in jobs if j.scene_key in kept_skips]
        counts.skipped = len(skips)
        counts.reasons = [s.reason for s in skips]
        if counts.skipped:
            logger.warning("%s split %s: skipped %d of %d scenes", self.source, split, counts.skipped, len(jobs))
        self.cache.write_manifest(
            name, ordered, info={"split": split, "skipped": counts.skipped, "reasons": counts.reasons[:100]}, skipped=skips
        )
        self.last_prepare[split] = counts
        self.skipped_scenes[split] = tuple(skips)
        return ordered

    def setup(self, stage: str | None = None) -> None:
        for split in _STAGE_SPLITS.get(stage, SPLITS):
            entries = self.prepare_split(split)
            if self.kind is not None:
                entries = [e for e in entries if e.kind == self.kind]
            if not entries:
                skips = self.skipped_scenes.get(split, ())
                raise ValueError(
                    f"SceneDataModule: split {split!r} has no scenes"
                    + (f" of kind {self.kind!r}" if self.kind else "")
                    + f" (cache {self.cache.dir})"
                    + (f"; {len(skips)} skipped, first: {skips[0].reason}" if skips else "")
                )
            self.datasets[split] = CachedSceneDataset(self.cache, entries)

    def _loader_kwargs(self, split: str, batch_size: int) -> dict[str, Any]:
        """DataLoader settings shared by all splits.

        Every loader draws its worker seeds from its own generator, never from torch's global
        RNG, so iterating data leaves the dropout stream (saved with checkpoints) untouched.
        """
        if split not in self.datasets:
            raise RuntimeError(f"SceneDataModule: call setup() before asking for the {split} dataloader")
        return dict(
            batch_size=batch_size,
            num_workers=self.num_workers,
            pin_memory=self.pin_memory and torch.cuda.is_available(),
            collate_fn=collate_scene_inputs,
            persistent_workers=self.num_workers > 0,
            worker_init_fn=quiet_worker_init if self.num_workers > 0 else None,
            generator=torch.Generator().manual_seed(self.shuffle_seed),
        )

    def _loader(self, split: str, shuffle: bool, batch_size: int) -> DataLoader:
        """Val/test loaders (in dataset order; Lightning shards them under DDP)."""
        kwargs = self._loader_kwargs(split, batch_size)
        return DataLoader(self.datasets[split], shuffle=shuffle, **kwargs)

    def train_dataloader(self) -> ResumableDataLoader:
        """Shuffled by (``shuffle_seed``, epoch), one shard per process under DDP, resumable mid-epoch."""
        kwargs = self._loader_kwargs("train", self.batch_size)
        dataset = self.datasets["train"]
        trainer = self.trainer
        replicas, rank = (trainer.world_size, trainer.global_rank) if trainer is not None else (1, 0)
        sampler = EpochShuffleSampler(dataset, self.shuffle_seed, num_replicas=replicas, rank=rank)
        loader = ResumableDataLoader(dataset, sampler=sampler, **kwargs)
        if self._train_loader_state is not None:
            loader.load_state_dict(self._train_loader_state)
            self._train_loader_state = None
        self._train_loader = loader
        return loader

    # --- checkpoint state -----------------------------------------------------------------------
    # The train loader's place is also saved here, not only by Lightning's fit loop (which it
    # drops when ``estimated_stepping_batches`` built the loader before the restore, as our
    # learning-rate schedule does: Lightning issue #20550).
    def state_dict(self) -> dict[str, Any]:
        return {} if self._train_loader is None else {"train_loader": self._train_loader.state_dict()}

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        loader_state = state_dict.get("train_loader")
        if loader_state is None:
            return
        if self._train_loader is not None:
            self._train_loader.load_state_dict(loader_state)
        else:
            self._train_loader_state = dict(loader_state)

    def val_dataloader(self) -> DataLoader:
        return self._loader("val", False, self.eval_batch_size)

    def test_dataloader(self) -> DataLoader:
        return self._loader("test", False, self.eval_batch_size)

    def predict_dataloader(self) -> DataLoader:
        return self._loader("test", False, self.eval_batch_size)
