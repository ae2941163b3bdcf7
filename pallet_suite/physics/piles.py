"""Staggered piles: the worst case for labelling cost, every box resting on up to four below it."""
from __future__ import annotations

from pallet_suite.boxes import Box
from pallet_suite.pallet import PalletState
from pallet_suite.physics.oracle import StabilityOracle
from pallet_suite.scenario import Scenario


def staggered_pile(scenario: Scenario, box: Box, boxes: int, oracle: StabilityOracle | None = None) -> PalletState:
    """Up to `boxes` copies of `box` in layers of square columns, each layer one cell off the one below.

    Every placement is settled by the oracle and must hold (PlacementError from the grid if it
    does not fit; AssertionError if the oracle calls it unstable).
    """
    oracle = oracle or StabilityOracle(scenario)
    state = PalletState(scenario)
    lx, ly, lz = state.extent(box, 0)
    layer = 0
    while len(state.placed) < boxes and (layer + 1) * lz <= state.shape[2]:
        offset = layer % 2
        for x in range(offset, state.shape[0] - lx + 1, lx):
            for y in range(offset, state.shape[1] - ly + 1, ly):
                if len(state.placed) < boxes:
                    verdict = oracle.place(state, state.candidate(box, 0, x, y))
                    assert verdict.stable, f"staggered pile fell at box {len(state.placed)}: {verdict.as_dict()}"
        layer += 1
    return state
