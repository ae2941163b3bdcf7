"""Torch code of the project runs with subnormal floats flushed to zero (they slow CPU arithmetic 3x)."""
import subprocess
import sys

import pytest

PROBE = "import torch, {module}; print((torch.tensor([1e-39]) * 1.0).item())"


@pytest.mark.parametrize("module", ["pallet_suite.train", "pallet_suite.masks.learned", "pallet_suite.masks.unet"])
def test_modules_running_torch_flush_subnormals(module):
    done = subprocess.run([sys.executable, "-c", PROBE.format(module=module)], capture_output=True, text=True,
                          check=True)
    assert float(done.stdout) == 0.0


def test_plain_torch_keeps_them():  # the probe can fail: without the setting the subnormal survives
    done = subprocess.run([sys.executable, "-c", PROBE.format(module="sys")], capture_output=True, text=True,
                          check=True)
    assert float(done.stdout) > 0.0
