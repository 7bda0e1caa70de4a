"""Advisory OS file locks (``fcntl.flock``) that the kernel releases when the holder dies.

A lock held this way can never go stale: a run killed with SIGKILL, or a machine that reboots,
leaves at most an unlocked lock file behind, which the next run takes at once. Two uses:

* :func:`hold_lock_file` -- one process at a time in a folder (a run dir, see
  :func:`mind.tasks.runner.run_task`); the holder's pid, host and start time are written into
  the lock file so that a refused process can say who holds it.
* :func:`lock_directory` -- serialise short critical sections on a folder without creating a file
  in it (the writers of ``results/<table>.{csv,md}``).

The locks are advisory: only code that takes them is excluded. On file systems without
``flock`` support, :func:`lock_directory` reports ``False`` instead of locking.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import logging
import os
import socket
import time
from collections.abc import Iterator
from pathlib import Path

log = logging.getLogger(__name__)

__all__ = ["LockHeldError", "hold_lock_file", "lock_directory"]


class LockHeldError(RuntimeError):
    """The lock file is held by another process.

    Attributes:
        path: the lock file.
        holder: what the holder wrote into it (``pid``, ``host``, ``since`` as a Unix time in s),
            empty when it could not be read.
    """

    def __init__(self, path: Path, holder: dict[str, object]) -> None:
        self.path = path
        self.holder = holder
        who = ", ".join(f"{k} {v}" for k, v in holder.items()) or "unknown holder"
        super().__init__(f"{path} is locked by another process ({who})")


@contextlib.contextmanager
def hold_lock_file(path: str | os.PathLike) -> Iterator[Path]:
    """Hold an exclusive lock on ``path`` (created if missing) for the ``with`` block; never waits.

    Raises:
        LockHeldError: another process (or another open of the file in this process) holds it.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise LockHeldError(path, _read_holder(path)) from None
        holder = {"pid": os.getpid(), "host": socket.gethostname(), "since": round(time.time(), 3)}
        os.ftruncate(fd, 0)
        os.pwrite(fd, (json.dumps(holder) + "\n").encode(), 0)
        try:
            yield path
        finally:
            os.ftruncate(fd, 0)  # an unheld lock file names nobody
            fcntl.flock(fd, fcntl.LOCK_UN)
    finally:
        os.close(fd)


@contextlib.contextmanager
def lock_directory(path: str | os.PathLike) -> Iterator[bool]:
    """Hold an exclusive lock on the folder ``path`` itself for the ``with`` block, waiting for it.

    Yields:
        ``True`` when the lock is held; ``False`` when the file system does not support locking
        a folder (a warning is logged and the block runs unlocked).
    """
    fd = os.open(path, os.O_RDONLY)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)
        except OSError as err:
            if err.errno not in (errno.EBADF, errno.ENOLCK, errno.EINVAL, errno.EOPNOTSUPP):
                raise
            log.warning("cannot lock folder %s (%s); going on without the lock", path, err)
            yield False
            return
        try:
            yield True
        finally:
            fcntl.flock(fd, fcntl.LOCK_UN)
    finally:
        os.close(fd)


def _read_holder(path: Path) -> dict[str, object]:
    try:
        data = json.loads(path.read_text() or "{}")
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}
