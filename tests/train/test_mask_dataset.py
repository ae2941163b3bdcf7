"""The feasible dataset: FIFO eviction, the fixed 8:2 split, the recording policy, atomic save and resume."""
import numpy as np
import pytest

from pallet_suite.errors import PalletError
from pallet_suite.labelling.dataset import read_records
from pallet_suite.train.mask_dataset import MaskDataset, RecordingPolicy
from pallet_suite.train.mask_offline import _label_one, generate


@pytest.fixture(scope="module")
def records(quick):
    """Physics-labelled records from random play on the quick preset."""
    return [_label_one((quick, 7, i)) for i in range(12)]


def test_fifo_keeps_the_newest(quick, records):
    dataset = MaskDataset(quick, capacity=5)
    assert dataset.extend(records) == 12
    assert len(dataset) == 5 and dataset.added == 12
    assert [r.index for r in dataset.records()] == [7, 8, 9, 10, 11]
    kept = [r.query.seed for r in dataset.records()]
    assert kept == [r.query.seed for r in records[-5:]]


def test_split_is_eight_to_two_and_stable(quick, records):
    dataset = MaskDataset(quick, capacity=100)
    dataset.extend(records * 5)  # 60 records
    train, val = dataset.split("train"), dataset.split("val")
    assert (len(train), len(val)) == (48, 12)
    before = {r.index for r in val}
    small = MaskDataset(quick, capacity=40)
    small.extend(records * 5)
    assert {r.index for r in small.split("val")} <= before  # eviction never moves a record across
    with pytest.raises(PalletError):
        dataset.split("test")


def test_save_and_resume(quick, records, tmp_path):
    path = tmp_path / "buffer.npz"
    assert len(MaskDataset.resume(path, quick)) == 0
    dataset = MaskDataset(quick, capacity=8)
    dataset.extend(records)
    dataset.save(path)
    resumed = MaskDataset.resume(path, quick, capacity=8)
    assert [r.index for r in resumed.records()] == [r.index for r in dataset.records()]
    for a, b in zip(resumed.records(), dataset.records()):
        assert np.array_equal(a.label, b.label)
        assert np.array_equal(a.query.state.voxels, b.query.state.voxels)
        assert np.allclose(a.query.state.poses, b.query.state.poses)
        assert a.query.box == b.query.box and a.query.orientation == b.query.orientation
    resumed.extend(records[:1])
    assert resumed.records()[-1].index == 12  # numbering continues after the saved ids
    assert not list(tmp_path.glob(".tmp-*"))


def test_loads_labelling_shards(quick, tmp_path):
    generate(quick, tmp_path / "shards", 6, seed=2)
    dataset = MaskDataset.load(tmp_path / "shards", quick)
    assert len(dataset) == 6
    _, stored = read_records(tmp_path / "shards", quick)
    assert {r.query.seed for r in dataset.records()} == {r.query.seed for r in stored}


def test_unlabelled_or_wrong_grid_records_are_refused(quick, paper, records):
    dataset = MaskDataset(paper)
    with pytest.raises(PalletError, match="label map"):
        dataset.extend(records[:1])
    with pytest.raises(PalletError, match="capacity"):
        MaskDataset(quick, capacity=2)


def test_recording_policy():
    policy = RecordingPolicy(0.1)
    rng = np.random.default_rng(0)
    assert all(policy.should_record(True, rng) for _ in range(50))
    share = np.mean([policy.should_record(False, rng) for _ in range(4000)])
    assert 0.08 < share < 0.12
    assert not any(RecordingPolicy(0.0).should_record(False, rng) for _ in range(50))
    with pytest.raises(PalletError):
        RecordingPolicy(1.5)


def test_recording_schedule_thins_ordinary_steps_once_iou_is_flat():
    policy = RecordingPolicy(patience=2, min_fraction=0.25)
    assert [policy.fraction(s) for s in (0, 1, 2, 3, 4, 6, 100)] == [1, 1, 0.5, 0.5, 0.25, 0.25, 0.25]
    rng = np.random.default_rng(0)
    assert all(policy.keep(True, 100, rng) for _ in range(50))  # failed endings are always labelled
    assert 0.2 < np.mean([policy.keep(False, 100, rng) for _ in range(4000)]) < 0.3
    assert all(policy.keep(False, 0, rng) for _ in range(50))
    with pytest.raises(PalletError):
        RecordingPolicy(min_fraction=0.0)


def test_sparse_records_keep_their_labelled_cells_through_save_and_load(quick, records, tmp_path):
    import dataclasses

    labelled = np.zeros(quick.grid_shape[:2], dtype=bool)
    labelled[:3] = True
    dataset = MaskDataset(quick, capacity=8)
    dataset.extend([dataclasses.replace(records[0], labelled=labelled), records[1],
                    dataclasses.replace(records[2], labelled=np.ones_like(labelled))])
    dataset.save(tmp_path / "buffer.npz")
    sparse, full, all_cells = MaskDataset.load(tmp_path / "buffer.npz", quick).records()
    assert np.array_equal(sparse.labelled, labelled) and not sparse.full
    assert full.labelled is None and all_cells.labelled is None  # every cell labelled: a full map
