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
Reading trusts nothing in the file: a truncated or corrupted archive, a missing array, a wrong dtype
or shape, offsets that do not cover the boxes, or a value out of range is a DatasetError naming the
file and the fault, never a traceback or a wrongly rebuilt state.
"""
from __future__ import annotations

import json
import struct
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Iterator, Sequence

import numpy as np

from pallet_suite.atomic import atomic_write
from pallet_suite.boxes import Box
from pallet_suite.errors import PalletError
from pallet_suite.folder_lock import claim_folder, refuse_links
from pallet_suite.json_files import parse_json
from pallet_suite.labelling.states import Query
from pallet_suite.pallet import POSE_WIDTH, PalletState, PlacedBox
from pallet_suite.scenario import Scenario, parse_scenario

SHARD_GLOB = "shard-*.npz"
LABEL_FOLDER = (SHARD_GLOB, ".tmp-*")  # what a label folder's writer owns: no symbolic link among them
# 2: query cell, failure flag and labelled cells (version 1 files load as full maps); 3: each record's own box
# catalog, where it is not the shard scenario's (episodes of a scenario that draws its catalog)
FORMAT_VERSION = 3
NO_CELL = -1
MAX_SHARD_BYTES = 2 ** 30  # unpacked; a 64-record shard of the paper preset is about 100 kB
# name -> (dtype kinds, shape); R: records, B: stored boxes (all records), L x W: the pallet grid.
ARRAYS: dict[str, tuple[str, tuple]] = {
    "version": ("iu", ()), "scenario": ("U", ()), "index": ("iu", ("R",)), "offsets": ("iu", ("R+1",)),
    "box": ("f", ("B", 5)), "box_orientation": ("iu", ("B",)), "box_cell": ("iu", ("B", 3)),
    "box_pose": ("f", ("B", POSE_WIDTH)), "query_box": ("f", ("R", 5)), "query_orientation": ("iu", ("R",)),
    "seed": ("iu", ("R",)),
}
OPTIONAL_ARRAYS: dict[str, tuple[str, tuple]] = {  # absent from version-1 files, or when not every record has one
    "query_cell": ("iu", ("R", 2)), "query_failed": ("b", ("R",)),
    "label": ("b", ("R", "L", "W")), "labelled": ("b", ("R", "L", "W")),
    "catalog_offsets": ("iu", ("R+1",)), "catalog_box": ("f", ("C", 5)), "catalog_count": ("iu", ("C",)),
}
CATALOG_ARRAYS = ("catalog_offsets", "catalog_box", "catalog_count")  # all three or none
KIND_NAMES = {"i": "signed integer", "u": "unsigned integer", "f": "float", "b": "bool", "U": "text"}
# What zipfile, zlib and numpy raise on a truncated, corrupted or foreign file.
UNREADABLE = (OSError, ValueError, EOFError, KeyError, MemoryError, NotImplementedError, struct.error,
              zipfile.BadZipFile, zlib.error)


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
    """The PalletState with these placed boxes at these cells and settled poses.

    Each box must lie on the pallet and rest where it would drop onto the boxes before it (every
    placement is made so), which also catches most boxes moved between records by wrong offsets.
    """
    state = PalletState(scenario)
    for row, orientation, cell, pose in zip(boxes, orientations, cells, poses):
        box = _box_from_row(row)
        cell = tuple(int(c) for c in cell)
        extent = state.extent(box, int(orientation))
        if not state.in_bounds(cell[0], cell[1], extent) or cell[2] + extent[2] > state.shape[2]:
            raise DatasetError(f"stored box at cell {list(cell)} does not fit the scenario's pallet")
        if cell[2] != state.drop_z(cell[0], cell[1], extent):
            raise DatasetError(f"stored box at cell {list(cell)} does not rest on the boxes stored before it "
                               f"(it would rest at z {state.drop_z(cell[0], cell[1], extent)})")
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
    catalogs = [r.query.state.scenario.catalog for r in records]
    if any(catalog != scenario.catalog for catalog in catalogs):  # drawn catalogs: each record keeps its own
        arrays["catalog_offsets"] = np.cumsum([0] + [len(c) for c in catalogs]).astype(np.int64)
        arrays["catalog_box"] = np.array([_box_row(b) for c in catalogs for b, _ in c], dtype=np.float64).reshape(-1, 5)
        arrays["catalog_count"] = np.array([n for c in catalogs for _, n in c], dtype=np.int64)
    if all(r.label is not None for r in records):
        arrays["label"] = np.stack([np.asarray(r.label, dtype=bool) for r in records])
    if not all(r.full for r in records):
        grid = scenario.grid_shape[:2]
        arrays["labelled"] = np.stack([np.ones(grid, dtype=bool) if r.labelled is None else
                                       np.asarray(r.labelled, dtype=bool) for r in records])
    return atomic_write(path, lambda handle: np.savez_compressed(handle, **arrays), suffix=".npz")


def _load_arrays(path: Path) -> dict[str, np.ndarray]:
    """Every array of the npz at `path`; DatasetError naming the file if it is not a readable npz or too large."""
    try:
        with zipfile.ZipFile(path) as archive:
            size = sum(info.file_size for info in archive.infolist())
        if size > MAX_SHARD_BYTES:
            raise DatasetError(f"{path}: {size} bytes unpacked, over the label shard limit of {MAX_SHARD_BYTES}")
        with np.load(path, allow_pickle=False) as data:
            return {name: data[name] for name in data.files}
    except UNREADABLE as exc:
        kind, detail = type(exc), " ".join(str(exc).split())[:200]
        name = kind.__name__ if kind.__module__ == "builtins" else f"{kind.__module__}.{kind.__name__}"
        raise DatasetError(f"{path}: not a readable label shard ({name}: {detail})") from None


def _check_dtypes(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """DatasetError naming the file and the array unless every array is there with its dtype and dimensions."""
    missing = set(ARRAYS) - set(arrays)
    if missing:
        raise DatasetError(f"{path}: not a label shard (missing {', '.join(sorted(missing))})")
    for name, (kinds, shape) in {**ARRAYS, **OPTIONAL_ARRAYS}.items():
        array = arrays.get(name)
        if array is not None and (array.dtype.kind not in kinds or array.ndim != len(shape)):
            raise DatasetError(f"{path}: damaged label shard: '{name}' is a {array.ndim}-d {array.dtype} array, "
                               f"expected {len(shape)}-d {' or '.join(KIND_NAMES[k] for k in kinds)}")


def _check_shapes(path: Path, arrays: dict[str, np.ndarray], grid: tuple[int, int]) -> None:
    """DatasetError naming the file and the array unless the shapes agree and the box offsets are consistent."""
    records, boxes = len(arrays["index"]), len(arrays["box"])
    present = [name for name in CATALOG_ARRAYS if name in arrays]
    if present and len(present) != len(CATALOG_ARRAYS):
        raise DatasetError(f"{path}: damaged label shard: it has {', '.join(present)} without the rest of "
                           f"{', '.join(CATALOG_ARRAYS)}")
    types = len(arrays["catalog_box"]) if present else 0
    sizes = {"R": records, "R+1": records + 1, "B": boxes, "C": types, "L": grid[0], "W": grid[1]}
    for name, (_, shape) in {**ARRAYS, **OPTIONAL_ARRAYS}.items():
        expected = tuple(sizes.get(d, d) for d in shape)
        if name in arrays and arrays[name].shape != expected:
            raise DatasetError(f"{path}: damaged label shard: '{name}' has shape {list(arrays[name].shape)}, "
                               f"expected {list(expected)} for {records} records of {boxes} boxes")
    # a record may hold no box, never an empty catalog
    for name, total, what, least in (("offsets", boxes, "box", 0), ("catalog_offsets", types, "catalog", 1)):
        offsets = arrays.get(name)
        if offsets is not None and (offsets[0] != 0 or offsets[-1] != total or np.any(np.diff(offsets) < least)):
            raise DatasetError(f"{path}: damaged label shard: {what} offsets must rise from 0 to {total}, "
                               f"got {offsets.tolist()[:8]}")


def _check_values(path: Path, arrays: dict[str, np.ndarray], scenario: Scenario) -> None:
    """DatasetError naming the file unless indices, seeds, query orientations and cells, and poses are in range.

    Stored boxes are checked as their pile is rebuilt (`rebuild_state`).
    """
    index, grid = arrays["index"], np.array(scenario.grid_shape[:2])
    cells = arrays.get("query_cell")
    problems = {
        "record indices repeat": len(np.unique(index)) != len(index),
        "a noise seed is negative": bool(np.any(arrays["seed"] < 0)),
        f"a query orientation is not one of the scenario's {list(scenario.orientations)}":
            not np.isin(arrays["query_orientation"], scenario.orientations).all(),
        "a query cell is off the pallet": cells is not None and not np.all(
            np.all(cells == NO_CELL, axis=1) | np.all((cells >= 0) & (cells < grid), axis=1)),
        "a box pose is not finite": not np.isfinite(arrays["box_pose"]).all(),
    }
    wrong = [problem for problem, found in problems.items() if found]
    if wrong:
        raise DatasetError(f"{path}: damaged label shard: {'; '.join(wrong)}")


def _stored_scenario(path: Path, arrays: dict[str, np.ndarray]) -> Scenario:
    """The scenario a shard carries; DatasetError naming the file if it is not valid JSON or no scenario."""
    version = int(arrays["version"])
    if not 1 <= version <= FORMAT_VERSION:
        raise DatasetError(f"{path}: label shard format {version}, this version reads 1 to {FORMAT_VERSION}")
    try:
        return parse_scenario(parse_json(str(arrays["scenario"]), DatasetError, "JSON"), source=str(path))
    except ValueError as exc:  # DatasetError past a JSON bound, ScenarioError
        raise DatasetError(f"{path}: the shard's scenario is invalid ({' '.join(str(exc).split())[:200]})") from None


def _records(path: Path, arrays: dict[str, np.ndarray], scenario: Scenario) -> list[Record]:
    """The checked arrays as Records; a stored box that does not fit the scenario is a DatasetError naming it."""
    offsets, labels, labelled = arrays["offsets"], arrays.get("label"), arrays.get("labelled")
    count = len(arrays["index"])
    cells = arrays.get("query_cell", np.full((count, 2), NO_CELL))
    failed = arrays.get("query_failed", np.zeros(count, dtype=bool))
    catalog_offsets = arrays.get("catalog_offsets")
    records = []
    for r, index in enumerate(arrays["index"]):
        rows = slice(offsets[r], offsets[r + 1])
        try:
            own = scenario if catalog_offsets is None else _with_catalog(
                scenario, arrays, slice(catalog_offsets[r], catalog_offsets[r + 1]))
            state = rebuild_state(own, arrays["box"][rows], arrays["box_orientation"][rows],
                                  arrays["box_cell"][rows], arrays["box_pose"][rows])
            box = _box_from_row(arrays["query_box"][r])
        except PalletError as exc:
            raise DatasetError(f"{path}: record {int(index)}: {exc}") from None
        cell = None if cells[r][0] == NO_CELL else (int(cells[r][0]), int(cells[r][1]))
        query = Query(state, box, int(arrays["query_orientation"][r]), int(arrays["seed"][r]), cell, bool(failed[r]))
        known = None if labelled is None or labelled[r].all() else labelled[r]
        records.append(Record(int(index), query, None if labels is None else labels[r], known))
    return records


def _with_catalog(scenario: Scenario, arrays: dict[str, np.ndarray], rows: slice) -> Scenario:
    """`scenario` with the box catalog stored at `rows` (a record's own); PalletError on a box or count out of range."""
    from dataclasses import replace

    counts = arrays["catalog_count"][rows]
    if np.any(counts < 1):
        raise DatasetError("a catalog count is below 1")
    catalog = tuple((_box_from_row(row), int(n)) for row, n in zip(arrays["catalog_box"][rows], counts))
    return replace(scenario, catalog=catalog, box_friction=(), catalog_draw=None)


def read_shard(path: str | Path, scenario: Scenario | None = None) -> tuple[Scenario, list[Record]]:
    """Records of one shard and its scenario.

    DatasetError, naming the file and what is wrong, if it is unreadable (truncated, corrupted, not
    an npz), lacks an array, holds one of the wrong dtype or shape, has offsets that do not match
    its boxes, values out of range, or was recorded with another scenario than `scenario`.
    """
    path = Path(path)
    arrays = _load_arrays(path)
    _check_dtypes(path, arrays)
    stored = _stored_scenario(path, arrays)
    if scenario is not None and stored.to_dict() != scenario.to_dict():
        raise DatasetError(f"{path}: recorded with scenario '{stored.name}', which differs from '{scenario.name}'")
    scenario = scenario or stored
    _check_shapes(path, arrays, scenario.grid_shape[:2])
    _check_values(path, arrays, scenario)
    return scenario, _records(path, arrays, scenario)


def shard_paths(source: str | Path) -> list[Path]:
    """The shards of a dataset folder in order, or the single file given."""
    source = Path(source)
    if source.is_dir():
        return sorted(source.glob(SHARD_GLOB))
    if source.is_file():
        return [source]
    raise DatasetError(f"label data not found: {source}")


def _read_shards(paths: Sequence[Path], scenario: Scenario | None) -> tuple[Scenario | None, list[Record]]:
    """The records of `paths` in order; DatasetError if a record index is stored in two shards (which only
    two writers labelling into one folder at once produce: each would resume from the same shards)."""
    records: list[Record] = []
    stored_in: dict[int, Path] = {}
    for path in paths:
        scenario, part = read_shard(path, scenario)
        for record in part:
            first = stored_in.setdefault(record.index, path)
            if first != path:
                raise DatasetError(f"{path.parent}: record {record.index} is stored twice ({first.name} and "
                                   f"{path.name}): two writers labelled into this folder; label again into a "
                                   f"new folder")
        records.extend(part)
    return scenario, records


def read_records(source: str | Path, scenario: Scenario | None = None) -> tuple[Scenario, list[Record]]:
    """All records of a shard file or a dataset folder (one scenario throughout, each record once)."""
    paths = shard_paths(source)
    if not paths:
        raise DatasetError(f"{source}: no shards ({SHARD_GLOB}) in this folder")
    return _read_shards(paths, scenario)


def _shard_number(path: Path) -> int:
    """The NNNNN of a folder's shard-NNNNN.npz; DatasetError for another name, which would break the numbering."""
    number = path.stem.removeprefix("shard-")
    if not (number.isascii() and number.isdigit()):
        raise DatasetError(f"{path}: a shard of a label folder is named shard-NNNNN.npz")
    return int(number)


class ShardWriter:
    """Appends records to a dataset folder, one atomic shard per `shard_size` records.

    Shards are numbered after the ones already there, so a second run appends; `done` lists the
    source indices already stored, so an interrupted labelling run can resume where it stopped.
    The folder is claimed first (pallet_suite.folder_lock): a second live writer is refused
    (FolderLocked), a shard that is a symbolic link is refused (LinkedPath), and a killed writer's
    temporary files are removed (`claim.note()` says which). The claim ends when the writer is
    used as a context manager and leaves it, or with `close()`.
    """

    def __init__(self, folder: str | Path, scenario: Scenario, shard_size: int = 64) -> None:
        self.folder, self.scenario, self.shard_size = Path(folder), scenario, shard_size
        if self.folder.exists() and not self.folder.is_dir():
            raise DatasetError(f"output must be a folder, {self.folder} is a file")
        refuse_links(self.folder, LABEL_FOLDER)  # the shards are read first, and never through a link
        existing = sorted(self.folder.glob(SHARD_GLOB))
        self.done: set[int] = self._stored(existing)  # before the claim: a damaged folder is left as it was
        self.folder.mkdir(parents=True, exist_ok=True)
        self.claim = claim_folder(self.folder, "labelled", LABEL_FOLDER)
        try:
            if sorted(self.folder.glob(SHARD_GLOB)) != existing:  # a writer finished in between
                existing = sorted(self.folder.glob(SHARD_GLOB))
                self.done = self._stored(existing)
        except BaseException:
            self.claim.release()
            raise
        self._next = 1 + max((_shard_number(p) for p in existing), default=-1)
        self._pending: list[Record] = []

    def _stored(self, shards: Sequence[Path]) -> set[int]:
        """The record indices `shards` hold (each once, shards named shard-NNNNN.npz)."""
        for path in shards:
            _shard_number(path)
        return {r.index for r in _read_shards(shards, self.scenario)[1]}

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

    def close(self) -> None:
        """Write what is pending, then release the folder."""
        try:
            self.flush()
        finally:
            self.claim.release()

    def __enter__(self) -> "ShardWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def iter_labels(source: str | Path) -> Iterator[tuple[Record, np.ndarray]]:
    """(record, label) for every labelled record of a dataset, for training readers."""
    _, records = read_records(source)
    for record in records:
        if record.label is not None:
            yield record, record.label
