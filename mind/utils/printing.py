"""Pretty-print a resolved Hydra config as a tree (rich)."""

from __future__ import annotations

from omegaconf import DictConfig, OmegaConf
from rich.console import Console
from rich.syntax import Syntax
from rich.tree import Tree


def print_config_tree(cfg: DictConfig, resolve: bool = True, console: Console | None = None) -> Tree:
    """Print every top-level group of ``cfg`` as a branch with its YAML; returns the tree."""
    tree = Tree("config", guide_style="dim")
    for key, value in cfg.items():
        branch = tree.add(f"[bold]{key}")
        if isinstance(value, DictConfig):
            text = OmegaConf.to_yaml(value, resolve=resolve)
        else:
            text = str(value)
        branch.add(Syntax(text, "yaml", theme="ansi_dark", word_wrap=True))
    (console or Console()).print(tree)
    return tree
