"""Shared helpers of the data tests."""

from __future__ import annotations

import shutil
from pathlib import Path


def copy_scenario(src: Path, dst: Path) -> Path:
    """A writable copy of one AV2 scenario folder (the shared samples are read-only)."""
    shutil.copytree(src, dst)
    for f in dst.iterdir():
        f.chmod(0o644)
    dst.chmod(0o755)
    return dst
