"""The resumable train loader: an epoch order that is a function of ``(seed, epoch)`` and a loader
whose place in its epochs goes into checkpoints, so a resumed run sees exactly the batches an
uninterrupted one would.
"""

from __future__ import annotations

import signal
from collections.abc import Iterator, Mapping
from typing import Any

from lightning.fabric.utilities.seed import pl_worker_init_function
from torch.utils.data import DataLoader, Dataset, DistributedSampler


class EpochShuffleSampler(DistributedSampler):
    """Train order that is a function of ``(seed, epoch)``: epoch ``e`` is ``randperm`` seeded by ``seed + e``.

    A :class:`~torch.utils.data.DistributedSampler` (``num_replicas`` processes, this one's shard;
    ``num_replicas=1`` is the whole dataset), so Lightning's DDP keeps it instead of wrapping it.
    ``skip(n)`` drops the first ``n`` indices of the next iteration only, so a resumed run
    continues an epoch where it stopped.
    """

    def __init__(self, dataset: Dataset, seed: int, num_replicas: int = 1, rank: int = 0) -> None:
        super().__init__(dataset, num_replicas=num_replicas, rank=rank, shuffle=True, seed=int(seed), drop_last=False)
        self._skip = 0

    def skip(self, num_indices: int) -> None:
        """Start the next iteration ``num_indices`` indices into this epoch's order."""
        if num_indices < 0:
            raise ValueError(f"EpochShuffleSampler.skip: expected a count >= 0, got {num_indices}")
        self._skip = int(num_indices)

    def __iter__(self) -> Iterator[int]:
        indices = list(super().__iter__())
        start, self._skip = self._skip, 0
        return iter(indices[start:])


class ResumableDataLoader(DataLoader):
    """A train loader over an :class:`EpochShuffleSampler` whose place in its epochs goes into checkpoints.

    The loader numbers its epochs itself: each iteration that hands out a batch is the next epoch
    and sets the sampler's epoch (Lightning's own ``set_epoch`` is one ahead after a resume from
    an epoch-end checkpoint in step-limited runs). ``state_dict()`` is ``{"epoch", "consumed"}``:
    the epoch being iterated (-1 before the first) and the batches handed out in it, which is the
    number trained on, since Lightning does not prefetch from a sized loader (worker prefetching
    happens behind this count). After ``load_state_dict`` an unfinished epoch continues from its
    next batch (the consumed ones are skipped without being loaded), a finished one is followed
    by the next epoch. Lightning saves and restores this state for a train loader that has it
    (checkpoint key ``loops.fit_loop.state_dict.combined_loader``); :class:`SceneDataModule` does too.
    """

    _epoch: int = -1  # epoch being iterated
    _consumed: int = 0  # batches of it handed out
    _resume_from: int | None = None  # batch at which a restored, unfinished epoch continues

    @property
    def shuffle_sampler(self) -> EpochShuffleSampler:
        if not isinstance(self.sampler, EpochShuffleSampler):
            raise TypeError(f"ResumableDataLoader needs an EpochShuffleSampler, got {type(self.sampler).__name__}")
        return self.sampler

    def __iter__(self) -> Iterator[Any]:
        # a generator: nothing below runs (and no epoch is counted) until the first batch is asked for
        sampler = self.shuffle_sampler
        if self._resume_from is not None:
            start, self._resume_from = self._resume_from, None
        else:
            self._epoch, start = self._epoch + 1, 0
        sampler.set_epoch(self._epoch)
        sampler.skip(start * int(self.batch_size or 1))
        self._consumed = start
        for batch in super().__iter__():
            self._consumed += 1
            yield batch

    def state_dict(self) -> dict[str, int]:
        return {"epoch": self._epoch, "consumed": self._consumed}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        key = "checkpoint key loops.fit_loop.state_dict.combined_loader (train loader state)"
        try:
            epoch, consumed = int(state["epoch"]), int(state["consumed"])
        except (KeyError, TypeError, ValueError) as err:
            raise ValueError(f"{key}: expected {{'epoch': int, 'consumed': int}}, got {state!r}") from err
        if epoch < -1 or not 0 <= consumed <= len(self):
            raise ValueError(
                f"{key}: epoch {epoch}, consumed {consumed} is outside the {len(self)} batches of this train "
                "loader (another dataset or batch size?)"
            )
        self._epoch, self._consumed = epoch, consumed
        self._resume_from = consumed if epoch >= 0 and consumed < len(self) else None


def quiet_worker_init(worker_id: int) -> None:
    """DataLoader workers leave SIGINT/SIGTERM to the main process, which stops training cleanly
    and then shuts them down (a Ctrl-C reaches the whole process group); seeds as Lightning does."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    pl_worker_init_function(worker_id)
