"""Records of a scenario that draws its catalog keep each record's own catalog (shard format 3), so a state
rebuilt from disk reads the same as the one recorded (the boxes still to come, the hard/soft split); a shard of a
fixed catalog stores none; a damaged catalog is a DatasetError naming it."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pallet_suite.cells import OptionEncoder
from pallet_suite.labelling.dataset import DatasetError, Record, read_shard, write_shard
from pallet_suite.labelling.states import mid_episode_queries
from pallet_suite.scenario import load_scenario


@pytest.fixture(scope="module")
def general():
    return load_scenario("general")


@pytest.fixture(scope="module")
def drawn_shard(general, tmp_path_factory) -> tuple[Path, list]:
    queries = mid_episode_queries(general, 4, seed=3)
    path = tmp_path_factory.mktemp("drawn") / "shard-0.npz"
    write_shard(path, general, [Record(i, q) for i, q in enumerate(queries)])
    return path, queries


def test_each_record_comes_back_with_its_own_catalog_and_encodes_the_same(general, drawn_shard):
    path, queries = drawn_shard
    _, records = read_shard(path, general)
    encoder = OptionEncoder(general)
    assert len({q.state.scenario.catalog for q in queries}) == 4
    for query, record in zip(queries, records):
        rebuilt = record.query.state
        assert rebuilt.scenario.catalog == query.state.scenario.catalog and rebuilt.scenario.catalog_draw is None
        channels, _ = encoder.encode(rebuilt, record.query.box, record.query.orientation)
        recorded, _ = encoder.encode(query.state, query.box, query.orientation)
        assert np.array_equal(channels, recorded)


def test_a_fixed_catalog_stores_none(tmp_path):
    paper = load_scenario("paper")
    path = write_shard(tmp_path / "shard-0.npz", paper, [Record(0, q) for q in mid_episode_queries(paper, 1)])
    with np.load(path) as data:
        assert not {"catalog_offsets", "catalog_box", "catalog_count"} & set(data.files)
    assert read_shard(path, paper)[1][0].query.state.scenario.catalog == paper.catalog


def _damaged(path: Path, out: Path, change) -> Path:
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    change(arrays)
    np.savez_compressed(out, **arrays)
    return out


@pytest.mark.parametrize("change, message", [
    (lambda a: a.pop("catalog_count"), "without the rest"),
    (lambda a: a.__setitem__("catalog_offsets", a["catalog_offsets"][:-1]), "'catalog_offsets' has shape"),
    (lambda a: a["catalog_offsets"].__setitem__(1, 0), "catalog offsets must rise"),
    (lambda a: a["catalog_count"].__setitem__(0, 0), "a catalog count is below 1"),
    (lambda a: a["catalog_box"].__setitem__((0, 3), -5.0), "record 0"),
])
def test_a_damaged_catalog_is_named(general, drawn_shard, tmp_path, change, message):
    damaged = _damaged(drawn_shard[0], tmp_path / "shard-0.npz", change)
    with pytest.raises(DatasetError, match=message):
        read_shard(damaged, general)
