"""One trainer per run folder: an exclusive `flock` on DIR/.lock while a process trains into DIR.

Two trainers on one folder would interleave checkpoints and logs, and each would overwrite the
other's work without a word. The kernel drops an flock when the file is closed, which happens when
its holder exits however it dies (kill -9 included), so a dead trainer never leaves a stale lock
and nothing has to be cleaned up. The file also records the holder's pid for the refusal message.
It is opened non-inheritable, so spawned workers do not hold it (forked ones share it until they
exit). POSIX only (fcntl).
"""
from __future__ import annotations

import fcntl
import os
from pathlib import Path

from pallet_suite.errors import PalletError

LOCK_FILE = ".lock"


class RunLocked(PalletError):
    """Another live process is training into the same run folder."""


class RunLock:
    """The held lock on a run folder; `release()` (or the process's end) frees it."""

    def __init__(self, folder: str | Path) -> None:
        self.path = Path(folder) / LOCK_FILE
        self._fd: int | None = None

    def acquire(self) -> "RunLock":
        """Take the lock without waiting; RunLocked naming the holder's pid if a live process has it."""
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "unknown"
            os.close(fd)
            raise RunLocked(f"{self.path.parent} is being trained by another process (pid {holder}); "
                            f"wait for it to finish or stop it first") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        self._fd = fd
        return self

    def release(self) -> None:
        """Free the lock (closing the file drops it); a no-op when not held."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None
