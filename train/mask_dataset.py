"""The feasible dataset of online mask learning: a FIFO of labelled records, split 8:2, kept on disk.

Records are the labelling package's (`pallet_suite.labelling.dataset.Record`: placed boxes with
cells and settled poses, query box, orientation, noise seed, label map), so shards written by the
labelling farm load directly and the buffer persists in the same format: one shard, written
atomically. Each record gets a running id when it enters; ids with `id % 5 == 4` are validation,
the rest training, so the 8:2 split is exact and a record never changes side as old ones leave.
A record may be sparse (its `labelled` map names the cells its label decides); online learning
labels every validation id fully (`is_validation`), so validation scores stay comparable with
full-map training.

`RecordingPolicy` is the paper's rule for which rollout steps to label: every step that ended
unstable, any other with probability 0.1; and the schedule that thins the ordinary steps once the
mask's validation IoU has stopped rising (`fraction`).
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from pallet_suite.errors import PalletError
from pallet_suite.labelling.dataset import Record, read_records, write_shard
from pallet_suite.scenario import Scenario

VAL_EVERY = 5  # one record in five is validation: the paper's 8:2 split
DEFAULT_CAPACITY = 16_000


def is_validation(record_id: int) -> bool:
    """The fixed 8:2 split: one id in five is validation."""
    return record_id % VAL_EVERY == VAL_EVERY - 1


@dataclass(frozen=True)
class RecordingPolicy:
    """Which rollout steps go to the labeller: unstable endings always, other steps with `probability`.

    Schedule: the envs record ordinary steps at `probability`; the learner keeps `fraction(stale)`
    of them, where `stale` counts the policy updates since validation IoU last rose by `min_gain`.
    The fraction halves after every `patience` stale updates, down to `min_fraction`, and is back to
    1 as soon as IoU rises again (a new kind of pile the mask gets wrong). Failed endings (unstable or
    infeasible: the mask's mistakes) are always kept.
    """

    probability: float = 0.1
    patience: int = 4
    min_gain: float = 0.005
    min_fraction: float = 0.125

    def __post_init__(self) -> None:
        if not 0.0 <= self.probability <= 1.0:
            raise PalletError(f"recording probability must lie in [0, 1], got {self.probability}")
        if self.patience < 1 or not 0.0 < self.min_fraction <= 1.0:
            raise PalletError("recording patience must be positive and min_fraction lie in (0, 1]")

    def should_record(self, ended_unstable: bool, rng: np.random.Generator) -> bool:
        """Draws from `rng` only for ordinary steps, so unstable endings do not shift the stream."""
        return ended_unstable or bool(rng.random() < self.probability)

    def fraction(self, stale: int) -> float:
        """The share of recorded ordinary steps kept after `stale` updates without an IoU gain."""
        return max(self.min_fraction, 0.5 ** (stale // self.patience))

    def keep(self, failed: bool, stale: int, rng: np.random.Generator) -> bool:
        """Whether the learner labels a recorded step (draws from `rng` only for ordinary steps)."""
        return failed or bool(rng.random() < self.fraction(stale))


class MaskDataset:
    """FIFO of labelled records (oldest leave first once `capacity` is reached), with a fixed 8:2 split."""

    def __init__(self, scenario: Scenario, capacity: int = DEFAULT_CAPACITY) -> None:
        if capacity < VAL_EVERY:
            raise PalletError(f"dataset capacity must be at least {VAL_EVERY}, got {capacity}")
        self.scenario, self.capacity = scenario, capacity
        self._records: deque[Record] = deque(maxlen=capacity)
        self._next_id = 0

    def __len__(self) -> int:
        return len(self._records)

    @property
    def added(self) -> int:
        """Records ever added (the next record's id)."""
        return self._next_id

    def extend(self, records: Iterable[Record]) -> int:
        """Append labelled records (re-numbered by arrival); returns how many were added."""
        count = 0
        for record in records:
            self._records.append(self._checked(self._next_id, record))
            self._next_id += 1
            count += 1
        return count

    def _checked(self, record_id: int, record: Record) -> Record:
        grid = self.scenario.grid_shape[:2]
        if record.label is None or record.label.shape != grid:
            raise PalletError(f"a dataset record needs a {grid[0]}x{grid[1]} label map")
        if record.labelled is not None and record.labelled.shape != grid:
            raise PalletError(f"a dataset record's labelled cells must be a {grid[0]}x{grid[1]} map")
        labelled = None if record.full else np.asarray(record.labelled, dtype=bool)
        return Record(record_id, record.query, np.asarray(record.label, dtype=bool), labelled)

    def split(self, part: str) -> list[Record]:
        """'train' or 'val' records, oldest first."""
        if part not in ("train", "val"):
            raise PalletError(f"split must be 'train' or 'val', got {part!r}")
        want_val = part == "val"
        return [r for r in self._records if is_validation(r.index) == want_val]

    def records(self) -> Sequence[Record]:
        return tuple(self._records)

    def save(self, path: str | Path) -> Path:
        """Write the buffer as one shard file, atomically (a crash keeps the previous file)."""
        if not self._records:
            raise PalletError("cannot save an empty mask dataset")
        return write_shard(path, self.scenario, list(self._records))

    @classmethod
    def load(cls, path: str | Path, scenario: Scenario | None = None,
             capacity: int = DEFAULT_CAPACITY) -> "MaskDataset":
        """A buffer from a saved file or from labelling shards (a file or folder); ids continue after it.

        Saved ids are kept, so validation records stay validation; records from other sources are
        numbered in the order read. Unlabelled records are skipped.
        """
        scenario, records = read_records(path, scenario)
        dataset = cls(scenario, capacity)
        labelled = [r for r in records if r.label is not None]
        ids = [r.index for r in labelled]
        if len(set(ids)) == len(ids) and ids == sorted(ids):
            for record in labelled[-capacity:]:
                dataset._records.append(dataset._checked(record.index, record))
            dataset._next_id = ids[-1] + 1 if ids else 0
        else:
            dataset.extend(labelled[-capacity:])
        return dataset

    @classmethod
    def resume(cls, path: str | Path, scenario: Scenario, capacity: int = DEFAULT_CAPACITY) -> "MaskDataset":
        """The saved buffer at `path` if it exists, else an empty one."""
        return cls.load(path, scenario, capacity) if Path(path).exists() else cls(scenario, capacity)
