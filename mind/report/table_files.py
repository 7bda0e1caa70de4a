"""Writing a table's ``.csv`` and ``.md`` as a pair, with the manifest that names them.

:func:`write_table_files` replaces ``<name>.csv`` and ``<name>.md`` together through temporary
files, then writes ``<name>.manifest.json`` with the hash of both; a failed write leaves the
previous pair as it was, and :func:`check_table_files` tells whether the pair on disk is the one
the manifest names.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from mind.report.records import atomic_write_text, write_temp_beside
from mind.utils.locks import lock_directory

log = logging.getLogger(__name__)

MANIFEST_SUFFIX = ".manifest.json"


@dataclass(frozen=True)
class TablePaths:
    """Where a table's two files are (``<results_dir>/<name>.md`` and ``.csv``)."""

    markdown: Path
    csv: Path

    @property
    def manifest(self) -> Path:
        """``<name>.manifest.json`` beside the two files (see :func:`check_table_files`)."""
        return self.csv.with_name(self.csv.stem + MANIFEST_SUFFIX)


class TableFilesError(ValueError):
    """A table's ``.csv`` and ``.md`` are not the pair its manifest names; the message says which file."""


def table_paths(results_dir: str | os.PathLike, name: str) -> TablePaths:
    results_dir = Path(results_dir)
    return TablePaths(markdown=results_dir / f"{name}.md", csv=results_dir / f"{name}.csv")


def write_table_files(results_dir: str | os.PathLike, name: str, *, csv: str, markdown: str) -> TablePaths:
    """Replace ``<name>.csv`` and ``<name>.md`` in ``results_dir`` together, then their manifest.

    Under a lock on ``results_dir`` (two aggregations of one folder take turns):

    1. temporary files ``.<name>.{csv,md,manifest.json}.*.tmp`` left by a writer that was killed
       are removed (no live writer can own them while the lock is held);
    2. both texts are written to temporary files in ``results_dir`` and flushed to disk; a
       failure here leaves the previous pair untouched;
    3. ``os.replace`` puts the CSV in place, then the markdown file;
    4. ``<name>.manifest.json`` is written (atomically) with the SHA-256 of both files.

    An error in steps 3-4 restores the files already replaced to their previous content (or
    removes them if there were none). Only a process killed between the two renames of step 3
    (microseconds) can leave the new CSV beside the old markdown file; a reader can tell, because
    the manifest still names the previous pair until step 4: :func:`check_table_files` then
    raises, and the next write puts a matching pair in place. A reader who opens the files
    between steps 3 and 4 is told the same about a pair that is in fact new and whole.
    """
    results_dir = Path(results_dir)
    results_dir.mkdir(parents=True, exist_ok=True)
    paths = table_paths(results_dir, name)
    texts = ((paths.csv, csv), (paths.markdown, markdown))
    with lock_directory(results_dir) as locked:
        if locked:
            _remove_stray_temps(results_dir, (paths.csv, paths.markdown, paths.manifest))
        temps: list[Path] = []
        previous = {path: path.read_text() if path.is_file() else None for path, _ in texts}
        previous[paths.manifest] = paths.manifest.read_text() if paths.manifest.is_file() else None
        replaced: list[Path] = []
        try:
            for path, text in texts:
                temps.append(write_temp_beside(path, text))
            for tmp, (path, _) in zip(temps, texts):
                os.replace(tmp, path)
                replaced.append(path)
            manifest = {
                "table": name,
                "files": {path.name: hashlib.sha256(text.encode()).hexdigest() for path, text in texts},
            }
            atomic_write_text(paths.manifest, json.dumps(manifest, indent=2, sort_keys=True) + "\n")
            replaced.append(paths.manifest)
        except BaseException:
            for tmp in temps:
                tmp.unlink(missing_ok=True)
            for path in reversed(replaced):
                try:
                    if previous[path] is None:
                        path.unlink(missing_ok=True)
                    else:
                        atomic_write_text(path, previous[path])  # type: ignore[arg-type]
                except BaseException:  # noqa: BLE001 - the original error is the one to report
                    log.exception("could not restore %s", path)
            raise
        _fsync_directory(results_dir)
    return paths


def check_table_files(results_dir: str | os.PathLike, name: str) -> TablePaths:
    """Check that ``<name>.csv`` and ``<name>.md`` are the pair ``<name>.manifest.json`` names.

    Raises:
        FileNotFoundError: one of the three files is missing.
        TableFilesError: a file's content is not the one the manifest records (a write of the pair
            was cut short, or a file was edited by hand), or the manifest is unreadable.
    """
    paths = table_paths(results_dir, name)
    for path in (paths.csv, paths.markdown, paths.manifest):
        if not path.is_file():
            raise FileNotFoundError(f"table {name}: {path} not found")
    try:
        recorded = json.loads(paths.manifest.read_text())["files"]
    except (ValueError, KeyError, TypeError) as err:
        raise TableFilesError(f"{paths.manifest}: unreadable manifest ({err!r})") from err
    for path in (paths.csv, paths.markdown):
        digest = hashlib.sha256(path.read_bytes()).hexdigest()
        if recorded.get(path.name) != digest:
            raise TableFilesError(
                f"{path}: content differs from {paths.manifest.name} (a write of the pair was cut short "
                f"or the file was edited); rebuild the table to get a matching pair"
            )
    return paths


def _remove_stray_temps(folder: Path, targets: Iterable[Path]) -> None:
    for target in targets:
        for stray in folder.glob(f".{target.name}.*.tmp"):
            log.info("removing %s, left by an interrupted write of %s", stray, target.name)
            stray.unlink(missing_ok=True)


def _fsync_directory(folder: Path) -> None:
    """Make the renames in ``folder`` durable (where the platform allows it)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)
