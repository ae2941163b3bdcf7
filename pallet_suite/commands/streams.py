"""Keeping stdout for a command's own output: `--json` must print JSON and nothing else.

robosuite and MuJoCo print from Python (robosuite's demo gatherer) and from C; both write to file
descriptor 1. While a `--json` command works, fd 1 and `sys.stdout` point at stderr, so whatever
a library prints lands there and the JSON printed afterwards is alone on stdout.
"""
from __future__ import annotations

import contextlib
import os
import sys
from typing import Iterator


@contextlib.contextmanager
def stdout_to_stderr(active: bool = True) -> Iterator[None]:
    """Within the block, send fd 1 and `sys.stdout` to stderr (`active` False: change nothing)."""
    if not active:
        yield
        return
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        os.dup2(2, 1)
        with contextlib.redirect_stdout(sys.stderr):
            yield
    finally:
        sys.stderr.flush()
        os.dup2(saved, 1)
        os.close(saved)
