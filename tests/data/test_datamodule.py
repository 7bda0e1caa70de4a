"""Data module: seed plans, cache hits and keys, batches equal to direct builds, config files."""

from __future__ import annotations

import importlib
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate
from test_features import AgentSpec, base_specs, make_scene

import mind.data.sources as sources
from mind.data.batch import SceneInputs
from mind.data.cache import FeatureCache, config_hash
from mind.data.datamodule import SceneDataModule
from mind.data.features import FeatureConfig, build_scene_inputs
from mind.data.sources import AV2Source, SyntheticSource
from mind.types import ScenarioKind

CONF_DIR = Path(__file__).resolve().parents[2] / "conf"
SMALL = FeatureConfig(max_agents=8, max_lanes=24, lane_points=6, route_points=6)


def fake_generator(calls: list):
    """Hand-made scenes standing in for the synthetic generator; records every call."""

    def generate(kind: str, seed: int, generator_config=None):
        calls.append((kind, seed))
        rng = np.random.default_rng(seed)
        specs = base_specs()
        specs[1] = AgentSpec("left-behind", (float(rng.uniform(-20, -5)), 3.5), 0.0, float(rng.uniform(3, 9)))
        return make_scene(specs, scenario_id=f"synthetic-{kind}-{seed}").replace(kind=ScenarioKind.parse(kind))

    return generate


def tiny_source(**kw) -> SyntheticSource:
    return SyntheticSource(**{"num_train": 5, "num_val": 2, "num_test": 3, **kw})


def test_synthetic_source_plan_and_validation():
    src = SyntheticSource(kinds=["highway", "street", "intersection"], mix=[2, 1, 1], num_train=8, num_val=4, num_test=4)
    plan = src.plan("train")
    assert sorted(plan) == sorted(
        [("highway", s) for s in range(4)] + [("street", s) for s in range(2)] + [("intersection", s) for s in range(2)]
    )
    assert plan[:3] == [("highway", 0), ("street", 0), ("intersection", 0)]  # kinds interleaved
    test_seeds = {s for _, s in src.plan("test")}
    assert test_seeds == {2_000_000, 2_000_001} and not test_seeds & {s for _, s in plan}
    assert src.plan("val", kind="street") == [("street", 1_000_000 + i) for i in range(4)]
    with pytest.raises(ValueError, match="overlap"):
        SyntheticSource(num_train=10, val_seed=5)
    with pytest.raises(ValueError, match="mix"):
        SyntheticSource(kinds=["highway"], mix=[1.0, 2.0])
    with pytest.raises(ValueError, match="num_val"):
        SyntheticSource(num_val=-1)
    with pytest.raises(ValueError, match="not among"):
        SyntheticSource(kinds=["highway"], mix=[1.0]).plan("train", kind="street")


def test_setup_batch_cache_hit_and_key(tmp_path, monkeypatch):
    calls: list = []
    monkeypatch.setattr(sources, "generate_synthetic", fake_generator(calls))
    mod = SceneDataModule(source="synthetic", features=SMALL, synthetic=tiny_source(), cache_dir=tmp_path, batch_size=4)
    mod.setup("fit")
    assert len(calls) == 5 + 2
    batch = next(iter(mod.train_dataloader()))
    assert isinstance(batch, SceneInputs) and batch.batch_size == 4
    assert bool(batch.agent_mask[:, 0].all()) and bool(batch.route_mask.all())
    # a batch from the cache equals a direct build of the same scenes
    keys = mod.datasets["val"].scene_keys
    val = next(iter(mod.val_dataloader()))
    direct = build_scene_inputs([fake_generator([])(*_kind_seed(k)) for k in keys], SMALL)
    for f in fields(SceneInputs):
        torch.testing.assert_close(getattr(val, f.name), getattr(direct, f.name), atol=1e-5, rtol=1e-6, msg=f.name)

    # second module with the same config: everything comes from the cache
    calls.clear()
    again = SceneDataModule(source="synthetic", features=SMALL, synthetic=tiny_source(), cache_dir=tmp_path, batch_size=4)
    again.prepare_data()
    again.setup("fit")
    again.setup("test")
    assert calls == [("highway", 2_000_000), ("street", 2_000_000), ("intersection", 2_000_000)]  # only new test split
    calls.clear()
    SceneDataModule(source="synthetic", features=SMALL, synthetic=tiny_source(), cache_dir=tmp_path).setup()
    assert calls == []
    assert again.cache.key == mod.cache.key
    assert not list(tmp_path.rglob("*.tmp"))

    # another feature config or generator setting -> another key, regenerated
    other = SceneDataModule(source="synthetic", features=FeatureConfig(max_agents=8, max_lanes=24, lane_points=7, route_points=6),
                            synthetic=tiny_source(), cache_dir=tmp_path)
    assert other.cache.key != mod.cache.key
    other.setup("validate")
    assert len(calls) == 2
    assert SceneDataModule(source="synthetic", features=SMALL, synthetic=tiny_source(generator={"noise": 0.1}),
                           cache_dir=tmp_path).cache.key != mod.cache.key
    # more scenes in a split: same cache folder, new manifest, only the new scenes built
    calls.clear()
    SceneDataModule(source="synthetic", features=SMALL, synthetic=tiny_source(num_val=3), cache_dir=tmp_path).setup("validate")
    assert calls == [("intersection", 1_000_000)]


def _kind_seed(key: str) -> tuple[str, int]:
    _, kind, seed = key.split("-")
    return kind, int(seed)


def test_kind_filter_synthetic(tmp_path, monkeypatch):
    calls: list = []
    monkeypatch.setattr(sources, "generate_synthetic", fake_generator(calls))
    mod = SceneDataModule(source="synthetic", features=SMALL, synthetic=tiny_source(), cache_dir=tmp_path, kind="street")
    mod.setup("test")
    assert {k for k, _ in calls} == {"street"} and len(mod.datasets["test"]) == 3
    assert (next(iter(mod.test_dataloader())).kind == list(ScenarioKind).index(ScenarioKind.STREET)).all()
    with pytest.raises(ValueError, match="not among"):
        SceneDataModule(synthetic=SyntheticSource(kinds=["highway"], mix=[1.0]), kind="street", cache_dir=tmp_path)


def test_av2_source_round_trip(tmp_path, av2_samples_dir):
    av2 = AV2Source(root=str(av2_samples_dir), train_split="", val_split="", test_split="")
    mod = SceneDataModule(source="av2", av2=av2, cache_dir=tmp_path, batch_size=2, eval_batch_size=4)
    mod.setup("test")
    batch = next(iter(mod.test_dataloader()))
    from mind.data.index import ScenarioIndex

    index = ScenarioIndex(av2_samples_dir)
    scs = [index.load_id(k) for k in mod.datasets["test"].scene_keys]
    direct = build_scene_inputs(scs, FeatureConfig())
    for f in fields(SceneInputs):
        torch.testing.assert_close(getattr(batch, f.name), getattr(direct, f.name), atol=1e-5, rtol=1e-6, msg=f.name)
    # every sample is an intersection scene: a highway-only run has nothing to evaluate
    with pytest.raises(ValueError, match="no scenes of kind 'highway'"):
        SceneDataModule(source="av2", av2=av2, cache_dir=tmp_path, kind="highway").setup("test")
    with pytest.raises(FileNotFoundError):
        SceneDataModule(source="av2", av2=AV2Source(root=str(tmp_path / "missing")), cache_dir=tmp_path).setup("test")


def test_corrupt_cache_file_names_file(tmp_path):
    cache = FeatureCache(tmp_path, "k-" + config_hash({"a": 1}))
    x = build_scene_inputs([make_scene(base_specs())], SMALL)
    path = cache.save("scene-1", x)
    y = cache.load("scene-1")
    for f in fields(SceneInputs):
        torch.testing.assert_close(getattr(y, f.name), getattr(x, f.name), atol=1e-5, rtol=1e-6)
    path.write_bytes(path.read_bytes()[:100])
    with pytest.raises(ValueError, match="scene-1.pt: unreadable feature cache file"):
        cache.load("scene-1")
    with pytest.raises(ValueError, match="must match"):
        cache.scene_path("../escape")


def test_config_files_instantiate(tmp_path):
    with initialize_config_dir(config_dir=str(CONF_DIR / "data"), version_base="1.3"):
        for name in ("synthetic", "av2"):
            cfg = compose(config_name=name, overrides=[f"cache_dir={tmp_path}"])
            mod = instantiate(cfg)
            assert isinstance(mod, SceneDataModule) and mod.source == name
            assert mod.features == FeatureConfig()
            assert isinstance(mod.synthetic, SyntheticSource) and isinstance(mod.av2, AV2Source)
        cfg = compose(config_name="av2", overrides=[f"cache_dir={tmp_path}"])
        assert cfg.av2.test_split == "val"
        with pytest.raises(Exception, match="max_agents"):
            instantiate(compose(config_name="synthetic", overrides=["features.max_agents=0"]))


def test_real_synthetic_generator(tmp_path):
    try:
        synthetic = importlib.import_module("mind.data.synthetic")
        synthetic.generate_scenario  # noqa: B018
    except (ImportError, AttributeError) as err:
        pytest.skip(f"synthetic generator not available yet: {err}")
    src = SyntheticSource(num_train=3, num_val=1, num_test=1)
    mod = SceneDataModule(source="synthetic", synthetic=src, cache_dir=tmp_path, batch_size=3)
    mod.setup("fit")
    batch = next(iter(mod.train_dataloader()))
    assert batch.batch_size == 3 and bool(batch.agent_mask[:, 0].all())
    assert sorted(batch.kind.tolist()) == sorted(list(ScenarioKind).index(ScenarioKind(k)) for k in src.kinds)
    assert (batch.agent_mask.sum(1) > 1).all() and (batch.lane_mask.sum(1) > 0).all()
