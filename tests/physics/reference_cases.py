"""The placements of the verdict-identity fixture: seeded grid piles of the paper preset, random candidates.

`python -m tests.physics.reference_cases` rewrites tests/physics/data/verdicts_reference.json with the
oracle of the day (support-closure affected sets, as the test judges). The file first held the
verdicts of the per-judge-compiled oracle from before the scene cache and the vectorised measure; it
was rewritten when the crush lid's joint got the box's inertia (`pallet_suite.physics.scene`), which
changed no stable/unstable verdict of the 300 and the reason of three unstable ones.
"""
from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from pallet_suite.pallet import PalletState, PlacedBox
from pallet_suite.random_piles import random_grid_pile
from pallet_suite.scenario import load_scenario

FIXTURE = Path(__file__).parent / "data" / "verdicts_reference.json"
PILES = 30
PER_PILE = 10


def cases() -> Iterator[tuple[PalletState, PlacedBox, np.random.Generator | None]]:
    """(pile, candidate, noise generator or None) for PILES x PER_PILE placements, the same every run."""
    scenario = load_scenario(preset="paper")
    for seed in range(PILES):
        rng = np.random.default_rng(1000 + seed)
        state, _ = random_grid_pile(scenario, int(rng.integers(4, 36)), rng)
        done = 0
        while done < PER_PILE:
            box = scenario.box_types[int(rng.integers(len(scenario.box_types)))]
            orientation = int(rng.choice(scenario.orientations))
            cells = np.argwhere(state.feasible_space(state.extent(box, orientation)))
            if not len(cells):
                continue
            x, y = map(int, cells[rng.integers(len(cells))])
            noisy = done % 2 == 1
            yield state, state.candidate(box, orientation, x, y), (np.random.default_rng([seed, done]) if noisy else None)
            done += 1


def record() -> list[dict]:
    """Verdicts and affected sets of every case under the oracle of the day (support-closure rule)."""
    from pallet_suite.physics.oracle import StabilityOracle, affected_sets

    oracle, rows = None, []
    for state, placed, rng in cases():
        oracle = oracle or StabilityOracle(state.scenario, reach="support")
        free, fixed = affected_sets(state, placed, reach="support")
        verdict = oracle.judge(state, placed, rng)
        rows.append({**verdict.as_dict(), "sim_time": verdict.sim_time, "free": free, "fixed": fixed})
    return rows


if __name__ == "__main__":
    FIXTURE.write_text(json.dumps(record(), indent=0))
