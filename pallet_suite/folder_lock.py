"""One writer per output folder: a training run's folder or a label folder is claimed before anything is written.

A claim (`claim_folder`) does three things, in this order:

1. refuses any symbolic link among the folder's own entries (`refuse_links`): a writer that
   followed a linked `tb/`, checkpoint or shard would read or overwrite files outside the folder;
2. takes an exclusive `flock` on FOLDER/.lock (`FolderLock`). Two writers on one folder would
   interleave checkpoints or shards and overwrite each other's work without a word, so a second
   one is refused naming the folder and the holder's pid. The kernel drops an flock when its file
   is closed, which happens however the holder dies (kill -9 included): a dead writer's lock is
   simply free, nothing stale is left to clean. The file is opened non-inheritable (spawned
   workers do not hold it; forked ones share it until they exit) and never through a symbolic
   link (O_NOFOLLOW), so a `.lock` linked elsewhere is refused instead of truncated;
3. removes the temporary files an earlier writer of this folder left when it was killed mid-write
   (`pallet_suite.atomic.remove_stale_temporaries`; only files named for a process that is dead).

POSIX only (fcntl).
"""
from __future__ import annotations

import errno
import fcntl
import os
from dataclasses import dataclass, field
from fnmatch import fnmatch
from pathlib import Path
from typing import Sequence

from pallet_suite.atomic import remove_stale_temporaries
from pallet_suite.errors import PalletError

LOCK_FILE = ".lock"


class FolderLocked(PalletError):
    """Another live process writes into the same folder."""


class LinkedPath(PalletError):
    """A path a writer owns inside its folder is a symbolic link (it is not followed)."""


class FolderLock:
    """The held lock on a folder; `release()` (or the process's end) frees it.

    `activity` says what the holder does in a refusal: "trained" or "labelled".
    """

    def __init__(self, folder: str | Path, activity: str = "written") -> None:
        self.path = Path(folder) / LOCK_FILE
        self.activity = activity
        self._fd: int | None = None

    def acquire(self) -> "FolderLock":
        """Take the lock without waiting; FolderLocked naming the holder's pid if a live process has it,
        LinkedPath if FOLDER/.lock is a symbolic link."""
        try:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o644)
        except OSError as exc:
            if exc.errno == errno.ELOOP:
                raise LinkedPath(_link_refusal(self.path)) from None
            raise
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "unknown"
            os.close(fd)
            raise FolderLocked(f"{self.path.parent} is being {self.activity} by another process (pid {holder}); "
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


def _link_refusal(path: Path) -> str:
    return (f"{path} is a symbolic link (to {os.readlink(path)}); a writer of {path.parent} does not follow "
            f"links out of it: replace it with a real file or folder, or write into another folder")


def refuse_links(folder: str | Path, owned: Sequence[str]) -> None:
    """LinkedPath naming the first symbolic link among FOLDER's entries matching the `owned` globs, or
    anywhere below an owned real subfolder; links are looked at, never followed."""
    folder = Path(folder)
    if not folder.is_dir():
        return
    for entry in sorted(folder.iterdir()):
        if not any(fnmatch(entry.name, pattern) for pattern in owned):
            continue
        if entry.is_symlink():
            raise LinkedPath(_link_refusal(entry))
        if entry.is_dir():
            for root, dirs, files in os.walk(entry):
                for name in sorted(dirs + files):
                    if (Path(root) / name).is_symlink():
                        raise LinkedPath(_link_refusal(Path(root) / name))


@dataclass
class Claim:
    """A folder held by this process: its lock, and the stale temporary files the claim removed."""

    lock: FolderLock
    removed: list[Path] = field(default_factory=list)

    def release(self) -> None:
        self.lock.release()

    def note(self) -> str | None:
        """One line saying which stale temporary files were removed (None when there were none)."""
        if not self.removed:
            return None
        folder = self.lock.path.parent
        return (f"removed {len(self.removed)} temporary file(s) in {folder} left by a killed writer: "
                f"{', '.join(p.name for p in self.removed[:4])}{' ...' if len(self.removed) > 4 else ''}")


def claim_folder(folder: str | Path, activity: str, owned: Sequence[str]) -> Claim:
    """Lock FOLDER (which must exist) for this process and remove stale temporary files; FolderLocked, or
    LinkedPath for an entry matching `owned` that is a link (looked for first, so a refused folder is not
    written to: not even its .lock)."""
    refuse_links(folder, owned)
    lock = FolderLock(folder, activity).acquire()
    try:
        return Claim(lock, remove_stale_temporaries(folder))
    except BaseException:
        lock.release()
        raise
