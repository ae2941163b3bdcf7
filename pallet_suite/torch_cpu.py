"""Torch on the CPU as this project runs it: subnormal floats flushed to zero, freed memory kept for reuse.

Trained weights drive some activations and gradients into the subnormal range (below about
1.2e-38), where x86 arithmetic runs many times slower: one behaviour-cloning step of the trained
paper policy took 0.81 s instead of 0.25 s. Flushing them to zero changes no result of these
networks measurably. Every module that runs torch imports this one (the mask networks and the
`pallet_suite.train` modules that use torch); importing `pallet_suite` alone does not (it needs no
torch), nor does any command's `--help`.

With flushing on, the CPU also reads subnormals as zero, so numpy's first `np.finfo` of each float
type would warn "The value of the smallest subnormal ... is zero" (a warning nobody can act on).
numpy caches those objects: they are built here once, before flushing, with their true values.

Memory (`keep_freed_memory`): the per-cell networks allocate tens of MB per layer per batch (a PPO
minibatch of 64 observations is 36 MB of channels, each activation 25 MB). glibc hands blocks that
large to `mmap` and gives them back to the kernel when freed, so every layer of every forward and
backward pass page-faults its output in afresh (20,000-35,000 faults per gradient step of the
per-cell trunk). Raising glibc's mmap and trim thresholds keeps freed blocks in the heap for the
next batch: no faults after the first step, about 10-20 % less CPU per gradient step on the 2-core
machine, and the same results (only where memory comes from changes). The process keeps its peak
heap instead of returning it between batches. Other C libraries are left as they are.
"""
import ctypes

import numpy as np
import torch

_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3  # glibc <malloc.h>
_KEEP_BYTES = 1 << 30  # blocks up to 1 GiB come from the heap; a freed heap top up to 2 GiB is kept
_GLIBC_MAX_MMAP_THRESHOLD = 32 << 20  # the largest threshold some glibc versions accept (64-bit)


def keep_freed_memory() -> bool:
    """Make glibc's malloc keep large freed blocks for reuse instead of unmapping them; False where the C
    library is not glibc (nothing changed)."""
    try:
        mallopt = ctypes.CDLL("libc.so.6").mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    if not (mallopt(_M_MMAP_THRESHOLD, _KEEP_BYTES) or mallopt(_M_MMAP_THRESHOLD, _GLIBC_MAX_MMAP_THRESHOLD)):
        return False
    return bool(mallopt(_M_TRIM_THRESHOLD, 2 * _KEEP_BYTES - 1))


for _float_type in (np.half, np.single, np.double, np.longdouble):
    np.finfo(_float_type)
torch.set_flush_denormal(True)
keep_freed_memory()
