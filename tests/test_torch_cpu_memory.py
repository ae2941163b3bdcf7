"""Torch code of the project reuses freed memory: a large tensor allocated again after one is freed costs no
page faults (each fault is the kernel zeroing a fresh page: the per-cell networks' layers made 20k+ per step)."""
import platform
import subprocess
import sys

import pytest

# the setting is glibc's (mallopt); elsewhere the module leaves the allocator alone and says so
pytestmark = pytest.mark.skipif(platform.libc_ver()[0] != "glibc", reason="glibc's malloc settings only")

PROBE = """
import resource, {module}, torch
def faults():
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt
counts = []
for _ in range(20):  # 40 MB, allocated, written and freed, again and again
    before = faults()
    block = torch.empty(40 << 18)
    block.fill_(1.0)
    del block
    counts.append(faults() - before)
print(max(counts[-4:]))  # once the heap has settled (about 10 rounds), the most faults of one round
"""
PAGES = (40 << 20) // 4096  # a fresh 40 MB block faults in about this many 4 KiB pages


def _faults(module: str) -> int:
    done = subprocess.run([sys.executable, "-c", PROBE.format(module=module)], capture_output=True, text=True,
                          check=True)
    return int(done.stdout)


def test_modules_running_torch_reuse_freed_memory():
    assert _faults("pallet_suite.torch_cpu") < PAGES // 10


def test_plain_torch_faults_it_in_again():  # the probe can fail: without the setting the block is unmapped
    assert _faults("sys") > PAGES // 2
