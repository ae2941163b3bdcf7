"""The load rule frees what the new box loads appreciably, and judges settled piles as the full closure does."""
import numpy as np

from pallet_suite.labelling.states import random_play
from pallet_suite.masks.geometric import HeuristicMask
from pallet_suite.physics.oracle import StabilityOracle, affected_sets
from pallet_suite.physics.piles import staggered_pile
from tests.conftest import HARD6, SOFT4, SOFT6


def test_on_a_staggered_pile_the_load_frees_a_few_boxes_not_the_closure(paper):
    state = staggered_pile(paper, SOFT4, 32)
    placed = state.candidate(SOFT4, 0, 3, 3)
    support_free, _ = affected_sets(state, placed, reach="support")
    load_free, fixed = affected_sets(state, placed)
    assert len(support_free) >= 16
    assert set(state.supporters(placed)) <= set(load_free) and len(load_free) <= 6
    top = state.supporters(placed)[0]
    assert set(state.supporters(state.placed[top])) <= set(load_free) | set(fixed)  # what they rest on holds them


def test_a_heavy_box_frees_the_soft_tower_under_it(paper):
    oracle = StabilityOracle(paper)
    state = staggered_pile(paper, SOFT6, 0)
    for _ in range(2):
        assert oracle.place(state, state.candidate(SOFT6, 0, 0, 0)).stable
    free, _ = affected_sets(state, state.candidate(HARD6, 0, 0, 0))
    assert free == [0, 1]


def test_settled_piles_get_the_verdicts_of_the_full_closure(paper):
    full, load = StabilityOracle(paper, reach="support"), StabilityOracle(paper)
    rng, checked = np.random.default_rng(7), 0
    for seed in range(3):
        state, _ = random_play(paper, 20, np.random.default_rng(seed), full)
        for k in range(12):
            box = paper.box_types[rng.integers(4)]
            orientation = int(rng.choice(paper.orientations))
            cells = np.argwhere(HeuristicMask().feasible(state, box, orientation)
                                & (state.drop_map(state.extent(box, orientation)) > 0))
            if not len(cells):
                continue
            placed = state.candidate(box, orientation, *map(int, cells[rng.integers(len(cells))]))
            a, b = (oracle.judge(state, placed, np.random.default_rng(k)) for oracle in (full, load))
            assert (a.stable, a.reason) == (b.stable, b.reason), (seed, k, a.as_dict(), b.as_dict())
            checked += 1
    assert checked >= 25
