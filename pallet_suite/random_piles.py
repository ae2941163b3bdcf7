"""Seeded random piles on the grid alone (no physics): cheap states for benchmarks and tests."""
from __future__ import annotations

import numpy as np

from pallet_suite.boxes import BoxSequence
from pallet_suite.pallet import PalletState
from pallet_suite.scenario import Scenario


def random_grid_pile(scenario: Scenario, boxes: int, rng: np.random.Generator) -> tuple[PalletState, BoxSequence]:
    """Drop up to `boxes` arriving boxes at random in-bounds, under-height cells; return the pile and the queue."""
    state = PalletState(scenario)
    sequence = BoxSequence(scenario.boxes, scenario.buffer_size, rng)
    for _ in range(boxes):
        box = sequence.take(0)
        orientation = int(rng.choice(scenario.orientations))
        cells = np.argwhere(state.feasible_space(state.extent(box, orientation)))
        if len(cells):
            state.place(box, orientation, *map(int, cells[rng.integers(len(cells))]))
    return state, sequence
