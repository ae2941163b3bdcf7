import numpy as np
import pytest

from pallet_suite.errors import PalletError
from pallet_suite.labelling.labeller import LabelConfig, Labeller, shortcuts
from pallet_suite.motion.reach import ArmReach
from pallet_suite.boxes import Box
from pallet_suite.pallet import PalletState
from pallet_suite.physics.oracle import StabilityOracle
from pallet_suite.physics.world import release_pose
from tests.conftest import HARD6, SOFT4, SOFT6

HARD4 = Box((6, 6, 4), 5000, 3)


def pile(scenario, *placements):
    """A state built by the oracle (settled poses), from (box, x, y) placements that must hold."""
    state, oracle = PalletState(scenario), StabilityOracle(scenario)
    for box, x, y in placements:
        assert oracle.place(state, state.candidate(box, 0, x, y)).stable
    return state


@pytest.fixture(scope="module")
def labeller(quick):
    return Labeller.for_scenario(quick)


def test_empty_pallet_is_all_floor_shortcut(quick, labeller):
    state = PalletState(quick)
    result = labeller.label(state, HARD6, 0)
    fits = state.feasible_space(state.extent(HARD6, 0))
    assert result.sims == 0 and not result.simulated.any()
    assert (result.feasible == fits).all()
    assert result.feasible[:7, :7].all() and not result.feasible[7:, :].any()  # 6-wide box on a 12-cell pallet


def test_low_support_cells_are_unstable_without_simulation(quick, labeller):
    state = pile(quick, (SOFT4, 0, 0))
    cuts = shortcuts(state, SOFT6, 0)
    # At x=5 the 6x6 footprint touches the 4-high box on one column of six: 1/6 < 25 %.
    assert cuts.low_support[5, 0] and not cuts.floor[5, 0]
    result = labeller.label(state, SOFT6, 0)
    assert not result.feasible[5, 0] and not result.simulated[5, 0]
    # Without the stand shortcut every cell the paper's shortcuts leave is simulated once.
    every = Labeller.for_scenario(quick, LabelConfig(stand_statics=False)).label(state, SOFT6, 0)
    assert every.sims == int(cuts.to_simulate.sum()) and (every.simulated == cuts.to_simulate).all()


def test_over_height_cells_are_infeasible(quick, labeller):
    state = pile(quick, (SOFT6, 0, 0))
    # 6 + 6 > 10 cells of height: nothing may go on top of the box.
    result = labeller.label(state, HARD6, 0)
    assert not result.feasible[0, 0] and not result.feasible[:6, :6].any()


def test_physics_separates_hard_on_soft_from_soft_on_hard(quick, labeller):
    soft_base, hard_base = pile(quick, (SOFT4, 0, 0)), pile(quick, (HARD4, 0, 0))
    assert not labeller.label(soft_base, HARD4, 0).feasible[0, 0]
    assert labeller.label(hard_base, SOFT4, 0).feasible[0, 0]


@pytest.mark.parametrize("config", [LabelConfig(), LabelConfig(stand_statics=False)])
def test_fast_path_equals_plain_oracle_path(quick, quick_queries, config):
    fast, plain = Labeller.for_scenario(quick, config), Labeller.for_scenario(quick, config, fast=False)
    simulated = 0
    for q in quick_queries:
        a = fast.label(q.state, q.box, q.orientation, q.seed)
        b = plain.label(q.state, q.box, q.orientation, q.seed)
        assert (a.feasible == b.feasible).all() and a.sims == b.sims and (a.simulated == b.simulated).all()
        simulated += a.sims
    assert simulated > 15  # the comparison exercised the physics, not only the shortcuts


def test_labels_are_reproducible_and_independent_of_cell_order(quick, quick_queries, labeller):
    q = max(quick_queries, key=lambda q: shortcuts(q.state, q.box, q.orientation).to_simulate.sum())
    full = labeller.label(q.state, q.box, q.orientation, q.seed)
    again = labeller.label(q.state, q.box, q.orientation, q.seed)
    assert (full.feasible == again.feasible).all()
    half = np.zeros_like(full.simulated)
    half[::2] = True
    part = labeller.label(q.state, q.box, q.orientation, q.seed, cells=half)
    assert (part.feasible[half] == full.feasible[half]).all()
    assert part.sims < full.sims


def test_majority_accepts_at_least_what_all_accepts(quick, quick_queries):
    q = quick_queries[0]
    strict = Labeller.for_scenario(quick, LabelConfig(3, "all")).label(q.state, q.box, q.orientation, q.seed)
    lenient = Labeller.for_scenario(quick, LabelConfig(3, "majority")).label(q.state, q.box, q.orientation, q.seed)
    assert (strict.feasible <= lenient.feasible).all()
    assert strict.sims >= strict.simulated.sum()


@pytest.mark.parametrize("rule,draws,stable,unstable,expected", [
    ("all", 3, 0, 1, False), ("all", 3, 2, 0, None), ("all", 3, 3, 0, True),
    ("majority", 3, 2, 0, True), ("majority", 3, 1, 1, None), ("majority", 3, 0, 2, False),
    ("majority", 4, 2, 2, False), ("majority", 4, 3, 0, True),
])
def test_rule_decides_as_soon_as_the_outcome_is_fixed(rule, draws, stable, unstable, expected):
    assert LabelConfig(draws, rule).decided(stable, unstable) is expected


@pytest.mark.parametrize("draws,rule", [(0, "all"), (1, "any"), (2.5, "all")])
def test_bad_config_is_a_pallet_error(draws, rule):
    with pytest.raises(PalletError):
        LabelConfig(draws, rule)


def test_fast_path_equals_plain_path_on_paper_random_play(paper):
    from pallet_suite.labelling.states import mid_episode_queries

    fast, plain = Labeller.for_scenario(paper), Labeller.for_scenario(paper, fast=False)
    for q in mid_episode_queries(paper, 2, seed=5):
        a = fast.label(q.state, q.box, q.orientation, q.seed)
        b = plain.label(q.state, q.box, q.orientation, q.seed)
        assert a.sims > 0 and (a.feasible == b.feasible).all()


def test_labels_with_an_arm_leave_out_what_it_cannot_reach(real):
    """Beside a 14-cell pillar by the robot the forearm cannot lower a carton everywhere
    (tests/motion/test_reach.py): with the `real` cell's arm the labels keep exactly the stable cells
    the shared reach predicate accepts and say which they dropped; without it, stability alone."""
    state = PalletState(real)
    pillar = state.candidate(Box((12, 12, 14), 300, 3), 0, 0, 0)
    state.add(pillar, release_pose(state, pillar))
    carton = Box((12, 12, 8), 400, 3)
    stable = Labeller.for_scenario(real, LabelConfig(arm_reach=False)).label(state, carton, 0)
    with_arm = Labeller.for_scenario(real).label(state, carton, 0)
    assert not stable.unreachable.any() and stable.feasible[0, 12]
    reach = ArmReach(real)
    expected = stable.feasible.copy()
    for x, y in np.argwhere(stable.feasible):
        expected[x, y] = reach.why_not(state, carton, 0, (int(x), int(y))) is None
    assert (with_arm.feasible == expected).all()
    assert (with_arm.unreachable == (stable.feasible & ~expected)).all()
    assert with_arm.unreachable[0, 12] and with_arm.feasible.any()


def test_arm_reach_must_be_a_bool():
    with pytest.raises(PalletError, match="arm_reach"):
        LabelConfig(arm_reach="yes")
