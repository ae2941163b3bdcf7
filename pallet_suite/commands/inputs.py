"""Reading a user's file (label shards, checkpoints, demos, logs) with one error style.

The loaders below the CLI check what they know to check; a file that is damaged in a way they
do not foresee (a truncated zip, an array of the wrong shape, a network config that builds no
network) surfaces as whatever the library underneath raises. `reading` turns those into one
PalletError naming the file, so a bad file is exit code 2, never a traceback.
"""
from __future__ import annotations

import contextlib
import zipfile
import zlib
from pathlib import Path
from typing import Iterator

from pallet_suite.errors import PalletError

# What numpy, zipfile, json, h5py and torch raise on damaged or ill-typed content.
DAMAGED = (OSError, ValueError, TypeError, KeyError, IndexError, AttributeError, RuntimeError, EOFError,
           zipfile.BadZipFile, zlib.error)


@contextlib.contextmanager
def reading(path: str | Path | None, what: str) -> Iterator[None]:
    """Run the block that reads `path`; an unforeseen failure becomes PalletError naming the file and `what`.

    With `path` None (no file given) the block runs unguarded: its failures are not about a file.
    """
    if path is None:
        yield
        return
    try:
        yield
    except PalletError:
        raise
    except DAMAGED as exc:
        detail = " ".join(str(exc).split())[:200]
        raise PalletError(f"{path}: not a readable {what} ({type(exc).__name__}: {detail})") from None
