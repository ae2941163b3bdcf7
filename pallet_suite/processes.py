"""Worker processes: one start method for every pool, and workers that die with their parent.

Start method: `spawn`, everywhere (SubprocVecEnv env workers, the labelling pool, evaluation).
`fork` after torch is loaded can hang a child (torch's thread pools do not survive fork), and
which modules a parent has imported by the time it starts a pool is not something a pool should
depend on. Spawned workers import what they need afresh (~1 s more at start-up for a torch
worker) and inherit no open files, so they do not hold the run folder's lock either.

Parent death: a killed parent (kill -9 included) closes no queue a worker waits on (the worker
holds both ends of its own pipes), so its workers would live on and hold the cores. Every worker
calls `die_with_parent()` first: on Linux the kernel sends it SIGKILL when its parent dies
(`prctl(PR_SET_PDEATHSIG)`), and everywhere a daemon thread polls `os.getppid()` as a fallback.
The kernel's "parent" is the thread that started the worker, so pools are started from a thread
that outlives them (the main thread in this project).
"""
from __future__ import annotations

import ctypes
import multiprocessing
import os
import signal
import sys
import threading
import time
from multiprocessing.context import BaseContext
from typing import Callable, TypeVar

START_METHOD = "spawn"
POLL_S = 0.5
PR_SET_PDEATHSIG = 1  # <linux/prctl.h>

T = TypeVar("T")


def context() -> BaseContext:
    """The multiprocessing context every pool of this project uses."""
    return multiprocessing.get_context(START_METHOD)


def die_with_parent(poll_s: float = POLL_S) -> None:
    """End this process (SIGKILL) as soon as its parent dies; call it first in a worker."""
    # The pid multiprocessing started us from, not getppid(): the parent may be dead already.
    started_by = multiprocessing.parent_process()
    parent = started_by.pid if started_by is not None else os.getppid()
    if sys.platform.startswith("linux"):
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    threading.Thread(target=_watch, args=(parent, poll_s), name="parent-watchdog", daemon=True).start()


def _watch(parent: int, poll_s: float) -> None:
    # Also covers a parent that died before prctl took effect (or before this worker started).
    while os.getppid() == parent:
        time.sleep(poll_s)
    os.kill(os.getpid(), signal.SIGKILL)


def in_worker(build: Callable[[], T]) -> T:
    """`build()` in a worker that dies with its parent: wraps an env factory for SubprocVecEnv."""
    die_with_parent()
    return build()
