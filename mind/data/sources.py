"""Where the scenes of each split come from: synthetic seed plans and AV2 folders, and the job that
turns one scene into cached features (module-level so worker processes can run it).

:class:`SyntheticSource` plans ``(kind, seed)`` per split over disjoint seed ranges (the kind
``"av2_map"`` is synthetic traffic on the real maps in ``real_maps``); :class:`AV2Source` names the
AV2 root and split folders. :class:`mind.data.datamodule.SceneDataModule` reads both.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Final

import numpy as np

from mind.data.cache import CacheEntry, FeatureCache
from mind.data.features import FeatureConfig, build_scene_inputs
from mind.data.scenario import Scenario, ScenarioError
from mind.types import ScenarioKind
from mind.utils.validate import check_numeric_fields

SPLITS: Final[tuple[str, ...]] = ("train", "val", "test")
#: ``mind.data.synthetic.real_map_layout.REAL_MAP_KIND`` (not imported: the generator loads on use)
REAL_MAP_KIND: Final[str] = "av2_map"
def as_tuple(value: Any, key: str) -> tuple:
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
        try:
            return tuple(value)  # ListConfig and other iterables
        except TypeError as err:
            raise ValueError(f"{key}: expected a list, got {value!r}") from err
    return tuple(value)


@dataclass(frozen=True)
class SyntheticSource:
    """Which synthetic scenes make up each split.

    Attributes:
        kinds: scenario families to generate.
        mix: relative share of each kind (same length as ``kinds``).
        num_train, num_val, num_test: scenes per split (all kinds together).
        train_seed, val_seed, test_seed: first seed of each split; split ``s`` uses seeds
            ``[s_seed, s_seed + num_s)`` (per kind); the three ranges must be disjoint.
        generator: settings passed to the generator (``None``: its defaults); its tracker
            noise (``tracker_*``) applies to ``av2_map`` scenes too.
        real_maps: kind ``av2_map``: AV2 maps to populate (map JSONs, scenario folders or roots of
            them; :func:`mind.data.synthetic.real_map_layout.expand_map_sources`).
        real_map: kind ``av2_map``: :class:`mind.data.synthetic.real_map.RealMapConfig`
            (``None``: its defaults).
    """

    kinds: tuple[str, ...] = ("highway", "street", "intersection")
    mix: tuple[float, ...] = (1.0, 1.0, 1.0)
    num_train: int = 3000
    num_val: int = 300
    num_test: int = 300
    train_seed: int = 0
    val_seed: int = 1_000_000
    test_seed: int = 2_000_000
    generator: Any = None
    real_maps: tuple[str, ...] = ()
    real_map: Any = None

    def __post_init__(self) -> None:
        kinds = tuple(k if k == REAL_MAP_KIND else ScenarioKind.parse(k).value
                      for k in as_tuple(self.kinds, "SyntheticSource.kinds"))
        object.__setattr__(self, "real_maps", tuple(str(m) for m in as_tuple(self.real_maps, "SyntheticSource.real_maps")))
        if REAL_MAP_KIND in kinds and not self.real_maps:
            raise ValueError(f"SyntheticSource.real_maps: kind {REAL_MAP_KIND!r} needs a list of AV2 maps")
        check_numeric_fields(self, "SyntheticSource")
        mix = tuple(float(m) for m in as_tuple(self.mix, "SyntheticSource.mix"))
        object.__setattr__(self, "kinds", kinds)
        object.__setattr__(self, "mix", mix)
        if not kinds:
            raise ValueError("SyntheticSource.kinds: at least one kind is needed")
        if len(set(kinds)) != len(kinds):
            raise ValueError(f"SyntheticSource.kinds: repeated kinds in {list(kinds)}")
        if len(mix) != len(kinds):
            raise ValueError(f"SyntheticSource.mix: {len(mix)} weights for {len(kinds)} kinds {list(kinds)}")
        if any(not np.isfinite(m) or m < 0 for m in mix) or sum(mix) <= 0:
            raise ValueError(f"SyntheticSource.mix: weights must be >= 0 with a positive sum, got {list(mix)}")
        for split in SPLITS:
            for key in (f"num_{split}", f"{split}_seed"):
                value = getattr(self, key)
                if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
                    raise ValueError(f"SyntheticSource.{key}: expected an integer >= 0, got {value!r}")
        ranges = sorted((getattr(self, f"{s}_seed"), getattr(self, f"{s}_seed") + getattr(self, f"num_{s}"), s) for s in SPLITS)
        for (lo_a, hi_a, a), (lo_b, _, b) in zip(ranges, ranges[1:]):
            if hi_a > lo_b and hi_a > lo_a:
                raise ValueError(
                    f"SyntheticSource: seed ranges of {a} [{lo_a}, {hi_a}) and {b} [{lo_b}, ...) overlap; "
                    f"set {a}_seed / {b}_seed further apart"
                )

    def plan(self, split: str, kind: str | None = None) -> list[tuple[str, int]]:
        """``(kind, seed)`` of every scene of ``split`` (kinds interleaved), optionally one kind only."""
        n = int(getattr(self, f"num_{split}"))
        base = int(getattr(self, f"{split}_seed"))
        kinds, mix = list(self.kinds), np.asarray(self.mix, dtype=np.float64)
        if kind is not None:
            kind = ScenarioKind.parse(kind).value
            if kind not in kinds:
                raise ValueError(f"kind {kind!r} is not among the synthetic kinds {kinds}")
            kinds, mix = [kind], np.ones(1)
        share = mix / mix.sum() * n
        counts = np.floor(share).astype(int)
        rest = np.argsort(-(share - counts), kind="stable")[: n - counts.sum()]
        counts[rest] += 1
        out = [(k, base + i) for i in range(int(counts.max(initial=0))) for k, c in zip(kinds, counts) if i < c]
        return out


@dataclass(frozen=True)
class AV2Source:
    """AV2 data root and the split folder used for each module split.

    Attributes:
        root: data root (``<root>/<split>/<scenario_id>/``) or a flat folder of scenarios
            (then use ``""`` as split name).
        train_split, val_split, test_split: AV2 split folder of each module split
            (``test_split`` defaults to ``val``: AV2 ``test`` has no future to score).
        max_scenarios: use only the first N scenarios (sorted by id) of each split (``None``: all).
    """

    root: str = "data/av2"
    train_split: str = "train"
    val_split: str = "val"
    test_split: str = "val"
    max_scenarios: int | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "root", str(self.root))
        for key in ("train_split", "val_split", "test_split"):
            if not isinstance(getattr(self, key), str):
                raise ValueError(f"AV2Source.{key}: expected a split folder name, got {getattr(self, key)!r}")
        m = self.max_scenarios
        if m is not None and (isinstance(m, bool) or not isinstance(m, (int, np.integer)) or m < 1):
            raise ValueError(f"AV2Source.max_scenarios: expected null or an integer >= 1, got {m!r}")


# ------------------------------------------------------------------------------------------------
# scene production (module-level functions so that worker processes can run them)
# ------------------------------------------------------------------------------------------------


def generate_synthetic(kind: str, seed: int, generator_config: Any = None) -> Scenario:
    """One synthetic scenario (thin wrapper so the generator is imported only when used)."""
    from mind.data import synthetic

    if generator_config is None:
        return synthetic.generate_scenario(kind, seed)
    return synthetic.generate_scenario(kind, seed, generator_config)


def generate_on_real_map(seed: int, real_maps: tuple[str, ...], real_map_config: Any = None,
                         generator_config: Any = None) -> Scenario:
    """One scene of kind ``av2_map``: on map ``real_maps[seed % len(real_maps)]`` (map files), with
    the tracker noise of ``generator_config`` (imported only when used)."""
    from mind.data.synthetic.real_map_output import generate_real_map_scenario, tracker_observation

    return generate_real_map_scenario(real_maps[seed % len(real_maps)], seed, real_map_config,
                                      observe=tracker_observation(generator_config))


def synthetic_version() -> Any:
    try:
        from mind.data import synthetic
    except ImportError:
        return None
    return getattr(synthetic, "GENERATOR_VERSION", None)


@dataclass(frozen=True)
class SceneJob:
    """Produce, featurise and cache one scene."""

    scene_key: str
    features: FeatureConfig
    cache_root: str
    cache_key: str
    kind: str | None = None
    seed: int | None = None
    generator_config: Any = None
    real_maps: tuple[str, ...] = ()
    real_map_config: Any = None
    folder: str | None = None
    source: str = ""  # identity of the scene's files (AV2), "" for generated scenes


def run_scene_job(job: SceneJob) -> tuple[CacheEntry | None, str]:
    """Returns the cache entry, or ``None`` and the reason the scene was skipped."""
    cache = FeatureCache(job.cache_root, job.cache_key)
    try:
        if job.folder is not None:
            from mind.data.av2 import load_scenario

            scenario = load_scenario(job.folder)
        elif job.kind == REAL_MAP_KIND:
            scenario = generate_on_real_map(job.seed, job.real_maps, job.real_map_config, job.generator_config)
        else:
            scenario = generate_synthetic(job.kind, job.seed, job.generator_config)
        inputs = build_scene_inputs([scenario], job.features)
    except (ScenarioError, FileNotFoundError, ValueError) as err:
        return None, f"{job.folder or job.scene_key}: {err}"
    cache.save(job.scene_key, inputs, source=job.source)
    return CacheEntry(job.scene_key, scenario.kind.value, job.source), ""
