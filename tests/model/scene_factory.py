"""Random-but-valid :class:`SceneInputs` and a tiny DataModule over them, for model tests.

Scenes are built from poses in the scene frame: agents drive constant-turn-rate arcs (history
and future consistent with their pose), lanes are short arcs, and the RPE is computed from
the token poses with :func:`mind.data.features.relative_pose_encoding`, so every local-frame
field is consistent with the poses.
"""

from __future__ import annotations

import math
from dataclasses import fields

import lightning as L
import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset

from mind.data.batch import LANE_ATTR_DIM, SceneInputs
from mind.data.features import relative_pose_encoding
from mind.types import DT_S

NUM_ROUTE_POINTS = 16


def _arc(speed: np.ndarray, yaw_rate: np.ndarray, steps: np.ndarray) -> np.ndarray:
    """Positions ``[..., T, 2]`` and headings ``[..., T]`` of constant turn-rate motion from the origin."""
    t = steps * DT_S
    w = yaw_rate[..., None]
    v = speed[..., None]
    small = np.abs(w) < 1e-4
    ws = np.where(small, 1.0, w)
    x = np.where(small, v * t, v / ws * np.sin(w * t))
    y = np.where(small, 0.5 * v * w * t * t, v / ws * (1 - np.cos(w * t)))
    return np.stack([x, y], -1), w * t


def make_scene_inputs(
    batch: int = 2,
    agents: int = 6,
    lanes: int = 8,
    hist_steps: int = 50,
    fut_steps: int = 60,
    lane_points: int = 10,
    seed: int = 0,
    padding: bool = True,
) -> SceneInputs:
    """A batch of consistent random scenes (ego at index 0, at the scene-frame origin)."""
    rng = np.random.default_rng(seed)
    b, a, ln = batch, agents, lanes
    pose = np.zeros((b, a, 3))
    pose[:, 1:, :2] = rng.uniform(-40, 40, (b, a - 1, 2))
    pose[:, 1:, 2] = rng.uniform(-math.pi, math.pi, (b, a - 1))
    speed = rng.uniform(0.5, 12.0, (b, a))
    yaw_rate = rng.uniform(-0.15, 0.15, (b, a))
    hist_xy, hist_yaw = _arc(speed, yaw_rate, np.arange(-hist_steps + 1, 1))
    fut_xy, _ = _arc(speed, yaw_rate, np.arange(1, fut_steps + 1))
    vel = np.stack([speed[..., None] * np.cos(hist_yaw), speed[..., None] * np.sin(hist_yaw)], -1)
    hist = np.concatenate(
        [hist_xy, np.cos(hist_yaw)[..., None], np.sin(hist_yaw)[..., None], vel, np.ones_like(hist_yaw)[..., None]],
        -1,
    )
    agent_mask = np.ones((b, a), bool)
    fut_valid = np.ones((b, a, fut_steps), bool)
    lane_mask = np.ones((b, ln), bool)
    if padding:
        agent_mask[:, a - 1] = False  # last agent is padding
        agent_mask[0, a - 2] = False
        lane_mask[:, ln - 1] = False
        first_obs = rng.integers(0, hist_steps - 2, (b, a))
        obs = np.arange(hist_steps)[None, None] >= first_obs[..., None]
        hist = hist * obs[..., None]
        hist[..., 6] = obs
        fut_valid[:, 1, fut_steps // 2 :] = False  # a track that ends early
    hist[~agent_mask] = 0.0
    fut_valid &= agent_mask[..., None]
    fut_xy = fut_xy * fut_valid[..., None]
    lane_pose = np.stack(
        [rng.uniform(-50, 50, (b, ln)), rng.uniform(-50, 50, (b, ln)), rng.uniform(-math.pi, math.pi, (b, ln))], -1
    )
    lane_xy, lane_yaw = _arc(np.full((b, ln), 20.0), rng.uniform(-0.2, 0.2, (b, ln)), np.arange(lane_points) / 2.0)
    lane_dir = np.stack([np.cos(lane_yaw), np.sin(lane_yaw)], -1)
    lane_feat = np.concatenate([lane_xy, lane_dir], -1) * lane_mask[..., None, None]
    lane_attr = rng.integers(0, 2, (b, ln, LANE_ATTR_DIM)).astype(float)
    lane_attr[..., 3] = rng.uniform(3, 4, (b, ln))  # width_m
    lane_attr *= lane_mask[..., None]
    route_xy, _ = _arc(np.full(b, 10.0), yaw_rate[:, 0], np.arange(NUM_ROUTE_POINTS) * 3.0)
    scored = agent_mask.copy()
    scored[:, 2:] &= rng.uniform(size=(b, a - 2)) < 0.5
    scored[:, 1] = False  # the early-ending track is not scored
    token_pose = torch.from_numpy(np.concatenate([pose, lane_pose], 1)).float()
    f32 = lambda x: torch.from_numpy(np.asarray(x, np.float32))  # noqa: E731
    return SceneInputs(
        agent_hist=f32(hist),
        agent_type=torch.from_numpy(rng.integers(0, 4, (b, a))).long() * torch.from_numpy(agent_mask),
        agent_pose=f32(pose),
        agent_mask=torch.from_numpy(agent_mask),
        agent_track_index=torch.where(torch.from_numpy(agent_mask), torch.arange(a).expand(b, a), -1),
        lane_points=f32(lane_feat),
        lane_attr=f32(lane_attr),
        lane_pose=f32(lane_pose),
        lane_mask=torch.from_numpy(lane_mask),
        rpe=relative_pose_encoding(token_pose, torch.from_numpy(np.concatenate([agent_mask, lane_mask], 1))),
        route_points=f32(route_xy),
        route_mask=torch.ones(b, dtype=torch.bool),
        fut_pos=f32(fut_xy),
        fut_valid=torch.from_numpy(fut_valid),
        scored_mask=torch.from_numpy(scored),
        origin=torch.zeros(b, 3, dtype=torch.float64),
        kind=torch.zeros(b, dtype=torch.long),
    )


def collate_scenes(items: list[SceneInputs]) -> SceneInputs:
    """Concatenate single-scene :class:`SceneInputs` along the batch dimension."""
    return SceneInputs(**{f.name: torch.cat([getattr(x, f.name) for x in items]) for f in fields(SceneInputs)})


class RandomSceneDataset(Dataset):
    """``size`` fixed random scenes (each a batch-1 :class:`SceneInputs`)."""

    def __init__(self, size: int, agents: int, lanes: int, seed: int) -> None:
        self.scenes = [make_scene_inputs(1, agents, lanes, seed=seed + i) for i in range(size)]

    def __len__(self) -> int:
        return len(self.scenes)

    def __getitem__(self, i: int) -> SceneInputs:
        return self.scenes[i]


class ResumableLoader:
    """Deterministic shuffled batches, with ``state_dict`` so Lightning resumes mid-epoch exactly.

    The order of epoch ``e`` is a permutation seeded by ``seed + e``. The state counts the
    batches handed out in the current epoch (Lightning does not prefetch from a sized loader,
    so that is the number of batches trained on).
    """

    def __init__(self, dataset: Dataset, batch_size: int, seed: int) -> None:
        self.dataset, self.batch_size, self.seed = dataset, batch_size, seed
        self.epoch, self.yielded = -1, 0  # epoch being iterated, batches handed out in it
        self._resume: tuple[int, int] | None = None

    def __len__(self) -> int:
        return math.ceil(len(self.dataset) / self.batch_size)

    def __iter__(self):
        if self._resume is not None:
            (self.epoch, start), self._resume = self._resume, None
        else:
            self.epoch, start = self.epoch + 1, 0
        order = torch.randperm(len(self.dataset), generator=torch.Generator().manual_seed(self.seed + self.epoch))
        self.yielded = start
        for i in range(start, len(self)):
            idx = order[i * self.batch_size : (i + 1) * self.batch_size].tolist()
            self.yielded = i + 1
            yield collate_scenes([self.dataset[j] for j in idx])

    def state_dict(self) -> dict[str, int]:
        return {"epoch": self.epoch, "consumed": self.yielded}

    def load_state_dict(self, state: dict[str, int]) -> None:
        epoch, consumed = int(state["epoch"]), int(state["consumed"])
        if consumed >= len(self):  # saved at the end of an epoch: the next iteration starts a new one
            self.epoch, self._resume = epoch, None
        else:
            self._resume = (epoch, consumed)


class RandomSceneDataModule(L.LightningDataModule):
    """Tiny DataModule of random scenes (train order deterministic and resumable)."""

    def __init__(
        self, num_train: int = 8, num_val: int = 4, batch_size: int = 2, agents: int = 5, lanes: int = 6, seed: int = 0
    ) -> None:
        super().__init__()
        self.num_train, self.num_val, self.batch_size = num_train, num_val, batch_size
        self.agents, self.lanes, self.seed = agents, lanes, seed

    def setup(self, stage: str | None = None) -> None:
        self.train_set = RandomSceneDataset(self.num_train, self.agents, self.lanes, self.seed)
        self.val_set = RandomSceneDataset(self.num_val, self.agents, self.lanes, self.seed + 10_000)

    def train_dataloader(self) -> ResumableLoader:
        return ResumableLoader(self.train_set, self.batch_size, self.seed)

    def val_dataloader(self) -> DataLoader:
        return DataLoader(self.val_set, batch_size=self.batch_size, collate_fn=collate_scenes)
