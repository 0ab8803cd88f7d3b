"""Files written whole: replaced in one step, so that a reader, a killed process or a full disk
never leaves a part of one behind."""

from __future__ import annotations

import os
from pathlib import Path


def write_text_atomically(path: str | Path, text: str) -> None:
    """Replace `path` with `text` (UTF-8): written to a temporary file beside it, flushed and
    synced to the disk, then renamed over `path` (``os.replace``). Whoever reads `path`, at any
    moment, finds the old file or the new one, never a part of either.

    An ``OSError`` (no space left, no permission) names `path` as its filename and keeps the
    errno and reason; the old file stays as it was and the temporary file is removed (also when
    an exception such as KeyboardInterrupt stops the writing)."""
    path = Path(path)
    temporary = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(temporary, "w", encoding="utf-8") as file:
            file.write(text)
            file.flush()
            os.fsync(file.fileno())
        os.replace(temporary, path)
    except BaseException as error:  # also Ctrl-C or SIGTERM halfway: no temporary file stays
        try:
            temporary.unlink(missing_ok=True)
        except OSError:  # the folder itself refuses: there is no temporary file to remove
            pass
        if isinstance(error, OSError):
            raise OSError(error.errno, error.strerror or str(error), str(path)) from error
        raise
