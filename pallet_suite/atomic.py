"""Crash-safe file writes: a temporary file in the same folder, flushed to disk, then renamed over.

A crash mid-write leaves either the old file or the new one, never half of one, so checkpoints
and datasets survive a killed training or labelling run. What a kill does leave is the temporary
file itself: it is named `.tmp-<pid>-<random><suffix>` after the process that wrote it, so the next
writer of the folder can tell a dead process's leftovers from a live one's
(`remove_stale_temporaries`).
"""
from __future__ import annotations

import os
import re
import tempfile
from pathlib import Path
from typing import BinaryIO, Callable

TEMP_PREFIX = ".tmp-"
_TEMP_NAME = re.compile(r"\.tmp-(\d+)-")


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write(path: str | Path, write: Callable[[BinaryIO], object], suffix: str = "") -> Path:
    """Call `write(handle)` on a temporary binary file, then move it to `path` atomically."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f"{TEMP_PREFIX}{os.getpid()}-", suffix=suffix, dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as handle:
            write(handle)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes files private; a checkpoint is meant to be shared
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):  # another user's live process, or not a pid: not provably dead
        return True
    return True


def remove_stale_temporaries(folder: str | Path) -> list[Path]:
    """Remove the temporary files of `atomic_write` in `folder` whose writer is dead; the paths removed.

    Only names `.tmp-<pid>-...` are ours; one whose pid runs (this process included) is left alone,
    as are links and folders. Call it while holding the folder's lock (`pallet_suite.folder_lock`),
    so no writer of this folder can be mid-write.
    """
    removed = []
    for path in sorted(Path(folder).glob(f"{TEMP_PREFIX}*")):
        match = _TEMP_NAME.match(path.name)
        if match is None or path.is_symlink() or not path.is_file() or _alive(int(match.group(1))):
            continue
        path.unlink()
        removed.append(path)
    return removed
