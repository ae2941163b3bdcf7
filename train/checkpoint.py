"""The layout of a training run's folder and its atomic checkpoints.

    DIR/config.json            the run's settings (scenario included), written when the run starts
    DIR/latest.json            {"checkpoint": "ckpt-...", "timesteps": T}: the newest complete checkpoint
    DIR/ckpt-<T>/              policy.pt, policy_optimizer.pt, normalizer.json, state.json, config.json
                               and, for the online mask, mask.pt / mask.json / optimizer.pt / dataset.npz
                               (no pickles: tensors as state dicts, the rest JSON / npz)
    DIR/mask.pt, DIR/mask.json the newest mask, so `pallet eval --checkpoint DIR --mask learned` finds it
    DIR/episodes.csv           one row per finished episode
    DIR/updates.csv            one row per policy update (rates, utilisation, IoU, steps/s)
    DIR/tb/                    TensorBoard events

A checkpoint folder is filled under a temporary name, renamed into place (atomic on one file
system), and only then does `latest.json` (replaced atomically) point at it; older folders are
removed afterwards. A kill at any moment leaves the previous checkpoint intact and named. A
checkpoint folder on its own is a complete planner (what `assets/checkpoints/<preset>/` holds).
"""
from __future__ import annotations

import csv
import io
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Callable, Sequence

from pallet_suite.atomic import atomic_write
from pallet_suite.errors import CheckpointError

CONFIG_FILE = "config.json"
LATEST_FILE = "latest.json"
POLICY_FILE = "policy.pt"
POLICY_OPTIMIZER_FILE = "policy_optimizer.pt"
NORMALIZER_FILE = "normalizer.json"
LEGACY_POLICY_FILE = "policy.zip"
DEMONSTRATIONS_FILE = "demonstrations.npz"
STATE_FILE = "state.json"


def write_json(path: Path, data: dict) -> None:
    """Write JSON atomically (temporary file in the same folder, then os.replace)."""
    atomic_write(path, lambda handle: handle.write(json.dumps(data, indent=2).encode()))


def read_json(path: Path) -> dict:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise CheckpointError(f"{path}: unreadable ({exc})") from None


def save_checkpoint(run_dir: Path, timesteps: int, fill: Callable[[Path], None], keep: int = 1) -> Path:
    """Create DIR/ckpt-<timesteps> with `fill(folder)`, point latest.json at it, drop older ones."""
    name = f"ckpt-{timesteps:010d}"
    final = run_dir / name
    staging = Path(tempfile.mkdtemp(prefix=f".{name}-", dir=run_dir))
    try:
        fill(staging)
        if final.exists():
            shutil.rmtree(final)
        os.rename(staging, final)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    write_json(run_dir / LATEST_FILE, {"checkpoint": name, "timesteps": timesteps})
    folders = sorted(p for p in run_dir.glob("ckpt-*") if p.is_dir() and p.name != name)
    for old in folders[:max(0, len(folders) - (keep - 1))]:
        shutil.rmtree(old, ignore_errors=True)
    for stale in run_dir.glob(".ckpt-*"):
        shutil.rmtree(stale, ignore_errors=True)
    return final


def refuse_legacy(folder: Path) -> None:
    """CheckpointError for a folder written by an older version: its policy is a pickle, never loaded."""
    if (folder / LEGACY_POLICY_FILE).is_file() and not (folder / POLICY_FILE).is_file():
        raise CheckpointError(f"{folder}: a pickled {LEGACY_POLICY_FILE} from an older pallet_suite; it is not "
                              f"loaded, since unpickling can run code (retrain the planner with this version)")


def latest_checkpoint(path: str | Path) -> Path:
    """The checkpoint folder a run folder points at, or `path` itself if it is a checkpoint folder."""
    path = Path(path)
    if (path / LATEST_FILE).is_file():
        entry = read_json(path / LATEST_FILE)
        name = entry.get("checkpoint") if isinstance(entry, dict) else None
        if not isinstance(name, str) or not name.startswith("ckpt-") or Path(name).name != name:
            raise CheckpointError(f"{path / LATEST_FILE}: must be {{\"checkpoint\": \"ckpt-...\"}} naming a "
                                  f"folder beside it, got {entry!r}")
        folder = path / name
        refuse_legacy(folder)
        if not (folder / POLICY_FILE).is_file():
            raise CheckpointError(f"{path}: latest.json points at a missing checkpoint {folder.name}")
        return folder
    if (path / POLICY_FILE).is_file():
        return path
    refuse_legacy(path)
    raise CheckpointError(f"no trained planner at {path} (needs {LATEST_FILE} or {POLICY_FILE})")


class CsvLog:
    """An append-only CSV with fixed columns, flushed per row; `truncate` drops rows past a timestep."""

    def __init__(self, path: Path, columns: Sequence[str]) -> None:
        self.path, self.columns = path, list(columns)
        new = not path.exists() or path.stat().st_size == 0
        self._handle = open(path, "a", newline="")
        self._writer = csv.DictWriter(self._handle, fieldnames=self.columns, extrasaction="ignore")
        if new:
            self._writer.writeheader()
            self._handle.flush()

    def append(self, row: dict) -> None:
        self._writer.writerow(row)
        self._handle.flush()

    def close(self) -> None:
        self._handle.close()

    @staticmethod
    def truncate(path: Path, timesteps: int) -> None:
        """Keep only rows with `timesteps` <= the given value (what the checkpoint has seen)."""
        if not path.exists():
            return
        with open(path, newline="") as handle:
            reader = csv.DictReader(handle)
            columns, rows = reader.fieldnames or [], [r for r in reader if int(float(r["timesteps"])) <= timesteps]
        text = io.StringIO(newline="")
        writer = csv.DictWriter(text, fieldnames=columns)
        writer.writeheader()
        writer.writerows(rows)
        atomic_write(path, lambda handle: handle.write(text.getvalue().encode()))


def read_csv(path: Path) -> list[dict]:
    """Rows of a run's CSV log (empty when the file does not exist)."""
    if not path.exists():
        return []
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


PLANNER_FILES = (CONFIG_FILE, POLICY_FILE, STATE_FILE, "mask.pt", "mask.json")


def export_planner(run_dir: str | Path, dest: str | Path) -> Path:
    """Copy what a planner needs from a run's latest checkpoint into `dest` (no dataset, optimiser or
    normaliser: those only matter for training), e.g. to bundle it under assets/checkpoints/."""
    source, dest = latest_checkpoint(run_dir), Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    for name in PLANNER_FILES:
        if (source / name).is_file():
            shutil.copy2(source / name, dest / name)
    return dest
