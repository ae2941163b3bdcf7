"""Pallet states from random play, the distribution the labeller is measured on.

Random play picks a random buffer slot, a random allowed orientation and a random cell among the
heuristic mask's feasible cells (plain random cells end an episode after a box or two), drops the
box through the stability oracle with the scenario's noise and keeps it only if it is stable.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterator

import numpy as np

from pallet_suite.boxes import Box, BoxSequence
from pallet_suite.masks.geometric import HeuristicMask
from pallet_suite.pallet import PalletState
from pallet_suite.physics.oracle import StabilityOracle
from pallet_suite.scenario import Scenario


@dataclass(frozen=True)
class Query:
    """One thing to label: a pallet state, the box to place, its orientation and the noise seed.

    A query recorded in training also says where the policy put the box (`cell`, the centre of a
    sparse label's window; None when unknown) and whether that step ended the episode in failure (`failed`:
    unstable or infeasible; the recording policy keeps every such query however far it thins the others).
    """

    state: PalletState
    box: Box
    orientation: int
    seed: int
    cell: tuple[int, int] | None = None
    failed: bool = False


def random_play(scenario: Scenario, placements: int, rng: np.random.Generator,
                oracle: StabilityOracle | None = None, max_tries: int | None = None) -> tuple[PalletState, BoxSequence]:
    """Play until `placements` boxes stand (or tries run out); return the pile and the box sequence."""
    oracle = oracle or StabilityOracle(scenario)
    mask = HeuristicMask()
    state = PalletState(scenario)
    sequence = BoxSequence(scenario.boxes, scenario.buffer_size, rng)
    tries = max_tries if max_tries is not None else 4 * placements + 10
    while len(state.placed) < placements and tries > 0 and sequence.remaining:
        tries -= 1
        slots = [i for i, b in enumerate(sequence.buffer) if b is not None]
        slot = int(rng.choice(slots))
        box = sequence.buffer[slot]
        orientation = int(rng.choice(scenario.orientations))
        cells = np.argwhere(mask.feasible(state, box, orientation))
        if not len(cells):
            continue
        x, y = cells[rng.integers(len(cells))]
        if oracle.place(state, state.candidate(box, orientation, int(x), int(y)), rng).stable:
            sequence.take(slot)
    return state, sequence


def iter_mid_episode_queries(scenario: Scenario, count: int, seed: int = 0,
                             oracle: StabilityOracle | None = None) -> Iterator[Query]:
    """`count` queries from random play stopped between a quarter and three quarters of the boxes, one at a time.

    The query box is one still in the buffer, in a random allowed orientation. A generator, so a
    caller can show progress: each query costs a random-play episode through the oracle.
    """
    rng = np.random.default_rng(seed)
    oracle = oracle or StabilityOracle(scenario)
    for _ in range(count):
        episode = scenario.drawn(rng)  # with catalog_draw, each pile of a catalog of its own
        total = len(episode.boxes)
        state, sequence = random_play(episode, int(rng.integers(total // 4, 3 * total // 4 + 1)), rng, oracle)
        boxes = [b for b in sequence.buffer if b is not None] or episode.box_types
        yield Query(state, boxes[int(rng.integers(len(boxes)))], int(rng.choice(scenario.orientations)),
                    int(rng.integers(2 ** 31)))


def mid_episode_queries(scenario: Scenario, count: int, seed: int = 0,
                        oracle: StabilityOracle | None = None) -> list[Query]:
    """The list of `iter_mid_episode_queries`."""
    return list(iter_mid_episode_queries(scenario, count, seed, oracle))
