"""One writer per folder: a second writer refuses with one line; a dead holder's lock is free; links are refused."""
import os
import signal
import subprocess
import sys

import pytest

from pallet_suite.folder_lock import LOCK_FILE, FolderLock, FolderLocked, LinkedPath, claim_folder, refuse_links

HOLD = ("import sys, time; from pallet_suite.folder_lock import FolderLock; FolderLock(sys.argv[1]).acquire(); "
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
    with pytest.raises(FolderLocked, match=f"{run} is being labelled by another process \\(pid {process.pid}\\)"):
        FolderLock(run, "labelled").acquire()
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    lock = FolderLock(run).acquire()
    assert (run / LOCK_FILE).read_text().strip() == str(os.getpid())
    lock.release()
    FolderLock(run).acquire().release()  # released means free again, in the same process too


def test_a_linked_lock_file_is_refused_and_its_target_untouched(tmp_path):
    run, outside = tmp_path / "run", tmp_path / "precious.txt"
    run.mkdir()
    outside.write_text("keep me")
    (run / LOCK_FILE).symlink_to(outside)
    with pytest.raises(LinkedPath, match="is a symbolic link"):
        FolderLock(run).acquire()
    assert outside.read_text() == "keep me"
    (run / LOCK_FILE).unlink()
    (run / LOCK_FILE).symlink_to(tmp_path / "missing")  # a dangling link is not created through either
    with pytest.raises(LinkedPath):
        FolderLock(run).acquire()
    assert not (tmp_path / "missing").exists()


def test_links_among_owned_entries_are_refused_at_any_depth(tmp_path):
    run, elsewhere = tmp_path / "run", tmp_path / "elsewhere"
    (run / "ckpt-1").mkdir(parents=True)
    elsewhere.mkdir()
    (run / "notes").symlink_to(elsewhere)
    refuse_links(run, ("ckpt-*",))  # not an owned name: left alone
    with pytest.raises(LinkedPath, match="notes"):
        refuse_links(run, ("*",))
    (run / "notes").unlink()
    (run / "ckpt-1" / "policy.pt").symlink_to(elsewhere / "policy.pt")
    with pytest.raises(LinkedPath, match="policy.pt"):
        claim_folder(run, "trained", ("*",))
    assert not (run / LOCK_FILE).exists()  # refused before the lock file was made


def test_claim_removes_only_a_dead_writers_temporary_files(tmp_path):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale, live, foreign = (tmp_path / f".tmp-{dead.pid}-abc.npz", tmp_path / f".tmp-{os.getpid()}-def.npz",
                            tmp_path / ".tmpxyz")
    for path in (stale, live, foreign):
        path.write_bytes(b"half")
    claim = claim_folder(tmp_path, "labelled", ("*",))
    claim.release()
    assert claim.removed == [stale] and not stale.exists() and live.exists() and foreign.exists()
    assert claim.note().startswith(f"removed 1 temporary file(s) in {tmp_path}")
