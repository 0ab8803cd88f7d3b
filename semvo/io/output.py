"""Output folders: created with their parents, or one clear error saying why they cannot be."""

from __future__ import annotations

import errno
from pathlib import Path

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
