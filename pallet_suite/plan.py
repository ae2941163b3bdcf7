"""Plan files (JSON): a preset or a scenario (not both) and an ordered list of placements, validated on load.

`{"preset": "paper", "placements": [{"box": {"size": [6, 6, 6], "density": 5000, "rigidity": 3},
"cell": [x, y], "orientation": 0}, ...]}`; `cell` is the box's minimum corner after rotation.
`pallet eval` and `pallet deploy` write the pallets they built as plans (`--save-plans`, `write_episode_plans`).
"""
from __future__ import annotations

import functools
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from pallet_suite.atomic import atomic_write
from pallet_suite.boxes import Box
from pallet_suite.errors import PalletError, PlanError
from pallet_suite.json_files import read_json
from pallet_suite.scenario import Scenario, load_scenario, preset_names
from pallet_suite.schema import check_keys, mapping

PLAN_KEYS = ("preset", "scenario", "placements")
PLACEMENT_KEYS = ("box", "cell", "orientation")


@dataclass(frozen=True)
class PlanStep:
    """One planned placement."""

    box: Box
    cell: tuple[int, int]
    orientation: int

    def to_dict(self) -> dict:
        """The step as a plan file's placement entry."""
        return {"box": self.box.to_dict(), "cell": list(self.cell), "orientation": self.orientation}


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


def plan_to_dict(scenario: Scenario, steps: Sequence[PlanStep], scenario_file: str | None = None) -> dict:
    """The plan file's JSON mapping of `steps` on `scenario`: a preset by name, or the scenario file
    `scenario_file` (relative to the plan's folder) when given."""
    named = {"scenario": scenario_file} if scenario_file is not None else {"preset": scenario.name}
    return {**named, "placements": [s.to_dict() for s in steps]}


SCENARIO_FILE = "scenario.yaml"  # written beside episode plans whose scenario is not a bundled preset as it ships


def episode_plan_path(folder: str | Path, seed: int) -> Path:
    """Where `write_episode_plans` puts the plan of the pallet built on `seed`."""
    return Path(folder) / f"seed-{seed}.json"


def check_new_plans(folder: str | Path, scenario: Scenario, seeds: Sequence[int], option: str = "--save-plans") -> None:
    """PalletError if writing the plans of `seeds` on `scenario` into `folder` would overwrite a file: an earlier
    run's plan, or its scenario file where this run's differs (the earlier plans would then name this one)."""
    taken = [path for path in map(functools.partial(episode_plan_path, folder), seeds) if path.exists()]
    if taken:
        raise PalletError(f"{option} {folder}: {taken[0]} already exists (an earlier run's plan); give an empty or "
                          f"new folder, nothing is overwritten")
    text, scenario_file = _scenario_text(scenario), Path(folder) / SCENARIO_FILE
    if text is not None and scenario_file.exists() and not (scenario_file.is_file()
                                                            and scenario_file.read_bytes() == text):
        raise PalletError(f"{option} {folder}: {scenario_file} already exists with another scenario (an earlier "
                          f"run's); give an empty or new folder, nothing is overwritten")


def _scenario_text(scenario: Scenario) -> bytes | None:
    """The scenario file written beside plans on `scenario`; None for a bundled preset as it ships (named)."""
    if scenario.name in preset_names() and load_scenario(preset=scenario.name).to_dict() == scenario.to_dict():
        return None
    return yaml.safe_dump(scenario.to_dict(), sort_keys=False).encode()


def write_episode_plans(folder: str | Path, scenario: Scenario, piles: Sequence[tuple[int, Sequence[PlanStep]]]
                        ) -> list[Path]:
    """Write each (seed, pile) as the plan file `seed-<seed>.json` in `folder`, atomically: the pallet an episode
    ended with, which `pallet transport` tests and `pallet simulate` or `pallet deploy --plan` rebuild. A
    scenario other than a bundled preset as it ships (a file, or a preset changed by an option) goes beside
    the plans as `scenario.yaml`, so each plan names exactly the scenario it was built in (`check_new_plans`
    first refuses a folder where that would overwrite anything)."""
    folder = Path(folder)
    text = _scenario_text(scenario)
    scenario_file = None if text is None else SCENARIO_FILE
    if text is not None:
        atomic_write(folder / SCENARIO_FILE, lambda handle: handle.write(text))
    written = []
    for seed, steps in piles:
        plan = (json.dumps(plan_to_dict(scenario, steps, scenario_file), indent=1) + "\n").encode()
        written.append(atomic_write(episode_plan_path(folder, seed), lambda handle, plan=plan: handle.write(plan)))
    return written
