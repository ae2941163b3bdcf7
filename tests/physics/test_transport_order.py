"""The transport scene lists the boxes in a minimum-degree order (a cheaper Newton factorisation), and every
result still speaks of pile indices: per-box figures, displaced boxes and poses are mapped back."""
from __future__ import annotations

import numpy as np

from pallet_suite.physics.transport import scene_order
from pallet_suite.random_piles import random_grid_pile
from pallet_suite.scenario import load_scenario
from tests.physics.test_transport import HEAVY, LIGHT, pile


def test_a_column_keeps_its_placement_order_and_a_lone_box_goes_last() -> None:
    column = pile(*[(LIGHT, (9, 9), 0)] * 4)
    assert list(scene_order(column.state)) == [0, 1, 2, 3]  # ties: the latest placed is eliminated first
    mixed = pile((HEAVY, (1, 1), 0), *[(LIGHT, (12, 12), 0)] * 4)
    order = scene_order(mixed.state)
    assert sorted(order) == [0, 1, 2, 3, 4] and order[-1] == 0  # the box touching nothing is eliminated first


def test_results_are_reported_by_pile_index_whatever_the_scene_order() -> None:
    test = pile((HEAVY, (1, 1), 0), *[(LIGHT, (12, 12), 0)] * 4)
    assert list(test.order) != list(range(5))
    rested = test.rested_state().poses
    assert np.abs(rested[:, :3] - test.state.poses[:, :3]).max() < 0.01  # each box where the pile put it
    tipped = test.pulse(0.4, "+x")  # the 24-in column of light boxes tips at 0.25 g; the heavy box holds below mu
    assert not tipped.passed and 0 not in tipped.displaced and set(tipped.displaced) <= {1, 2, 3, 4}
    assert tipped.peak_displacement[0] < 0.1 < tipped.peak_displacement[4]
    assert np.abs(tipped.poses[0, :2] - rested[0, :2]).max() < 0.01


def test_the_column_holds_below_its_tipping_point_in_every_direction() -> None:
    """A 24-in column of 6-in light boxes tips near 0.25 g (width over height); below that it must hold in
    each of the four directions (a 3 ms step let its top box creep off at 0.1 g in +x and +y)."""
    column = pile(*[(LIGHT, (9, 9), 0)] * 4)
    for k in (0.1, 0.2):
        result = column.run(k, "both")
        assert result.passed and len(result.directions) == 4, [d.as_dict()["failed"] for d in result.directions]


def test_the_scene_s_new_box_row_holds_a_box_nothing_rests_on() -> None:
    """The scene finds the supporters of every box but its last row among the others, so that row must not
    support anything; on these random piles the minimum degree alone would pick a box another rests on."""
    def overlap(a, b) -> bool:
        return all(a.cell[i] < b.cell[i] + b.extent[i] and b.cell[i] < a.cell[i] + a.extent[i] for i in (0, 1))

    for seed in (14, 22, 37):
        state, _ = random_grid_pile(load_scenario("paper"), 20, np.random.default_rng(seed))
        order = scene_order(state)
        last = state.placed[order[-1]]
        assert sorted(order) == list(range(len(state.placed)))
        assert not any(p.cell[2] == last.top and overlap(p, last) for p in state.placed), seed
