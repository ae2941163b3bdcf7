"""Label datasets on disk: a folder of npz shards, each written atomically, appendable and resumable.

A shard holds R records. Each record is a pallet state that can be rebuilt exactly (every placed
box's size, density, rigidity, orientation, cell and settled physics pose), the query box and
orientation, the noise seed, the record's index in its source, and optionally the label map.
Recorded queries also keep the cell the policy used and whether the step ended in failure, and a
sparse record keeps which cells its label decides (`labelled`; a record without it is a full
map). Files written before those fields existed load with their defaults (no cell, not failed,
full maps). Ragged per-record box lists are stored flat with offsets. The scenario travels with every shard as
JSON, so a shard is self-contained. A shard is first written to a temporary file in the same folder
and then moved into place with os.replace: a crash leaves either the whole shard or none of it.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Iterator, Sequence

import numpy as np

from pallet_suite.atomic import atomic_write
from pallet_suite.boxes import Box
from pallet_suite.errors import PalletError
from pallet_suite.labelling.states import Query
from pallet_suite.pallet import POSE_WIDTH, PalletState, PlacedBox
from pallet_suite.scenario import Scenario, parse_scenario

SHARD_GLOB = "shard-*.npz"
FORMAT_VERSION = 2  # 2: query cell, failure flag and labelled cells (version 1 files load as full maps)
NO_CELL = -1


class DatasetError(PalletError):
    """A label file or folder is missing, malformed or mixes scenarios."""


@dataclass(frozen=True)
class Record:
    """One stored query with its index in the source and, once labelled, its map.

    `labelled` (bool[L, W]) names the cells the label decides; None means every cell (a full map).
    On a record still to be labelled it is the request: the cells to label (see `labelling.sparse`).
    """

    index: int
    query: Query
    label: np.ndarray | None = None
    labelled: np.ndarray | None = None

    @property
    def full(self) -> bool:
        """True if the label (or the request) covers every cell."""
        return self.labelled is None or bool(np.all(self.labelled))


def _box_row(box: Box) -> list[float]:
    return [*box.size, box.density, box.rigidity]


def _box_from_row(row: np.ndarray) -> Box:
    return Box(tuple(float(v) for v in row[:3]), float(row[3]), float(row[4]))


def rebuild_state(scenario: Scenario, boxes: np.ndarray, orientations: np.ndarray, cells: np.ndarray,
                  poses: np.ndarray) -> PalletState:
    """The PalletState with these placed boxes at these cells and settled poses."""
    state = PalletState(scenario)
    for row, orientation, cell, pose in zip(boxes, orientations, cells, poses):
        box = _box_from_row(row)
        cell = tuple(int(c) for c in cell)
        extent = state.extent(box, int(orientation))
        if not state.in_bounds(cell[0], cell[1], extent) or cell[2] + extent[2] > state.shape[2]:
            raise DatasetError(f"stored box at cell {list(cell)} does not fit the scenario's pallet")
        state.add(PlacedBox(box, int(orientation), cell, extent), pose)
    return state


def write_shard(path: str | Path, scenario: Scenario, records: Sequence[Record]) -> Path:
    """Write `records` as one shard, atomically; labels are stored only if every record has one."""
    path = Path(path)
    if not records:
        raise DatasetError("a shard needs at least one record")
    placed = [r.query.state.placed for r in records]
    offsets = np.cumsum([0] + [len(p) for p in placed])
    flat = [b for p in placed for b in p]
    arrays = {
        "version": np.array(FORMAT_VERSION),
        "scenario": np.array(json.dumps(scenario.to_dict())),
        "index": np.array([r.index for r in records], dtype=np.int64),
        "offsets": offsets.astype(np.int64),
        "box": np.array([_box_row(b.box) for b in flat], dtype=np.float64).reshape(-1, 5),
        "box_orientation": np.array([b.orientation for b in flat], dtype=np.int8),
        "box_cell": np.array([b.cell for b in flat], dtype=np.int32).reshape(-1, 3),
        "box_pose": np.concatenate([r.query.state.poses for r in records]).reshape(-1, POSE_WIDTH),
        "query_box": np.array([_box_row(r.query.box) for r in records], dtype=np.float64),
        "query_orientation": np.array([r.query.orientation for r in records], dtype=np.int8),
        "seed": np.array([r.query.seed for r in records], dtype=np.int64),
        "query_cell": np.array([r.query.cell if r.query.cell is not None else (NO_CELL, NO_CELL) for r in records],
                               dtype=np.int32).reshape(-1, 2),
        "query_failed": np.array([r.query.failed for r in records], dtype=bool),
    }
    if all(r.label is not None for r in records):
        arrays["label"] = np.stack([np.asarray(r.label, dtype=bool) for r in records])
    if not all(r.full for r in records):
        grid = scenario.grid_shape[:2]
        arrays["labelled"] = np.stack([np.ones(grid, dtype=bool) if r.labelled is None else
                                       np.asarray(r.labelled, dtype=bool) for r in records])
    return atomic_write(path, lambda handle: np.savez_compressed(handle, **arrays), suffix=".npz")


def read_shard(path: str | Path, scenario: Scenario | None = None) -> tuple[Scenario, list[Record]]:
    """Records of one shard and its scenario; DatasetError if unreadable or not this scenario."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except (OSError, ValueError, EOFError) as exc:
        raise DatasetError(f"{path}: not a readable label shard ({exc})") from None
    missing = {"version", "scenario", "index", "offsets", "box", "box_orientation", "box_cell", "box_pose",
               "query_box", "query_orientation", "seed"} - set(arrays)
    if missing:
        raise DatasetError(f"{path}: not a label shard (missing {', '.join(sorted(missing))})")
    stored = parse_scenario(json.loads(str(arrays["scenario"])), source=str(path))
    if scenario is not None and stored.to_dict() != scenario.to_dict():
        raise DatasetError(f"{path}: recorded with scenario '{stored.name}', which differs from '{scenario.name}'")
    scenario = scenario or stored
    offsets, labels, labelled = arrays["offsets"], arrays.get("label"), arrays.get("labelled")
    count = len(arrays["index"])
    cells = arrays.get("query_cell", np.full((count, 2), NO_CELL))
    failed = arrays.get("query_failed", np.zeros(count, dtype=bool))
    records = []
    for r, index in enumerate(arrays["index"]):
        rows = slice(offsets[r], offsets[r + 1])
        state = rebuild_state(scenario, arrays["box"][rows], arrays["box_orientation"][rows],
                              arrays["box_cell"][rows], arrays["box_pose"][rows])
        cell = None if cells[r][0] == NO_CELL else (int(cells[r][0]), int(cells[r][1]))
        query = Query(state, _box_from_row(arrays["query_box"][r]), int(arrays["query_orientation"][r]),
                      int(arrays["seed"][r]), cell, bool(failed[r]))
        known = None if labelled is None or labelled[r].all() else labelled[r]
        records.append(Record(int(index), query, None if labels is None else labels[r], known))
    return scenario, records


def shard_paths(source: str | Path) -> list[Path]:
    """The shards of a dataset folder in order, or the single file given."""
    source = Path(source)
    if source.is_dir():
        return sorted(source.glob(SHARD_GLOB))
    if source.is_file():
        return [source]
    raise DatasetError(f"label data not found: {source}")


def read_records(source: str | Path, scenario: Scenario | None = None) -> tuple[Scenario, list[Record]]:
    """All records of a shard file or a dataset folder (one scenario throughout)."""
    paths = shard_paths(source)
    if not paths:
        raise DatasetError(f"{source}: no shards ({SHARD_GLOB}) in this folder")
    records: list[Record] = []
    for path in paths:
        scenario, part = read_shard(path, scenario)
        records.extend(part)
    return scenario, records


class ShardWriter:
    """Appends records to a dataset folder, one atomic shard per `shard_size` records.

    Shards are numbered after the ones already there, so a second run appends; `done` lists the
    source indices already stored, so an interrupted labelling run can resume where it stopped.
    """

    def __init__(self, folder: str | Path, scenario: Scenario, shard_size: int = 64) -> None:
        self.folder, self.scenario, self.shard_size = Path(folder), scenario, shard_size
        if self.folder.exists() and not self.folder.is_dir():
            raise DatasetError(f"output must be a folder, {self.folder} is a file")
        self.folder.mkdir(parents=True, exist_ok=True)
        existing = sorted(self.folder.glob(SHARD_GLOB))
        self._next = 1 + max((int(p.stem.split("-")[1]) for p in existing), default=-1)
        self.done: set[int] = set()
        for path in existing:
            self.done.update(r.index for r in read_shard(path, scenario)[1])
        self._pending: list[Record] = []

    def append(self, record: Record) -> None:
        if record.index in self.done:
            raise DatasetError(f"record {record.index} is already stored in {self.folder}")
        self._pending.append(record)
        self.done.add(record.index)
        if len(self._pending) >= self.shard_size:
            self.flush()

    def extend(self, records: Iterable[Record]) -> None:
        for record in records:
            self.append(record)

    def flush(self) -> None:
        """Write what is pending as one shard (sorted by index)."""
        if not self._pending:
            return
        pending = sorted(self._pending, key=lambda r: r.index)
        write_shard(self.folder / f"shard-{self._next:05d}.npz", self.scenario, pending)
        self._next += 1
        self._pending = []

    def __enter__(self) -> "ShardWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.flush()


def iter_labels(source: str | Path) -> Iterator[tuple[Record, np.ndarray]]:
    """(record, label) for every labelled record of a dataset, for training readers."""
    _, records = read_records(source)
    for record in records:
        if record.label is not None:
            yield record, record.label
