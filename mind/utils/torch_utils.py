"""Small torch helpers shared across stages."""

from __future__ import annotations

import torch


def module_device(module: object) -> torch.device:
    """Device of a module's first parameter (or buffer); CPU for parameter-free callables."""
    if isinstance(module, torch.nn.Module):
        tensor = next(module.parameters(), None)
        if tensor is None:
            tensor = next(module.buffers(), None)
        if tensor is not None:
            return tensor.device
    return torch.device("cpu")
