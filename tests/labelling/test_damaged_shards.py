"""A damaged label shard is a DatasetError naming the file and what is wrong, through the API and the CLI.

One row per damage: a name, a function that damages a good shard in place, and a fragment of the
message. The good shard has labels, labelled-cell maps, recorded cells and placed boxes, so every
array is there to damage.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Callable, NamedTuple

import numpy as np
import pytest
from click.testing import CliRunner

from pallet_suite.cli import main
from pallet_suite.labelling import dataset
from pallet_suite.labelling.dataset import DatasetError, read_records, read_shard, write_shard


class Damage(NamedTuple):
    name: str
    apply: Callable[[Path], None]
    message: str


def _arrays(path: Path) -> dict[str, np.ndarray]:
    with np.load(path) as data:
        return {k: data[k] for k in data.files}


def rewrite(change: Callable[[dict[str, np.ndarray]], None]) -> Callable[[Path], None]:
    """A damage that rewrites the shard's arrays after `change` edits them in place."""
    def apply(path: Path) -> None:
        arrays = _arrays(path)
        change(arrays)
        np.savez_compressed(path, **arrays)
    return apply


def bytes_damage(change: Callable[[bytes], bytes]) -> Callable[[Path], None]:
    return lambda path: path.write_bytes(change(path.read_bytes()))


def flip(data: bytes, start: int, count: int = 64) -> bytes:
    return data[:start] + bytes(b ^ 0xFF for b in data[start:start + count]) + data[start + count:]


def setitem(name: str, value) -> Callable[[dict], None]:
    return lambda arrays: arrays.__setitem__(name, value(arrays) if callable(value) else value)


def at(name: str, index, value) -> Callable[[dict], None]:
    def change(arrays: dict) -> None:
        arrays[name][index] = value
    return change


DAMAGES = [
    Damage("truncated to half", bytes_damage(lambda d: d[: len(d) // 2]), "not a readable label shard"),
    Damage("truncated to 10 bytes", bytes_damage(lambda d: d[:10]), "not a readable label shard"),
    Damage("empty file", bytes_damage(lambda d: b""), "not a readable label shard"),
    Damage("bytes flipped in the middle", bytes_damage(lambda d: flip(d, len(d) // 2)), "not a readable label shard"),
    Damage("bytes flipped near the start", bytes_damage(lambda d: flip(d, 40, 16)), "not a readable label shard"),
    Damage("directory flipped", bytes_damage(lambda d: flip(d, len(d) - 30, 30)), "not a readable label shard"),
    Damage("not a zip", bytes_damage(lambda d: b"junk" * 100), "not a readable label shard"),
    Damage("pickled array", rewrite(setitem("box", np.array([object()], dtype=object))), "not a readable"),
    Damage("no box array", rewrite(lambda a: a.pop("box")), "missing box"),
    Damage("no offsets", rewrite(lambda a: a.pop("offsets")), "missing offsets"),
    Damage("no scenario", rewrite(lambda a: a.pop("scenario")), "missing scenario"),
    Damage("offsets too short", rewrite(setitem("offsets", lambda a: a["offsets"][:-1])), "'offsets' has shape"),
    Damage("offsets not from 0", rewrite(setitem("offsets", lambda a: a["offsets"] + 1)), "offsets must rise"),
    Damage("offsets past the boxes", rewrite(at("offsets", -1, 10 ** 6)), "offsets must rise"),
    Damage("offsets decreasing", rewrite(setitem("offsets", lambda a: np.r_[0, a["offsets"][-1], a["offsets"][2:]])),
           "offsets must rise"),
    Damage("a box floating", rewrite(at("box_cell", (0, 2), 1)), "record 10: stored box at cell"),
    Damage("offsets are floats", rewrite(setitem("offsets", lambda a: a["offsets"].astype(float))),
           "'offsets' is a 1-d float64"),
    Damage("boxes of integers", rewrite(setitem("box", lambda a: a["box"].astype(np.int64))), "'box' is a 2-d int64"),
    Damage("boxes of 4 columns", rewrite(setitem("box", lambda a: a["box"][:, :4])), "'box' has shape"),
    Damage("boxes flat", rewrite(setitem("box", lambda a: a["box"].ravel())), "'box' is a 1-d"),
    Damage("one pose too few", rewrite(setitem("box_pose", lambda a: a["box_pose"][1:])), "'box_pose' has shape"),
    Damage("labels of another grid", rewrite(setitem("label", lambda a: a["label"][:, 1:])), "'label' has shape"),
    Damage("labels of integers", rewrite(setitem("label", lambda a: a["label"].astype(np.int8))), "'label' is a 3-d"),
    Damage("one seed too few", rewrite(setitem("seed", lambda a: a["seed"][1:])), "'seed' has shape"),
    Damage("scenario is a number", rewrite(setitem("scenario", np.array(5))), "'scenario' is a 0-d int64"),
    Damage("scenario not JSON", rewrite(setitem("scenario", np.array("{not json"))), "scenario is invalid"),
    Damage("scenario a list", rewrite(setitem("scenario", np.array("[1, 2]"))), "scenario is invalid"),
    Damage("format from the future", rewrite(setitem("version", np.array(99))), "label shard format 99"),
    Damage("negative seed", rewrite(at("seed", 0, -5)), "a noise seed is negative"),
    Damage("repeated index", rewrite(at("index", 1, 10)), "record indices repeat"),
    Damage("query orientation 9", rewrite(at("query_orientation", 0, 9)), "a query orientation is not one"),
    Damage("query cell off the pallet", rewrite(at("query_cell", 0, [0, 500])), "a query cell is off the pallet"),
    Damage("pose NaN", rewrite(at("box_pose", (0, 0), np.nan)), "a box pose is not finite"),
    Damage("box cell below the pallet", rewrite(at("box_cell", (0, 2), -1)), "does not rest on the boxes stored"),
    Damage("box cell off the pallet", rewrite(at("box_cell", (0, 0), 400)), "record 10: stored box at cell"),
    Damage("box orientation 7", rewrite(at("box_orientation", 0, 7)), "record 10: orientation must be in"),
    Damage("negative box size", rewrite(at("box", (0, 0), -6.0)), "record 10: box size"),
    Damage("query box NaN", rewrite(at("query_box", (1, 3), np.nan)), "record 11: box values must be finite"),
]


@pytest.fixture
def shard(tmp_path: Path, quick, quick_records) -> Path:
    """A good shard of the quick records: labels, a sparse labelled map, recorded cells, placed boxes."""
    grid = quick.grid_shape[:2]
    sparse = np.zeros(grid, dtype=bool)
    sparse[1:4, 1:4] = True
    records = [dataclasses.replace(r, label=np.ones(grid, dtype=bool)) for r in quick_records]
    records[0] = dataclasses.replace(records[0], labelled=sparse,
                                     query=dataclasses.replace(records[0].query, cell=(2, 2), failed=True))
    assert all(r.query.state.placed for r in records), "every record needs placed boxes to damage"
    path = tmp_path / "shards" / "shard-00000.npz"
    write_shard(path, quick, records)
    return path


def test_the_good_shard_reads(shard: Path, quick_records) -> None:
    assert [r.index for r in read_shard(shard)[1]] == [r.index for r in quick_records]


@pytest.mark.parametrize("damage", DAMAGES, ids=[d.name for d in DAMAGES])
def test_a_damaged_shard_is_a_dataset_error_naming_file_and_fault(damage: Damage, shard: Path) -> None:
    damage.apply(shard)
    for read in (read_shard, read_records):
        with pytest.raises(DatasetError) as error:
            read(shard.parent if read is read_records else shard)
        assert str(error.value).startswith(str(shard)) and damage.message in str(error.value)
        assert "\n" not in str(error.value)


def test_a_shard_over_the_size_limit_is_refused_before_unpacking(shard: Path, monkeypatch) -> None:
    monkeypatch.setattr(dataset, "MAX_SHARD_BYTES", 1000)
    with pytest.raises(DatasetError, match="over the label shard limit of 1000"):
        read_shard(shard)


def test_a_writer_refuses_a_folder_with_an_unnumbered_shard(tmp_path: Path, quick, shard: Path) -> None:
    (shard.parent / "shard-extra.npz").write_bytes(shard.read_bytes())
    with pytest.raises(DatasetError, match="shard-NNNNN.npz"):
        dataset.ShardWriter(shard.parent, quick)


CLI_DAMAGES = [d for d in DAMAGES if d.name in ("truncated to half", "bytes flipped in the middle", "no box array",
                                                 "offsets decreasing")]


@pytest.mark.parametrize("command", ["label", "mask-train"])
@pytest.mark.parametrize("damage", CLI_DAMAGES, ids=[d.name for d in CLI_DAMAGES])
def test_commands_report_a_damaged_shard_in_one_line_exit_2(command: str, damage: Damage, shard: Path,
                                                            tmp_path: Path) -> None:
    damage.apply(shard)
    argv = ["label", str(shard.parent), str(tmp_path / "out")] if command == "label" else \
        ["mask-train", str(shard.parent), "--out", str(tmp_path / "out")]
    result = CliRunner().invoke(main, argv)
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.exit_code == 2, result.output
    assert lines == [lines[0]] and lines[0].startswith(f"error: {shard}: ") and damage.message in lines[0]
    assert "Traceback" not in result.output
