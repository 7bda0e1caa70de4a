"""Index of AV2-layout scenario folders (listing only; nothing is parsed at index time).

Two layouts are accepted under ``root``:

* AV2 dataset layout ``<root>/<split>/<scenario_id>/`` (splits such as ``train``, ``val``, ``test``);
* a flat folder of scenario folders ``<root>/<scenario_id>/`` (e.g. ``../shared/av2_samples``);
  such entries have ``split == ""``.

A child of ``root`` is a scenario folder when it holds ``scenario_<name>.parquet`` or
``log_map_archive_<name>.json`` (a folder with a map and no parquet is a bad scenario, reported
when it is loaded, not a split); any other child folder is a split whose child folders are all
taken as scenarios (one ``scandir`` per split, no per-scenario file checks, so listing 250k
scenarios stays fast).
"""

from __future__ import annotations

import logging
import os
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

from mind.data.av2 import MAP_FILE_PATTERN, SCENARIO_FILE_PATTERN, load_scenario
from mind.data.scenario import Scenario, ScenarioError

logger = logging.getLogger(__name__)

FLAT_SPLIT = ""


def _is_scenario_folder(path: str, name: str) -> bool:
    """A child of the root is a scenario folder when it holds its parquet or its map JSON (a
    scenario whose parquet is missing is still a scenario: a bad one, not a split)."""
    return os.path.isfile(os.path.join(path, SCENARIO_FILE_PATTERN.format(name))) or os.path.isfile(
        os.path.join(path, MAP_FILE_PATTERN.format(name))
    )


@dataclass(frozen=True)
class ScenarioEntry:
    """One indexed scenario.

    Attributes:
        scenario_id: folder name (AV2 uuid).
        split: split folder name, ``""`` for a flat folder.
        folder: the scenario folder.
    """

    scenario_id: str
    split: str
    folder: Path


@dataclass(frozen=True)
class LoadReport:
    """Result of :meth:`ScenarioIndex.load_all`.

    Attributes:
        scenarios: the scenarios that loaded, in index order.
        skipped: number of scenarios that failed to load.
        failures: ``(folder, reason)`` of each skipped scenario.
    """

    scenarios: tuple[Scenario, ...]
    skipped: int
    failures: tuple[tuple[Path, str], ...]


class ScenarioIndex(Sequence[ScenarioEntry]):
    """Sorted list of the scenario folders under ``root``.

    Args:
        root: data root (AV2 split layout or a flat folder of scenario folders).
        splits: keep only these splits (``None``: all; use ``""`` for flat entries).
    Raises:
        FileNotFoundError: ``root`` is not a folder.
    """

    def __init__(self, root: Path | str, splits: Sequence[str] | None = None) -> None:
        self.root = Path(root)
        if not self.root.is_dir():
            raise FileNotFoundError(f"{self.root}: scenario data root not found")
        wanted = None if splits is None else set(splits)
        entries: list[ScenarioEntry] = []
        with os.scandir(self.root) as children:
            dirs = sorted(
                (c for c in children if c.is_dir() and not c.name.startswith(".")), key=lambda c: c.name
            )
        for child in dirs:
            if _is_scenario_folder(child.path, child.name):
                if wanted is None or FLAT_SPLIT in wanted:
                    entries.append(ScenarioEntry(child.name, FLAT_SPLIT, Path(child.path)))
                continue
            if wanted is not None and child.name not in wanted:
                continue
            with os.scandir(child.path) as scen:
                names = sorted(s.name for s in scen if s.is_dir() and not s.name.startswith("."))
            entries.extend(ScenarioEntry(n, child.name, Path(child.path) / n) for n in names)
        self._entries = tuple(entries)
        self._by_id: dict[str, ScenarioEntry] = {}
        for e in self._entries:  # first split in sorted order wins for a repeated id
            self._by_id.setdefault(e.scenario_id, e)
        logger.debug("indexed %d scenarios under %s (splits: %s)", len(self._entries), self.root, self.splits)

    # --- listing -------------------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self._entries)

    def __getitem__(self, i):  # type: ignore[override]
        return self._entries[i]

    def __iter__(self) -> Iterator[ScenarioEntry]:
        return iter(self._entries)

    @property
    def scenario_ids(self) -> list[str]:
        return [e.scenario_id for e in self._entries]

    @property
    def folders(self) -> list[Path]:
        return [e.folder for e in self._entries]

    @property
    def splits(self) -> list[str]:
        """Split names present, sorted (``""`` for flat entries)."""
        return sorted({e.split for e in self._entries})

    def find(self, scenario_id: str) -> ScenarioEntry:
        """The entry of ``scenario_id``, looked up in every split.

        Raises:
            FileNotFoundError: no split holds the scenario.
        """
        try:
            return self._by_id[scenario_id]
        except KeyError as err:
            raise FileNotFoundError(
                f"{self.root}: scenario {scenario_id!r} not found in splits {self.splits}"
            ) from err

    # --- loading -------------------------------------------------------------------------------
    def load(self, i: int) -> Scenario:
        """Load entry ``i`` (see :func:`mind.data.av2.load_scenario`)."""
        return load_scenario(self._entries[i].folder)

    def load_id(self, scenario_id: str) -> Scenario:
        return load_scenario(self.find(scenario_id).folder)

    def load_all(self) -> LoadReport:
        """Load every scenario, skipping (with a ``logging.warning`` naming the file and the
        reason) those that raise :class:`ScenarioError` or :class:`FileNotFoundError`."""
        good: list[Scenario] = []
        failures: list[tuple[Path, str]] = []
        for entry in self._entries:
            try:
                good.append(load_scenario(entry.folder))
            except (ScenarioError, FileNotFoundError) as err:
                logger.warning("skipping scenario %s: %s", entry.folder, err)
                failures.append((entry.folder, str(err)))
        if failures:
            logger.warning(
                "loaded %d scenarios, skipped %d bad ones under %s", len(good), len(failures), self.root
            )
        return LoadReport(scenarios=tuple(good), skipped=len(failures), failures=tuple(failures))
