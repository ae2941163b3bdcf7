"""atomic_write: all or nothing, and files readable like any other the user writes (checkpoints are shared)."""
import os

import pytest

from pallet_suite.atomic import atomic_write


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
