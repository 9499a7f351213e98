"""One writer per data directory: an exclusive lock the OS drops when its holder dies.

The lock is an `flock` on `<data_dir>/writer.lock`, which holds the holder's
pid while it is held.  Only writers open that file: a read-only open neither
creates it nor locks it, so readers never keep a writer from starting.
"""

from __future__ import annotations

import fcntl
import os
from pathlib import Path

from tracekb.kb.errors import QueryError

LOCK_NAME = "writer.lock"


class WriterLock:
    """The held writer lock of a data directory; `release` (or the process's end) drops it.

    Raises `QueryError` (`permission_error`) naming the holder's pid when another
    process holds it, and when the lock file cannot be opened."""

    def __init__(self, data_dir: Path) -> None:
        path = data_dir / LOCK_NAME
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        except OSError as exc:
            raise QueryError("permission_error", f"cannot open the writer lock {path}: {exc.strerror}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode("ascii", "replace").strip() or "unknown"
            os.close(fd)
            raise QueryError("permission_error", f"{data_dir} is in use by another writer (pid {holder}); "
                                                 f"stop it first, or use a read-only command (ask, report, "
                                                 f"verify, repl)") from None
        except OSError as exc:
            os.close(fd)
            raise QueryError("permission_error", f"cannot lock {path}: {exc.strerror}") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        self._fd: int | None = fd

    def release(self) -> None:
        """Clears the pid and drops the lock; a second call does nothing."""
        if self._fd is None:
            return
        fd, self._fd = self._fd, None
        try:
            os.ftruncate(fd, 0)
        finally:
            os.close(fd)  # closing the last descriptor drops the flock
