"""A table goes into the committed ``results/`` folder only from committed code and configs.

A committed table's header names the git revision that produced it, so that revision must hold the
code and configs the jobs ran. :func:`check_committed_table` is asked before a table is written:

* a results folder outside ``<repo>/results`` (the quick reproduction's ``/tmp/mind-quick``, a
  test's tmp dir) is never checked;
* into ``<repo>/results`` or a folder below it (``results/ablations/<name>``), the table is refused
  with :class:`UncommittedChangesError` while ``git status --porcelain`` lists changes (staged or
  not) to tracked files under :data:`GUARDED_PATHS`; untracked files and changes elsewhere (README,
  results) do not count;
* ``allow_dirty=True`` (``hydra.callbacks.aggregate.allow_dirty=true``, ``--allow-dirty`` of
  ``python -m mind.report.tables``) writes it anyway, and the returned note goes into the table's
  header.

Outside a git checkout (or without git) nothing can be checked, which counts as uncommitted.
"""

from __future__ import annotations

import os
import subprocess
from collections.abc import Sequence
from pathlib import Path

from mind.report.records import REPO_ROOT

# tracked paths whose uncommitted changes keep a table out of results/ (relative to the repository)
GUARDED_PATHS: tuple[str, ...] = ("mind", "conf", "train.py", "evaluate.py")
# the committed results folder, relative to the repository
RESULTS_DIR = "results"
# most changed files named in a refusal
_MAX_LISTED = 8


class UncommittedChangesError(RuntimeError):
    """A table into the committed results folder from a checkout with uncommitted changes."""


def is_committed_folder(results_dir: str | os.PathLike, repo: str | os.PathLike | None = None) -> bool:
    """Whether ``results_dir`` is ``<repo>/results`` (``repo``: this checkout by default) or below it."""
    committed = (_repo(repo) / RESULTS_DIR).resolve()
    target = Path(results_dir).resolve()
    return target == committed or target.is_relative_to(committed)


def uncommitted_changes(
    repo: str | os.PathLike | None = None, paths: Sequence[str] = GUARDED_PATHS
) -> tuple[str, ...]:
    """``git status --porcelain`` lines of the tracked files under ``paths`` with uncommitted changes.

    Args:
        repo: the checkout (its top folder); this one by default.
        paths: pathspecs relative to ``repo``.
    Returns:
        One line per changed file (``" M mind/x.py"``, ``"R  conf/a.yaml -> conf/b.yaml"``); empty
        when all of them are committed.
    Raises:
        UncommittedChangesError: ``repo`` is not a git checkout or git cannot be run (nothing can
            be checked); the message names the repository and git's error.
    """
    repo = _repo(repo)
    cmd = ["git", "status", "--porcelain", "--untracked-files=no", "--", *paths]
    try:
        proc = subprocess.run(cmd, cwd=repo, capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.SubprocessError) as err:
        raise UncommittedChangesError(f"{repo}: cannot run git to check for uncommitted changes ({err})") from err
    if proc.returncode != 0:
        raise UncommittedChangesError(
            f"{repo}: `git status` failed, so uncommitted changes cannot be ruled out: {proc.stderr.strip()}"
        )
    return tuple(line for line in proc.stdout.splitlines() if line.strip())


def check_committed_table(
    name: str,
    results_dir: str | os.PathLike,
    allow_dirty: bool = False,
    repo: str | os.PathLike | None = None,
) -> str | None:
    """Refuse table ``name`` into the committed results folder from uncommitted code or configs.

    Args:
        name: the table (``table3``), for the message.
        results_dir: where the table would be written.
        allow_dirty: write it anyway; the note returned says so.
        repo: the checkout whose ``results/`` is the committed folder; this one by default.
    Returns:
        ``None`` when the table may be written as usual; a one-line note for the table's header
        when it is written from uncommitted changes because ``allow_dirty`` is set.
    Raises:
        UncommittedChangesError: the folder is the committed one, the checkout has uncommitted
            changes under :data:`GUARDED_PATHS` (or cannot be checked) and ``allow_dirty`` is false;
            the message lists the changed files and the ways out.
    """
    if not isinstance(allow_dirty, bool):
        raise ValueError(f"allow_dirty: must be true or false, got {allow_dirty!r}")
    repo = _repo(repo)
    if not is_committed_folder(results_dir, repo):
        return None
    guarded = " ".join(f"{p}/" if (repo / p).is_dir() else p for p in GUARDED_PATHS)
    try:
        changes = uncommitted_changes(repo)
    except UncommittedChangesError as err:
        reason = f"no committed revision to check ({err})"
    else:
        if not changes:
            return None
        listed = ", ".join(line.strip() for line in changes[:_MAX_LISTED])
        more = f" and {len(changes) - _MAX_LISTED} more" if len(changes) > _MAX_LISTED else ""
        reason = f"uncommitted changes to tracked files under {guarded}: {listed}{more}"
    if allow_dirty:
        return f"written with {reason} (allow_dirty)"
    raise UncommittedChangesError(
        f"table {name}: not written into {Path(results_dir)}, a committed results folder, because of "
        f"{reason}. Commit them first, write the table elsewhere (hydra.callbacks.aggregate.results_dir=DIR), "
        f"or write it anyway with hydra.callbacks.aggregate.allow_dirty=true (python -m mind.report.tables "
        f"... --allow-dirty; the table's header then says so)"
    )


def _repo(repo: str | os.PathLike | None) -> Path:
    return Path(repo) if repo is not None else REPO_ROOT
