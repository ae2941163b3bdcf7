"""The statics shortcut: a box whose supporters' lids together cannot carry it is labelled unstable
without simulation, only where nothing beside it could carry it instead, and physics agrees."""
import numpy as np
import pytest

from pallet_suite.boxes import Box
from pallet_suite.errors import PalletError
from pallet_suite.labelling.labeller import LabelConfig, Labeller, cell_rng, shortcuts
from pallet_suite.labelling.states import mid_episode_queries
from pallet_suite.pallet import PalletState
from pallet_suite.physics.oracle import StabilityOracle
from pallet_suite.physics.scene import GRAVITY, box_physics
from tests.conftest import HARD6, SOFT4

HARD4 = Box((6, 6, 4), 5000, 3)
ALL_PHYSICS = LabelConfig(crush_statics=False)


def pile(scenario, *placements):
    """A state built by the oracle (settled poses), from (box, x, y) placements that must hold."""
    state, oracle = PalletState(scenario), StabilityOracle(scenario)
    for box, x, y in placements:
        assert oracle.place(state, state.candidate(box, 0, x, y)).stable
    return state


def test_a_hard_box_on_a_soft_one_is_unstable_by_statics_as_by_physics(quick):
    state = pile(quick, (SOFT4, 0, 0))
    assert box_physics(quick, SOFT4, 0).crush_capacity_n < box_physics(quick, HARD6, 0).mass * GRAVITY
    cuts = shortcuts(state, HARD6, 0)
    assert cuts.crushed[0, 0] and not cuts.to_simulate[0, 0]
    fast = Labeller.for_scenario(quick).label(state, HARD6, 0)
    assert not fast.feasible[0, 0] and not fast.simulated[0, 0] and fast.labelled[0, 0]
    simulated = Labeller.for_scenario(quick, ALL_PHYSICS).label(state, HARD6, 0)
    assert simulated.simulated[0, 0] and not simulated.feasible[0, 0]
    assert fast.sims < simulated.sims and (fast.feasible == simulated.feasible).all()


def test_a_lid_that_holds_the_box_leaves_the_cell_to_physics(quick):
    state = pile(quick, (HARD4, 0, 0))
    assert not shortcuts(state, HARD6, 0).crushed.any()
    assert not shortcuts(pile(quick, (SOFT4, 0, 0)), SOFT4, 0).crushed.any()


def test_a_wall_beside_the_box_leaves_the_cell_to_physics(quick):
    # The 6-high box at x = 6 rises above the 4-high soft one: a heavy box on the soft box could lean
    # on it, so statics cannot say it falls.
    state = pile(quick, (SOFT4, 0, 0), (HARD6, 6, 0))
    cuts = shortcuts(state, HARD6, 0)
    assert not cuts.crushed[0, 0] and cuts.to_simulate[0, 0]
    assert not shortcuts(state, HARD6, 0, crush_statics=False).crushed.any()


def test_physics_says_unstable_on_every_cell_statics_decides_on_paper_random_play(paper):
    oracle, decided = StabilityOracle(paper), 0
    for q in mid_episode_queries(paper, 3, seed=11):
        cuts = shortcuts(q.state, q.box, q.orientation)
        assert not (cuts.crushed & (cuts.floor | cuts.low_support)).any()
        for x, y in np.argwhere(cuts.crushed):
            placed = q.state.candidate(q.box, q.orientation, int(x), int(y))
            assert not oracle.judge(q.state, placed, cell_rng(q.seed, int(x), int(y))).stable, (x, y)
            decided += 1
    assert decided >= 20  # the shortcut was exercised


def test_crush_statics_must_be_a_bool():
    with pytest.raises(PalletError, match="crush_statics"):
        LabelConfig(crush_statics=1)
