"""Output folders: created with their parents, or one clear error saying why they cannot be;
locked while a process writes into them."""

from __future__ import annotations

import errno
import os
from pathlib import Path

try:
    import fcntl
except ImportError:  # Windows: no flock
    fcntl = None

from semvo.errors import SemvoError


class OutputError(SemvoError):
    """An output file or folder cannot be written."""


def make_folder(path: str | Path) -> Path:
    """Create the folder `path` and its parents (nothing to do if it exists); returns it.

    Raises OutputError naming the path and the reason (a file in the way, no permission, a full
    disk) instead of the OSError, so the CLI reports it in one line."""
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{path}: cannot create the folder: {_reason(path, exc)}") from exc
    return path


def _reason(path: Path, exc: OSError) -> str:
    if exc.errno in (errno.EEXIST, errno.ENOTDIR):
        # the path itself or one of its parents is a file: name the one in the way
        for candidate in (path, *path.parents):
            if candidate.exists() and not candidate.is_dir():
                return f"{candidate} is a file, not a folder"
    if exc.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
        return "permission denied (or a read-only file system)"
    return exc.strerror or str(exc)


LOCK_NAME = ".lock"
"""The lock file of a folder that a process is writing into (see `FolderLock`)."""


class FolderLock:
    """An exclusive lock on a folder while this process writes into it: FOLDER/.lock, locked with
    flock and holding the process id. The kernel drops the lock when the process ends, however
    it ends (SIGKILL included), so a lock file left behind by a killed process locks nothing.
    On a platform without flock (Windows) the folder is not locked."""

    def __init__(self, folder: Path):
        self.folder = Path(folder)
        self.path = self.folder / LOCK_NAME
        self._fd = self._lock()

    def _lock(self) -> int:
        """The descriptor of the locked lock file; OutputError when another process holds it."""
        while True:
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o666)
            except OSError as exc:
                reason = _reason(self.path, exc)
                raise OutputError(f"{self.folder}: cannot lock the folder: {reason}") from exc
            if fcntl is None:
                return fd
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "unknown"
                os.close(fd)
                raise OutputError(
                    f"{self.folder}: another semvo process (pid {holder}) is writing into this folder"
                ) from None
            # The process before may have removed the file between our open and our lock: then
            # the lock is on a file nobody else will see, and the one now in place is taken again.
            try:
                in_place = os.stat(self.path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                in_place = False
            if in_place:
                os.ftruncate(fd, 0)
                os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
                return fd
            os.close(fd)

    def release(self) -> None:
        """Remove the lock file and drop the lock (removed first: a process waiting on the old
        file then sees that it is gone)."""
        if self._fd is None:
            return
        try:
            self.path.unlink(missing_ok=True)
        finally:
            os.close(self._fd)
            self._fd = None
