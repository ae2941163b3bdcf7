"""Output paths of the commands (--out, --render, --picture, --video, --record), checked before long work.

A run that trains, evaluates or drives an arm for minutes must not fail at its last line because
its picture cannot be written: each command checks its output paths first, and a bad one is a
PalletError (one line, exit code 2) naming the option.
"""
from __future__ import annotations

import os
from pathlib import Path

from pallet_suite.errors import PalletError


def _check_creatable(path: Path, option: str) -> None:
    """PalletError unless the nearest existing ancestor of `path` is a folder this process may write in."""
    ancestor = path.parent
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise PalletError(f"{option} {path}: {ancestor} is not a folder")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise PalletError(f"{option} {path}: cannot write in {ancestor} (permission denied)")


def output_file(path: str | None, option: str, suffixes: tuple[str, ...]) -> Path | None:
    """`path` as a Path once it can be written: one of `suffixes` (".png", ...), not a folder, in a writable folder.

    None stays None (the option was not given).
    """
    if path is None:
        return None
    file = Path(path)
    if file.suffix.lower() not in suffixes:
        raise PalletError(f"{option} must name a {' or '.join(suffixes)} file, got {path}")
    if file.is_dir():
        raise PalletError(f"{option} {path} is a folder, not a file")
    if file.exists() and not os.access(file, os.W_OK):
        raise PalletError(f"{option} {path}: cannot overwrite (permission denied)")
    _check_creatable(file, option)
    file.parent.mkdir(parents=True, exist_ok=True)
    return file


def output_folder(path: str | None, option: str) -> Path | None:
    """`path` as a Path once files can be written into it: an existing writable folder, or creatable.

    The folder itself is not created (commands that resume or refuse a full folder look first).
    """
    if path is None:
        return None
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise PalletError(f"{option} {path} is a file, not a folder")
    if folder.is_dir():
        if not os.access(folder, os.W_OK | os.X_OK):
            raise PalletError(f"{option} {path}: cannot write in it (permission denied)")
        return folder
    _check_creatable(folder, option)
    return folder
