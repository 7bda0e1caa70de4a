"""The map-token encodings kept across calls (:class:`mind.model.map_cache.CachedMapPredictor`)."""

from __future__ import annotations

import pytest
import torch
from model_configs import tiny_net
from scene_factory import make_scene_inputs

from mind.model.map_cache import CachedMapPredictor
from mind.model.network import NetworkConfig, ScenePredictor
from mind.utils import rows as rows_mod


def _net(seed: int = 0) -> ScenePredictor:
    torch.manual_seed(seed)
    cfg = {k: v for k, v in tiny_net(num_neighbors=5)["config"].items() if k != "_target_"}
    return ScenePredictor(NetworkConfig(**cfg)).eval()


def _encoded_tokens(net: ScenePredictor) -> list[int]:
    counts: list[int] = []
    net.lane_encoder.register_forward_hook(lambda m, args, out: counts.append(out.reshape(-1, out.shape[-1]).shape[0]))
    return counts


def _assert_same(a, b) -> None:
    for name in ("means", "covs", "logits"):
        torch.testing.assert_close(getattr(a, name), getattr(b, name), atol=1e-5, rtol=1e-5)


def test_cached_calls_equal_the_plain_forward_and_encode_each_token_once() -> None:
    """Two calls over one map (the second with the tokens reordered and two new ones, as the next
    planning cycle sees them): the predictions equal the plain forward's, and only tokens never
    seen before are encoded."""
    net = _net()
    first = make_scene_inputs(batch=3, agents=5, lanes=8, seed=1)
    extra = make_scene_inputs(batch=3, agents=5, lanes=8, seed=2)
    order = torch.randperm(8, generator=torch.Generator().manual_seed(0))
    # next cycle: six old tokens in a new order and two tokens of another map
    lane_points = torch.cat([first.lane_points[:, order[:6]], extra.lane_points[:, :2]], 1)
    lane_attr = torch.cat([first.lane_attr[:, order[:6]], extra.lane_attr[:, :2]], 1)
    second = extra.replace(lane_points=lane_points, lane_attr=lane_attr, lane_mask=torch.ones_like(extra.lane_mask))
    cached = CachedMapPredictor(net)
    with torch.no_grad():
        plain = [net(first), net(second)]
        counts = _encoded_tokens(net)
        out = [cached(first), cached(second)]
    for a, b in zip(out, plain):
        _assert_same(a, b)
    distinct_first = len(torch.unique(torch.cat([first.lane_points.flatten(2), first.lane_attr], -1).flatten(0, 1), dim=0))
    assert counts[0] == distinct_first
    new_second = torch.cat([extra.lane_points[:, :2].flatten(2), extra.lane_attr[:, :2]], -1).flatten(0, 1)
    assert counts[1] == len(torch.unique(new_second, dim=0))
    assert cached.misses == counts[0] + counts[1] and cached.hits > 0


def test_a_weight_change_drops_the_stored_encodings() -> None:
    net, other = _net(0), _net(1)
    scene = make_scene_inputs(batch=2, agents=4, lanes=6, seed=3)
    cached = CachedMapPredictor(net)
    with torch.no_grad():
        cached(scene)
        net.load_state_dict(other.state_dict())
        _assert_same(cached(scene), other(scene))
        next(net.lane_encoder.parameters()).add_(0.5)  # an in-place update, as an optimiser step
        _assert_same(cached(scene), net(scene))
        first = next(net.lane_encoder.parameters())
        first.data = first.data * 0.5  # a replaced tensor
        _assert_same(cached(scene), net(scene))
        net.lane_encoder = other.lane_encoder  # a replaced map encoder
        _assert_same(cached(scene), net(scene))
        # weights outside the map encoder do not make the stored encodings: they are kept
        misses = cached.misses
        next(net.fusion.parameters()).add_(0.5)
        _assert_same(cached(scene), net(scene))
        assert cached.misses == misses and cached.hits > 0


def test_the_cache_is_bounded_and_never_guesses_on_a_collision(monkeypatch) -> None:
    net = _net()
    scenes = [make_scene_inputs(batch=1, agents=4, lanes=6, seed=s) for s in range(3)]
    cached = CachedMapPredictor(net, max_tokens=8)
    with torch.no_grad():
        for s in scenes:
            _assert_same(cached(s), net(s))
            assert cached._bits.shape[0] <= 8
        # keys that give every token one: the cache must fall back to the plain path
        with monkeypatch.context() as patch:
            patch.setattr(rows_mod, "row_keys", lambda bits: torch.zeros(bits.shape[0], dtype=torch.int64))
            cached.clear()
            _assert_same(cached(scenes[0]), net(scenes[0]))
        # more distinct tokens in one call than the cache holds: encoded, not stored
        small = CachedMapPredictor(net, max_tokens=2)
        _assert_same(small(scenes[1]), net(scenes[1]))
        assert small._bits is None or small._bits.shape[0] <= 2


def test_training_and_autocast_calls_take_the_plain_path() -> None:
    net = _net().train()
    scene = make_scene_inputs(batch=2, agents=4, lanes=6, seed=4)
    cached = CachedMapPredictor(net)
    out = cached(scene)
    out.means.sum().backward()
    assert cached.misses == 0 and next(net.lane_encoder.parameters()).grad is not None
    with torch.no_grad(), torch.autocast("cpu", dtype=torch.bfloat16):
        cached(scene)
    assert cached.misses == 0 and cached._feat is None


def test_the_wrapper_is_on_the_network_s_device_and_takes_empty_maps() -> None:
    from mind.utils.torch_utils import module_device

    net = _net()
    assert module_device(CachedMapPredictor(_net().to("meta"))) == torch.device("meta")
    scene = make_scene_inputs(batch=2, agents=4, lanes=6, seed=5)
    empty = scene.replace(lane_points=scene.lane_points[:, :0], lane_attr=scene.lane_attr[:, :0],
                          lane_pose=scene.lane_pose[:, :0], lane_mask=scene.lane_mask[:, :0],
                          rpe=scene.rpe[:, :4, :4])
    with torch.no_grad():
        _assert_same(CachedMapPredictor(net)(empty), net(empty))
    with pytest.raises(TypeError, match="ScenePredictor"):
        CachedMapPredictor(torch.nn.Linear(2, 2))
