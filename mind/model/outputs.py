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

    def validate(self) -> JointPrediction:
        """Check the shapes and dtypes of the three fields; raise ``ValueError`` naming the field.

        ``means`` gives ``B, K, A, F``; ``covs`` must be ``[B, K, A, F, 2, 2]`` and ``logits``
        ``[B, K]``, all floating point. Only shapes and dtypes are read (no pass over the values),
        so the predictors call it on every forward.

        Returns:
            ``self``.
        Raises:
            ValueError: ``JointPrediction.<field>: shape (...), expected [B, K, A, F, 2] ...``.
        """
        for name in ("means", "covs", "logits"):
            value = getattr(self, name)
            if not isinstance(value, torch.Tensor):
                raise ValueError(f"JointPrediction.{name}: expected a torch.Tensor, got {type(value).__name__}")
            if not value.dtype.is_floating_point:
                raise ValueError(f"JointPrediction.{name}: dtype {value.dtype}, expected a floating dtype")
        shape = tuple(self.means.shape)
        if len(shape) != 5 or shape[-1] != 2:
            raise ValueError(f"JointPrediction.means: shape {shape}, expected [B, K, A, F, 2]")
        b, k, a, f = shape[:4]
        for name, dims, want in (("covs", "B, K, A, F, 2, 2", (b, k, a, f, 2, 2)), ("logits", "B, K", (b, k))):
            got = tuple(getattr(self, name).shape)
            if got != want:
                raise ValueError(f"JointPrediction.{name}: shape {got}, expected [{dims}] = {want}")
        return self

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
