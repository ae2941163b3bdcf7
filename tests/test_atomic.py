"""atomic_write: all or nothing, and files readable like any other the user writes (checkpoints are shared)."""
import os

import pytest

from pallet_suite.atomic import atomic_write, remove_stale_temporaries


def test_written_file_has_the_usual_permissions(tmp_path):
    path = atomic_write(tmp_path / "a.bin", lambda handle: handle.write(b"x"))
    mask = os.umask(0)
    os.umask(mask)
    assert path.read_bytes() == b"x" and (path.stat().st_mode & 0o777) == (0o666 & ~mask)


def test_a_failed_write_leaves_the_old_file(tmp_path):
    path = atomic_write(tmp_path / "a.bin", lambda handle: handle.write(b"old"))

    def fail(handle):
        handle.write(b"half")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError):
        atomic_write(path, fail)
    assert path.read_bytes() == b"old" and [p.name for p in tmp_path.iterdir()] == ["a.bin"]


def test_the_temporary_file_is_named_for_its_writer(tmp_path):
    seen = []
    atomic_write(tmp_path / "a.bin", lambda handle: seen.extend(p.name for p in tmp_path.iterdir()))
    assert len(seen) == 1 and seen[0].startswith(f".tmp-{os.getpid()}-")


def test_stale_temporaries_of_a_dead_writer_are_removed(tmp_path):
    import subprocess
    import sys

    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    (tmp_path / f".tmp-{dead.pid}-x.npz").write_bytes(b"half")
    (tmp_path / f".tmp-{os.getpid()}-y.npz").write_bytes(b"mine")
    (tmp_path / ".tmp-99999999999999999999-z").write_bytes(b"no pid")
    assert remove_stale_temporaries(tmp_path) == [tmp_path / f".tmp-{dead.pid}-x.npz"]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([f".tmp-{os.getpid()}-y.npz",
                                                                  ".tmp-99999999999999999999-z"])
