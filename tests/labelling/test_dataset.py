import dataclasses

import numpy as np
import pytest

from pallet_suite.labelling import dataset
from pallet_suite.labelling.dataset import DatasetError, Record, ShardWriter, read_records, read_shard, write_shard
from pallet_suite.labelling.labeller import Labeller


def test_shard_round_trip_rebuilds_states_exactly(tmp_path, quick, quick_records):
    labelled = [Record(r.index, r.query, np.random.default_rng(r.index).random((12, 12)) > 0.5) for r in quick_records]
    write_shard(tmp_path / "a.npz", quick, labelled)
    scenario, back = read_shard(tmp_path / "a.npz")
    assert scenario.to_dict() == quick.to_dict()
    for original, loaded in zip(labelled, back):
        a, b = original.query, loaded.query
        assert loaded.index == original.index and b.box == a.box and b.orientation == a.orientation and b.seed == a.seed
        assert b.state.placed == a.state.placed
        assert np.array_equal(b.state.poses, a.state.poses)
        assert np.array_equal(b.state.voxels, a.state.voxels) and np.array_equal(b.state.heightmap, a.state.heightmap)
        assert np.array_equal(loaded.label, original.label)


def test_rebuilt_state_labels_like_the_original(quick, quick_records, tmp_path):
    write_shard(tmp_path / "a.npz", quick, quick_records[:2])
    _, back = read_shard(tmp_path / "a.npz", quick)
    labeller = Labeller.for_scenario(quick)
    for original, loaded in zip(quick_records, back):
        q, r = original.query, loaded.query
        assert (labeller.label(q.state, q.box, q.orientation, q.seed).feasible
                == labeller.label(r.state, r.box, r.orientation, r.seed).feasible).all()
    assert back[0].label is None


def test_writer_appends_and_knows_what_is_done(tmp_path, quick, quick_records):
    with ShardWriter(tmp_path / "ds", quick, shard_size=3) as writer:
        writer.extend(quick_records[:2])
    assert len(list((tmp_path / "ds").glob("shard-*.npz"))) == 1
    writer = ShardWriter(tmp_path / "ds", quick, shard_size=3)
    assert writer.done == {r.index for r in quick_records[:2]}
    with pytest.raises(DatasetError):
        writer.append(quick_records[0])
    with writer:
        writer.extend(quick_records[2:])
    _, records = read_records(tmp_path / "ds")
    assert sorted(r.index for r in records) == sorted(r.index for r in quick_records)


def test_failed_write_leaves_nothing_behind(tmp_path, quick, quick_records, monkeypatch):
    write_shard(tmp_path / "a.npz", quick, quick_records[:1])
    before = (tmp_path / "a.npz").read_bytes()

    def explode(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(dataset.np, "savez_compressed", explode)
    with pytest.raises(OSError):
        write_shard(tmp_path / "a.npz", quick, quick_records)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.npz"]
    assert (tmp_path / "a.npz").read_bytes() == before


def test_bad_inputs_are_dataset_errors(tmp_path, quick, paper, quick_records):
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(DatasetError):
        read_shard(tmp_path / "junk.npz")
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(DatasetError, match="missing"):
        read_shard(tmp_path / "other.npz")
    write_shard(tmp_path / "q.npz", quick, quick_records[:1])
    with pytest.raises(DatasetError, match="differs"):
        read_shard(tmp_path / "q.npz", paper)
    with pytest.raises(DatasetError):
        read_records(tmp_path / "missing")
    with pytest.raises(DatasetError):
        write_shard(tmp_path / "e.npz", quick, [])


def test_recorded_cell_failure_flag_and_labelled_cells_round_trip(tmp_path, quick, quick_records):
    grid = quick.grid_shape[:2]
    sparse = np.zeros(grid, dtype=bool)
    sparse[2:5, 3:6] = True
    records = [dataclasses.replace(quick_records[0], query=dataclasses.replace(quick_records[0].query, cell=(3, 4),
                                                                               failed=True),
                                   label=np.zeros(grid, dtype=bool), labelled=sparse),
               dataclasses.replace(quick_records[1], label=np.ones(grid, dtype=bool))]
    write_shard(tmp_path / "a.npz", quick, records)
    _, (first, second) = read_shard(tmp_path / "a.npz", quick)
    assert first.query.cell == (3, 4) and first.query.failed and np.array_equal(first.labelled, sparse)
    assert not first.full and second.full and second.labelled is None
    assert second.query.cell is None and not second.query.failed


def test_files_from_before_sparse_labels_load_as_full_maps(tmp_path, quick, quick_records):
    grid = quick.grid_shape[:2]
    write_shard(tmp_path / "new.npz", quick, [dataclasses.replace(r, label=np.ones(grid, dtype=bool))
                                             for r in quick_records])
    with np.load(tmp_path / "new.npz") as data:  # a version-1 file: no cell, failure flag or labelled map
        old = {k: data[k] for k in data.files if k not in ("query_cell", "query_failed", "labelled")}
    old["version"] = np.array(1)
    np.savez_compressed(tmp_path / "old.npz", **old)
    _, records = read_shard(tmp_path / "old.npz", quick)
    assert [r.index for r in records] == [r.index for r in quick_records]
    assert all(r.full and r.query.cell is None and not r.query.failed for r in records)


def test_a_record_stored_in_two_shards_is_refused(tmp_path, quick, quick_records):
    write_shard(tmp_path / "ds" / "shard-00000.npz", quick, quick_records[:2])
    write_shard(tmp_path / "ds" / "shard-00001.npz", quick, quick_records[1:3])  # a second writer's shard
    with pytest.raises(DatasetError, match=r"record 11 is stored twice \(shard-00000.npz and shard-00001.npz\)"):
        read_records(tmp_path / "ds")
    with pytest.raises(DatasetError, match="stored twice"):
        ShardWriter(tmp_path / "ds", quick)
