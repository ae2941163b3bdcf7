import numpy as np

from pallet_suite.envs.projection import nearest_feasible


def test_feasible_cell_is_kept():
    mask = np.zeros((5, 5), bool)
    mask[2, 3] = True
    assert nearest_feasible(mask, (2, 3), np.random.default_rng(0)) == (2, 3)


def test_moves_to_nearest_and_none_when_empty():
    mask = np.zeros((6, 6), bool)
    mask[0, 0] = mask[5, 5] = True
    assert nearest_feasible(mask, (4, 4), np.random.default_rng(0)) == (5, 5)
    assert nearest_feasible(np.zeros((3, 3), bool), (1, 1), np.random.default_rng(0)) is None


def test_ties_are_broken_by_the_rng_and_reproducibly():
    mask = np.zeros((5, 5), bool)
    mask[1, 2] = mask[3, 2] = mask[2, 1] = mask[2, 3] = True
    picks = {nearest_feasible(mask, (2, 2), np.random.default_rng(s)) for s in range(40)}
    assert picks == {(1, 2), (3, 2), (2, 1), (2, 3)}
    again = [nearest_feasible(mask, (2, 2), np.random.default_rng(7)) for _ in range(3)]
    assert len(set(again)) == 1
