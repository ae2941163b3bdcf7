"""One trainer per run folder: a second trainer refuses with one line; a dead holder's lock is free."""
import os
import signal
import subprocess
import sys

import pytest

from pallet_suite.train.lock import LOCK_FILE, RunLock, RunLocked

HOLD = ("import sys, time; from pallet_suite.train.lock import RunLock; RunLock(sys.argv[1]).acquire(); "
        "print('held', flush=True); time.sleep(120)")


@pytest.fixture
def holder(tmp_path):
    """A live process holding the lock on tmp_path/run (killed with SIGKILL at the end)."""
    run = tmp_path / "run"
    run.mkdir()
    process = subprocess.Popen([sys.executable, "-c", HOLD, str(run)], stdout=subprocess.PIPE, text=True)
    assert process.stdout.readline().strip() == "held"
    yield run, process
    process.kill()
    process.wait()


def test_second_trainer_refuses_with_one_line(holder):
    run, process = holder
    done = subprocess.run([sys.executable, "-m", "pallet_suite.cli", "train", "--preset", "quick", "--steps", "32",
                           "--envs", "1", "--out", str(run)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and f"pid {process.pid}" in lines[0] and "being trained by another process" in lines[0]
    assert not (run / "config.json").exists()  # the refused trainer wrote nothing


def test_lock_of_a_killed_holder_is_free(holder):
    run, process = holder
    with pytest.raises(RunLocked):
        RunLock(run).acquire()
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    lock = RunLock(run).acquire()
    assert (run / LOCK_FILE).read_text().strip() == str(os.getpid())
    lock.release()
    RunLock(run).acquire().release()  # released means free again, in the same process too
