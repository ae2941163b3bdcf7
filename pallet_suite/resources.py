"""Where the bundled data files live, the one lookup every path to `assets/` goes through.

The repository keeps `assets/` (scenarios, example plans, tag registry, CAN device files,
calibration, bundled checkpoints) at its top level. A built wheel ships that same folder as package
data, `pallet_suite/assets` (setup.py maps it there), found with `importlib.resources`; in an
editable install or a plain checkout the package has no such folder and the repository's own
`assets/` is used. Both ways, callers get a real directory on disk (files are opened by path, e.g.
by canopen and MuJoCo), so a zipped install is not supported.
"""
from __future__ import annotations

from importlib import resources
from pathlib import Path


def _assets_dir() -> Path:
    packaged = resources.files("pallet_suite") / "assets"
    if packaged.is_dir():
        return Path(str(packaged))
    return Path(__file__).resolve().parent.parent / "assets"


ASSETS_DIR: Path = _assets_dir()


def asset(*parts: str) -> Path:
    """Path of a bundled file or folder, e.g. `asset("plans", "example.json")` (it may not exist)."""
    return ASSETS_DIR.joinpath(*parts)
