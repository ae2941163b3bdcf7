"""Planners by name: `make_planner("greedy", scenario, seed=0)`."""
from __future__ import annotations

import importlib

from pallet_suite.errors import PalletError
from pallet_suite.planners.base import Planner
from pallet_suite.scenario import Scenario

# name -> "module:class"; each class takes (scenario, seed=...).
PLANNERS: dict[str, str] = {
    "random": "pallet_suite.planners.random:RandomPlanner",
    "random-selection": "pallet_suite.planners.greedy:RandomSelectionPlanner",
    "random-placement": "pallet_suite.planners.greedy:RandomPlacementPlanner",
    "dbl": "pallet_suite.planners.rules:DeepestBottomLeftPlanner",
    "heightmap-min": "pallet_suite.planners.rules:HeightmapMinPlanner",
    "greedy": "pallet_suite.planners.greedy:GreedyPlanner",
}


def planner_names() -> list[str]:
    return list(PLANNERS)


def make_planner(name: str, scenario: Scenario, seed: int = 0) -> Planner:
    """Build the named planner; PalletError for an unknown name."""
    if name not in PLANNERS:
        raise PalletError(f"unknown planner '{name}' (known: {', '.join(PLANNERS)})")
    module, attribute = PLANNERS[name].split(":")
    return getattr(importlib.import_module(module), attribute)(scenario, seed=seed)
