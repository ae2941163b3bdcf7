"""`pallet bench physics`: milliseconds per stability check on pallets holding 0-40 boxes.

Piles come from seeded random stable play: random boxes and orientations dropped at the lowest
cells the heuristic mask allows, kept only when the oracle says stable. Each figure is the median
over `repeats` checks of random heuristic-feasible placements on that pile, one core. The same
checks run without the affected-set restriction and without early exit, side by side, so the
gain of each is measured in the same run.
"""
from __future__ import annotations

import statistics
import time

import numpy as np

from pallet_suite.masks.geometric import HeuristicMask
from pallet_suite.pallet import PalletState
from pallet_suite.physics.oracle import SettleConfig, StabilityOracle, commit
from pallet_suite.scenario import Scenario, load_scenario

PILE_SIZES = (0, 10, 20, 30, 40)


def random_stable_piles(scenario: Scenario, sizes: tuple[int, ...], seed: int) -> dict[int, PalletState]:
    """Snapshots of one seeded random stable play at each pile size it reaches.

    Boxes arrive in a seeded random order and stand on their smallest face in a random column of
    a grid of those faces; a hard box only goes on hard boxes, and every placement must pass the
    oracle (with placement noise). Pure random play stalls near 25 boxes, long before 40.
    """
    rng = np.random.default_rng(seed)
    oracle = StabilityOracle(scenario)
    state = PalletState(scenario)
    order = [scenario.boxes[i] for i in rng.permutation(len(scenario.boxes))]
    piles = {0: state.copy()} if 0 in sizes else {}
    for box in order:
        orientation = min(scenario.orientations, key=lambda o: box.oriented_size(o)[0] * box.oriented_size(o)[1])
        lx, ly, _ = state.extent(box, orientation)
        columns = [(x, y) for x in range(0, state.shape[0] - lx + 1, lx) for y in range(0, state.shape[1] - ly + 1, ly)]
        for index in rng.permutation(len(columns)):
            x, y = columns[index]
            if not state.fits(box, orientation, x, y):
                continue
            candidate = state.candidate(box, orientation, x, y)
            below = [state.placed[j].box.rigidity for j in state.supporters(candidate)]
            if box.rigidity > min(below, default=box.rigidity):
                continue
            verdict = oracle.judge(state, candidate, rng)
            if verdict.stable:
                commit(state, candidate, verdict)
                break
        if len(state.placed) in sizes:
            piles[len(state.placed)] = state.copy()
        if len(state.placed) >= max(sizes):
            break
    return piles


def _check_ms(oracle: StabilityOracle, state: PalletState, rng: np.random.Generator, repeats: int) -> float:
    mask, scenario = HeuristicMask(), state.scenario
    times = []
    while len(times) < repeats:
        box = scenario.box_types[rng.integers(len(scenario.box_types))]
        orientation = int(rng.choice(scenario.orientations))
        feasible = np.argwhere(mask.feasible(state, box, orientation))
        if not len(feasible):
            continue
        x, y = feasible[rng.integers(len(feasible))]
        candidate = state.candidate(box, orientation, int(x), int(y))
        start = time.perf_counter()
        oracle.judge(state, candidate, rng)
        times.append(time.perf_counter() - start)
    return 1e3 * statistics.median(times)


def run(repeats: int | None = None, seed: int = 0) -> tuple[dict, dict]:
    repeats = repeats or 30
    scenario = load_scenario(preset="paper")
    piles = random_stable_piles(scenario, PILE_SIZES, seed)
    variants = {"": StabilityOracle(scenario),
                "_simulate_all": StabilityOracle(scenario, simulate_all=True),
                "_no_early_exit": StabilityOracle(scenario, SettleConfig(early_exit=False)),
                "_naive": StabilityOracle(scenario, SettleConfig(early_exit=False), simulate_all=True)}
    metrics: dict[str, float | None] = {}
    for size in PILE_SIZES:
        for suffix, oracle in variants.items():
            if suffix and size != 20 and size != max(piles):
                continue
            key = f"check_ms_median_{size}_boxes{suffix}"
            metrics[key] = (round(_check_ms(oracle, piles[size], np.random.default_rng(seed + size), repeats), 3)
                            if size in piles else None)
    config = {"preset": "paper", "repeats": repeats, "seed": seed, "cores": 1,
              "largest_pile_reached": max(piles), "timestep": oracle.settle.max_time and 0.002,
              "note": "sizes random stable play did not reach report null"}
    return metrics, config
