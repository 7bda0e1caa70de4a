"""Train loader: order a function of (seed, epoch), state round trips mid-epoch and at epoch ends."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from test_datamodule import SMALL, fake_generator, tiny_source

import mind.data.sources as sources
from mind.data.datamodule import SceneDataModule
from mind.data.loaders import EpochShuffleSampler


@pytest.fixture
def make_module(tmp_path: Path, monkeypatch):
    """Modules over the same 6 hand-made train scenes (3 batches of 2 per epoch)."""
    monkeypatch.setattr(sources, "generate_synthetic", fake_generator([]))

    def make(shuffle_seed: int = 7) -> SceneDataModule:
        mod = SceneDataModule(source="synthetic", features=SMALL, synthetic=tiny_source(num_train=6),
                              cache_dir=tmp_path, batch_size=2, shuffle_seed=shuffle_seed)
        mod.setup("fit")
        return mod

    return make


def _epoch(loader) -> list[torch.Tensor]:
    """One pass over ``loader``: each batch identified by its agent histories."""
    return [batch.agent_hist for batch in loader]


def _same(a: list[torch.Tensor], b: list[torch.Tensor]) -> bool:
    return len(a) == len(b) and all(torch.equal(x, y) for x, y in zip(a, b))


def test_train_order_is_a_function_of_seed_and_epoch(make_module) -> None:
    first, again, other = make_module().train_dataloader(), make_module().train_dataloader(), make_module(8).train_dataloader()
    e0, e1 = _epoch(first), _epoch(first)
    assert len(e0) == 3 and _same(_epoch(again), e0) and _same(_epoch(again), e1)
    assert not _same(e0, e1)  # each epoch is shuffled anew
    assert not _same(_epoch(other), e0)  # and the seed matters
    assert first.state_dict() == {"epoch": 1, "consumed": 3}


@pytest.mark.parametrize(("consumed", "expected"), [(1, "rest of epoch 1"), (3, "epoch 2")])
def test_loader_state_resumes_where_it_stopped(make_module, consumed: int, expected: str) -> None:
    straight = make_module().train_dataloader()
    _epoch(straight)
    epoch1, epoch2, epoch3 = _epoch(straight), _epoch(straight), _epoch(straight)

    stopped = make_module().train_dataloader()
    _epoch(stopped)
    it = iter(stopped)
    for _ in range(consumed):
        next(it)
    state = stopped.state_dict()
    assert state == {"epoch": 1, "consumed": consumed}

    # through the loader (Lightning's fit loop) and through the data module before its loader exists
    for resumed in (make_module().train_dataloader(), None):
        if resumed is None:
            mod = make_module()
            mod.load_state_dict({"train_loader": state})
            resumed = mod.train_dataloader()
        else:
            resumed.load_state_dict(state)
        rest = _epoch(resumed)
        assert _same(rest, epoch1[consumed:] if consumed < 3 else epoch2), expected
        assert _same(_epoch(resumed), epoch2 if consumed < 3 else epoch3)


def test_data_module_state_names_the_bad_checkpoint_entry(make_module) -> None:
    loader = make_module().train_dataloader()
    with pytest.raises(ValueError, match=r"combined_loader.*consumed 9 is outside the 3 batches"):
        loader.load_state_dict({"epoch": 0, "consumed": 9})
    with pytest.raises(ValueError, match=r"combined_loader.*expected \{'epoch': int, 'consumed': int\}"):
        loader.load_state_dict({"position": 2})


def test_iterating_data_leaves_the_global_rng_alone(make_module) -> None:
    mod = make_module()
    torch.manual_seed(0)
    before = torch.get_rng_state()
    _epoch(mod.train_dataloader())
    _epoch(mod.val_dataloader())
    assert torch.equal(torch.get_rng_state(), before)  # dropout masks do not depend on data iteration


def test_sampler_shards_one_epoch_between_processes(make_module) -> None:
    dataset = make_module().datasets["train"]
    shards = [list(EpochShuffleSampler(dataset, seed=7, num_replicas=2, rank=r)) for r in (0, 1)]
    assert sorted(shards[0] + shards[1]) == list(range(6)) and len(shards[0]) == 3
    whole = list(EpochShuffleSampler(dataset, seed=7))
    assert shards[0] == whole[0::2] and shards[1] == whole[1::2]
