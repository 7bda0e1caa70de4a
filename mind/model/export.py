"""Ship a trained network: a training checkpoint without its optimiser, loops and loader state.

    python -m mind.model.export outputs/train/<run>/checkpoints/last.ckpt checkpoints/mind_planner.ckpt

A Lightning ``last.ckpt`` carries everything an exact resume needs (weights, optimiser moments,
scheduler, loop and loader positions, RNG states): about three times the weights. The exported file
keeps what :func:`mind.model.lit_module.load_predictor` reads (the network's weights and its
hyper-parameters) plus the step and epoch it was taken at, loads with ``torch.load(weights_only=True)``,
and is checked before it is kept: the network built from it has bitwise the source's weights.
"""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path
from typing import Any

import torch

from mind.model.lit_module import load_checkpoint_file, load_predictor

SHIPPED_KEYS = ("state_dict", "hyper_parameters", "epoch", "global_step", "pytorch-lightning_version")


def export_checkpoint(src: str | Path, dst: str | Path) -> dict[str, Any]:
    """Write the shipped form of checkpoint ``src`` to ``dst`` (atomically) and return what it holds:
    ``global_step``, ``epoch``, ``parameters`` (count) and ``bytes`` (of both files).

    Raises :class:`~mind.model.lit_module.CheckpointError` (or ``FileNotFoundError``) naming ``src``
    when it is not a readable training checkpoint of a network, and ``ValueError`` when ``dst`` is
    ``src`` or the written file does not rebuild the same network.
    """
    src, dst = Path(src), Path(dst)
    if dst.exists() and src.exists() and os.path.samefile(src, dst):
        raise ValueError(f"export destination {dst} is the source checkpoint itself")
    ckpt = load_checkpoint_file(src)
    shipped = {k: ckpt[k] for k in SHIPPED_KEYS if k in ckpt}
    shipped["state_dict"] = {k: v for k, v in ckpt["state_dict"].items() if k.startswith("net.")}
    dst.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=f".{dst.name}.", suffix=".tmp", dir=dst.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        torch.save(shipped, tmp)
        want = load_predictor(src).state_dict()
        try:
            got = load_predictor(tmp).state_dict()
        except Exception as err:
            raise ValueError(f"exported {dst} cannot be loaded back: {err}") from err
        if want.keys() != got.keys() or any(not torch.equal(want[k], got[k]) for k in want):
            raise ValueError(f"exported {dst} does not rebuild the network of {src}")
        os.chmod(tmp, 0o644)
        os.replace(tmp, dst)
    finally:
        tmp.unlink(missing_ok=True)
    return {"global_step": int(ckpt.get("global_step", -1)), "epoch": int(ckpt.get("epoch", -1)),
            "parameters": sum(v.numel() for v in got.values()), "bytes": (src.stat().st_size, dst.stat().st_size)}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("src", type=Path, help="training checkpoint (e.g. a run's checkpoints/last.ckpt)")
    parser.add_argument("dst", type=Path, help="shipped checkpoint to write (e.g. checkpoints/mind_planner.ckpt)")
    args = parser.parse_args(argv)
    info = export_checkpoint(args.src, args.dst)
    src_mb, dst_mb = (b / 2**20 for b in info["bytes"])
    print(f"{args.dst}: step {info['global_step']}, epoch {info['epoch']}, {info['parameters']:,} parameters, "
          f"{dst_mb:.2f} MB (source {src_mb:.2f} MB)")


if __name__ == "__main__":
    main()
