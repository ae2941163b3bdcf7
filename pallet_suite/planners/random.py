"""The `random` planner: uniform over the whole action space (slot, orientation, x, y)."""
from __future__ import annotations

import numpy as np

from pallet_suite.planners.base import Placement, Planner, PlanningState
from pallet_suite.scenario import Scenario


class RandomPlanner(Planner):
    """Uniform over slots (empty ones included), allowed orientations and cells, as an untrained policy."""

    name = "random"

    def __init__(self, scenario: Scenario, seed: int = 0) -> None:
        self.scenario = scenario
        self.reset(seed)

    def reset(self, seed: int | None = None) -> None:
        self.rng = np.random.default_rng(seed)

    def plan(self, state: PlanningState) -> Placement:
        length, width, _ = self.scenario.grid_shape
        orientations = self.scenario.orientations
        return Placement(int(self.rng.integers(len(state.buffer))),
                         orientations[int(self.rng.integers(len(orientations)))],
                         (int(self.rng.integers(length)), int(self.rng.integers(width))))
