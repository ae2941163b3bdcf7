"""Plan files (JSON): a preset or a scenario (not both) and an ordered list of placements, validated on load.

`{"preset": "paper", "placements": [{"box": {"size": [6, 6, 6], "density": 5000, "rigidity": 3},
"cell": [x, y], "orientation": 0}, ...]}`; `cell` is the box's minimum corner after rotation.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any


from pallet_suite.boxes import Box
from pallet_suite.errors import PalletError, PlanError
from pallet_suite.json_files import read_json
from pallet_suite.scenario import Scenario, load_scenario
from pallet_suite.schema import check_keys, mapping

PLAN_KEYS = ("preset", "scenario", "placements")
PLACEMENT_KEYS = ("box", "cell", "orientation")


@dataclass(frozen=True)
class PlanStep:
    """One planned placement."""

    box: Box
    cell: tuple[int, int]
    orientation: int


def load_plan(path: str | Path) -> tuple[Scenario, list[PlanStep]]:
    """Read and validate a plan file; PlanError names the bad entry."""
    file = Path(path)
    return parse_plan(read_json(file, PlanError, "plan file"), base_dir=file.parent)


def parse_plan(data: Any, base_dir: Path = Path(".")) -> tuple[Scenario, list[PlanStep]]:
    """Validate a plan mapping (as read from JSON); a `scenario` path is relative to `base_dir`."""
    if not isinstance(data, dict):
        raise PlanError("a plan must be a JSON object with 'preset' (or 'scenario') and 'placements'")
    check_keys(data, PLAN_KEYS, "", PlanError)
    for key in ("scenario", "preset"):
        if key in data and (not isinstance(data[key], str) or not data[key]):
            raise PlanError(f"'{key}' must be a non-empty string, got {data[key]!r}")
    if "scenario" in data and "preset" in data:
        raise PlanError(f"a plan names a 'preset' or a 'scenario', not both (got preset {data['preset']!r} and "
                        f"scenario {data['scenario']!r})")
    if "scenario" in data:
        scenario = load_scenario(path=base_dir / data["scenario"])
    else:
        scenario = load_scenario(preset=data.get("preset", "paper"))
    raw = data.get("placements")
    if not isinstance(raw, list):
        raise PlanError("'placements' must be a list")
    return scenario, [parse_step(entry, i, scenario) for i, entry in enumerate(raw)]


def parse_step(entry: Any, index: int, scenario: Scenario) -> PlanStep:
    """Validate placement `index` of a plan against `scenario`."""
    where = f"placements[{index}]"
    mapping(entry, where, PlanError, PLACEMENT_KEYS)
    try:
        box = Box.from_dict(entry.get("box"))
    except PalletError as exc:
        raise PlanError(f"{where}.box: {exc}") from None
    cell = entry.get("cell")
    if (not isinstance(cell, list) or len(cell) != 2
            or not all(isinstance(c, int) and not isinstance(c, bool) for c in cell)):
        raise PlanError(f"{where}.cell must be two integers [x, y], got {cell!r}")
    orientation = entry.get("orientation", 0)
    if isinstance(orientation, bool) or not isinstance(orientation, int):
        raise PlanError(f"{where}.orientation must be an integer, got {orientation!r}")
    check_box(box, orientation, scenario, where)
    return PlanStep(box, (cell[0], cell[1]), orientation)


def check_box(box: Box, orientation: int, scenario: Scenario, where: str) -> None:
    """PlanError (prefixed with `where`) unless `box` may go on the pallet of `scenario` in `orientation`:
    an allowed orientation, no larger than the pallet, its size a multiple of the grid resolution."""
    if orientation not in scenario.orientations:
        raise PlanError(f"{where}: orientation {orientation} is not allowed in scenario '{scenario.name}' "
                        f"(allowed: {list(scenario.orientations)})")
    size = box.oriented_size(orientation)
    limits = (*scenario.pallet_size, scenario.max_height)
    if any(s > lim + 1e-9 for s, lim in zip(size, limits)):
        raise PlanError(f"{where}: box size {list(box.size)} in orientation {orientation} is larger than the pallet "
                        f"{list(limits)}")
    if any(not math.isclose(s / scenario.resolution, round(s / scenario.resolution)) for s in box.size):
        raise PlanError(f"{where}: box size {list(box.size)} is not a multiple of the grid resolution "
                        f"{scenario.resolution}")


def plan_to_dict(scenario: Scenario, steps: list[PlanStep]) -> dict:
    """The plan file's JSON mapping of `steps` on `scenario` (a preset, by name)."""
    return {"preset": scenario.name, "placements": [
        {"box": s.box.to_dict(), "cell": list(s.cell), "orientation": s.orientation} for s in steps]}
