"""Network output: K joint future scenes with a positional Gaussian per agent and step."""

from __future__ import annotations

from dataclasses import dataclass, fields

import torch


@dataclass(frozen=True)
class JointPrediction:
    """K joint scenes for a batch.

    Attributes:
        means: float32 ``[B, K, A, F, 2]`` metres, in each agent's local frame
            (``SceneInputs.agent_pose``) unless converted with :meth:`to_scene_frame`.
        covs: float32 ``[B, K, A, F, 2, 2]`` positional covariance, same frame, SPD.
        logits: float32 ``[B, K]`` scene scores; ``probs`` is their softmax.
    """

    means: torch.Tensor
    covs: torch.Tensor
    logits: torch.Tensor

    @property
    def probs(self) -> torch.Tensor:
        return torch.softmax(self.logits, dim=-1)

    @property
    def num_modes(self) -> int:
        return int(self.means.shape[1])

    def to(self, device: torch.device | str) -> JointPrediction:
        return JointPrediction(**{f.name: getattr(self, f.name).to(device) for f in fields(self)})

    def to_scene_frame(self, agent_pose: torch.Tensor) -> JointPrediction:
        """Rotate/translate local-frame outputs into the scene frame.

        Args:
            agent_pose: ``[B, A, 3]`` (x, y, yaw) of each agent in the scene frame.
        """
        c, s = torch.cos(agent_pose[..., 2]), torch.sin(agent_pose[..., 2])
        rot = torch.stack([torch.stack([c, -s], -1), torch.stack([s, c], -1)], -2)  # [B, A, 2, 2]
        rot = rot[:, None, :, None]  # [B, 1, A, 1, 2, 2]
        means = (rot @ self.means.unsqueeze(-1)).squeeze(-1) + agent_pose[:, None, :, None, :2]
        covs = rot @ self.covs @ rot.transpose(-1, -2)
        return JointPrediction(means=means, covs=covs, logits=self.logits)
