"""The sequences a task evaluates: the first ``num`` sequences of a kind in one split of the data config."""

from __future__ import annotations

import logging
from collections.abc import Iterator

from hydra.utils import instantiate
from omegaconf import DictConfig

from mind.data.scenario import Scenario, ScenarioError
from mind.types import ScenarioKind

log = logging.getLogger(__name__)


def split_sequences(
    data_cfg: DictConfig,
    kind: str | None,
    num: int,
    split: str = "test",
    skipped: list[tuple[str, str]] | None = None,
) -> Iterator[Scenario]:
    """The first ``num`` sequences of ``kind`` (``None``: all kinds) of one split of the data config.

    Synthetic data: the ``split`` seeds of ``data.synthetic`` (``plan(split, kind)``), generated on
    the fly. AV2: the scenarios of ``data.av2.<split>_split`` under ``data.av2.root`` whose kind
    matches, in id order; unreadable scenarios are skipped with a warning and, when ``skipped`` is
    given, appended to it as ``(scenario id, reason)``. ``split`` is ``test`` for Table II and
    ``val`` to choose settings (e.g. ``planner.tree.beta``) apart from it.

    Raises:
        ValueError: the split holds fewer than ``num`` sequences of ``kind``.
    """
    source = str(data_cfg.get("source", "synthetic"))
    kind = None if kind is None else ScenarioKind.parse(kind).value
    if source == "synthetic":
        from mind.data.sources import generate_synthetic

        synthetic = instantiate(data_cfg.synthetic)
        plan = synthetic.plan(split, kind)
        if len(plan) < num:
            raise ValueError(
                f"task.num_sequences={num}: the synthetic {split} split has only {len(plan)} sequences of kind "
                f"{kind!r} (data.synthetic.num_{split})"
            )
        for k, seed in plan[:num]:
            yield generate_synthetic(k, seed, synthetic.generator)
        return
    if source != "av2":
        raise ValueError(f"data.source: expected 'synthetic' or 'av2', got {source!r}")
    from mind.data.av2 import load_scenario
    from mind.data.index import ScenarioIndex

    av2 = instantiate(data_cfg.av2)
    folder = getattr(av2, f"{split}_split")
    index = ScenarioIndex(av2.root, splits=[folder])
    found = 0
    for entry in index:
        try:
            scenario = load_scenario(entry.folder)
        except (ScenarioError, FileNotFoundError, ValueError) as err:
            log.warning("skipping %s: %s", entry.folder, err)
            if skipped is not None:
                skipped.append((entry.scenario_id, f"{entry.folder}: {err}"))
            continue
        if kind is not None and scenario.kind.value != kind:
            continue
        yield scenario
        found += 1
        if found == num:
            return
    raise ValueError(
        f"task.num_sequences={num}: {av2.root} split {folder!r} has only {found} readable sequences of "
        f"kind {kind!r}"
    )
