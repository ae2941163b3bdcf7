"""Every ```python block of README.md and docs/*.md runs, each alone in a fresh interpreter.

A block runs as a newcomer would paste it: by itself (nothing from the blocks above it), from the
repository root, headless (MUJOCO_GL=egl). It must stay short: at most `CPU_LIMIT_S` seconds of
CPU (measured, so a loaded machine does not fail it), and `TIMEOUT_S` of wall time catches a hang.
The limit leaves room for what no block can avoid: importing torch, robosuite and SB3 alone costs 3-5 s
of CPU, and CPU time itself varies about 1.5x between runs on a shared 2-core runner (the robosuite
training block took 7-10 s here and 11.5 s on CI). A block whose first line is
`# doc-test: skip` is illustrative only and is not run (see docs/training.md).
"""
from __future__ import annotations

import os
import re
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SKIP = "# doc-test: skip"
CPU_LIMIT_S = 20.0
TIMEOUT_S = 300
FENCE = re.compile(r"^([ \t]*)```python[ \t]*\n(.*?)^\1```", re.MULTILINE | re.DOTALL)


def documents() -> list[Path]:
    """The documents whose blocks must run: the README and every page under docs/."""
    return [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def python_blocks(text: str) -> list[tuple[int, str]]:
    """(line of the opening fence, dedented code) of each ```python block in a Markdown text."""
    return [(text.count("\n", 0, m.start()) + 1, textwrap.dedent(m.group(2))) for m in FENCE.finditer(text)]


# Blocks known to fail, owned elsewhere: id -> why. Strict, so a fixed block must leave this list.
KNOWN_FAILING: dict[str, str] = {}


def _cases() -> list:
    cases = []
    for doc in documents():
        for line, code in python_blocks(doc.read_text()) if doc.exists() else ():
            name = f"{doc.relative_to(ROOT)}:{line}"
            marks = [pytest.mark.xfail(reason=KNOWN_FAILING[name], strict=True)] if name in KNOWN_FAILING else []
            cases.append(pytest.param(code, id=name, marks=marks))
    return cases


def test_fences_are_found():
    text = "intro\n```python\nx = 1\n```\n- item\n  ```python\n  y = 2\n  ```\n```bash\nls\n```\n"
    assert python_blocks(text) == [(2, "x = 1\n"), (6, "y = 2\n")]


@pytest.mark.parametrize("code", _cases())
def test_documented_block_runs(code: str):
    if code.lstrip().startswith(SKIP):
        pytest.skip("marked illustrative only")
    env = {**os.environ, "MUJOCO_GL": "egl", "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}
    returncode, stderr, cpu = _run_block(code, env)
    assert returncode == 0, f"the block failed:\n{code}\n--- stderr (end) ---\n{stderr[-3000:]}"
    assert cpu < CPU_LIMIT_S, f"the block took {cpu:.1f} s of CPU; keep documented blocks short (the `quick` preset)"


def _run_block(code: str, env: dict) -> tuple[int, str, float]:
    """(exit code, stderr, CPU seconds of the block's own process tree), from the block's own rusage:
    the process-wide children's total would also count other tests' workers reaped meanwhile."""
    with tempfile.TemporaryFile() as err:
        process = subprocess.Popen([sys.executable, "-c", code], cwd=ROOT, env=env, stdout=subprocess.DEVNULL,
                                   stderr=err)
        deadline = time.monotonic() + TIMEOUT_S
        while True:
            pid, status, usage = os.wait4(process.pid, os.WNOHANG)
            if pid:
                break
            if time.monotonic() > deadline:
                process.kill()
                process.wait()
                pytest.fail(f"the block ran over {TIMEOUT_S} s of wall time")
            time.sleep(0.05)
        process.returncode = os.waitstatus_to_exitcode(status)  # reaped here: Popen must not wait again
        err.seek(0)
        return process.returncode, err.read().decode(errors="replace"), usage.ru_utime + usage.ru_stime
