"""Per-run records written atomically: resolved config, git revision, versions, metrics."""

from __future__ import annotations

import functools
import hashlib
import json
import os
import platform
import signal
import socket
import subprocess
import tempfile
import time
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any

from mind.utils.memory import peak_rss_mb

REPO_ROOT = Path(__file__).resolve().parents[2]
_TRACKED_PACKAGES = ("mind", "torch", "lightning", "hydra-core", "numpy", "av2", "pandas")


def write_temp_beside(path: str | os.PathLike, text: str) -> Path:
    """``text`` in a new temporary file ``.<name>.*.tmp`` in ``path``'s folder, flushed to disk (the
    caller moves it into place with ``os.replace``, or removes it)."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.chmod(tmp, 0o644)
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return Path(tmp)


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` to ``path`` via a temporary file in the same folder and ``os.replace``.

    A reader never sees a half-written file, also when the writer is killed mid-way.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = write_temp_beside(path, text)
    try:
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def atomic_write_json(path: str | os.PathLike, obj: Any) -> Path:
    return atomic_write_text(path, json.dumps(obj, indent=2, sort_keys=True, default=_json_default) + "\n")


def _json_default(obj: Any) -> Any:
    try:
        import numpy as np

        if isinstance(obj, np.generic):
            return obj.item()
        if isinstance(obj, np.ndarray):
            return obj.tolist()
    except ImportError:  # pragma: no cover
        pass
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"cannot serialise {type(obj).__name__} to JSON")


@dataclass(frozen=True)
class GitInfo:
    revision: str
    dirty: bool


def git_info(repo: Path = REPO_ROOT) -> GitInfo:
    """Current git revision and dirty flag (``unknown`` outside a checkout)."""
    try:
        rev = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=repo, capture_output=True, text=True, check=True, timeout=10
        ).stdout.strip()
        status = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=repo,
            capture_output=True,
            text=True,
            check=True,
            timeout=10,
        ).stdout.strip()
        return GitInfo(revision=rev, dirty=bool(status))
    except (OSError, subprocess.SubprocessError):
        return GitInfo(revision="unknown", dirty=False)


#: What a run's results depend on besides its config and inputs: the package, its configs and the entry points.
CODE_PATHS = ("mind", "conf", "train.py", "evaluate.py")


@functools.cache
def code_fingerprint(repo: Path = REPO_ROOT) -> str:
    """sha256 of the code a run executes: the tracked files under :data:`CODE_PATHS` with their
    working-tree contents (uncommitted edits count; commits that touch only results, checkpoints or
    docs do not change it). Computed once per process, at its first call: the code a process runs is
    the code it imported. ``unknown`` outside a git checkout."""
    try:
        listed = subprocess.run(["git", "ls-files", "-z", "--", *CODE_PATHS], cwd=repo, capture_output=True,
                                check=True, timeout=30).stdout
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    digest = hashlib.sha256()
    for name in sorted(n for n in listed.decode().split("\0") if n):
        path = repo / name
        digest.update(name.encode() + b"\0")
        digest.update(path.read_bytes() if path.is_file() else b"<deleted>")
        digest.update(b"\0")
    return digest.hexdigest()


def file_fingerprint(path: str | os.PathLike | None) -> str:
    """sha256 of a file's bytes (a checkpoint a run reads); empty when ``path`` is unset or not a file."""
    if not path or not Path(path).is_file():
        return ""
    digest = hashlib.sha256()
    with Path(path).open("rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def package_versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for name in _TRACKED_PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


@dataclass
class RunRecord:
    """What every ``train.py`` / ``evaluate.py`` run leaves in its output dir (``record.json``)."""

    task: str
    config: dict[str, Any]
    seed: int | None = None
    status: str = "running"  # running | complete | failed | interrupted (SIGTERM / SIGINT; resumable)
    metrics: dict[str, Any] = field(default_factory=dict)
    error: str | None = None
    git_revision: str = field(default_factory=lambda: git_info().revision)
    git_dirty: bool = field(default_factory=lambda: git_info().dirty)
    # what the results depend on besides the config (:func:`code_fingerprint`, and the predictor
    # checkpoint's bytes where the run reads one): a complete record is reused only when they match
    inputs: dict[str, str] = field(default_factory=dict)
    versions: dict[str, str] = field(default_factory=package_versions)
    host: str = field(default_factory=socket.gethostname)
    start_time: float = field(default_factory=time.time)
    end_time: float | None = None
    # peak resident memory (MiB) of the process while the run went on (mind.utils.memory: Linux's
    # high-water mark, reset where the run starts; else the process's peak so far), set when it ends
    peak_rss_mb: float | None = None

    def to_json(self) -> dict[str, Any]:
        return dict(self.__dict__)

    def write(self, out_dir: str | os.PathLike, name: str = "record.json") -> Path:
        return atomic_write_json(Path(out_dir) / name, self.to_json())

    def finish(self, out_dir: str | os.PathLike, metrics: dict[str, Any] | None = None) -> Path:
        if metrics is not None:
            self.metrics = metrics
        self.status = "complete"
        self._end()
        return self.write(out_dir)

    def fail(self, out_dir: str | os.PathLike, error: BaseException) -> Path:
        self.status = "failed"
        self.error = f"{type(error).__name__}: {error}"
        self._end()
        return self.write(out_dir)

    def interrupt(self, out_dir: str | os.PathLike, signum: int) -> Path:
        """Mark the run stopped by signal ``signum`` (``error`` names it, e.g. ``interrupted by SIGTERM``)."""
        self.status = "interrupted"
        self.error = f"interrupted by {signal.Signals(signum).name}"
        self._end()
        return self.write(out_dir)

    def _end(self) -> None:
        self.end_time = time.time()
        self.peak_rss_mb = round(peak_rss_mb(), 1)


def read_record(path: str | os.PathLike) -> dict[str, Any]:
    with open(path) as fh:
        return json.load(fh)
