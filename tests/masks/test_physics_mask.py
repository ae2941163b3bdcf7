import numpy as np

from pallet_suite.labelling.labeller import Labeller
from pallet_suite.labelling.states import mid_episode_queries
from pallet_suite.masks.base import MaskProvider
from pallet_suite.masks.registry import make_mask
from pallet_suite.pallet import PalletState
from pallet_suite.physics.oracle import StabilityOracle
from tests.conftest import HARD6, SOFT4


def test_registry_builds_the_physics_mask_and_it_matches_the_labeller(quick):
    mask = make_mask("physics", quick, seed=4)
    assert isinstance(mask, MaskProvider) and mask.name == "physics"
    q = mid_episode_queries(quick, 1, seed=2)[0]
    expected = Labeller.for_scenario(quick).label(q.state, q.box, q.orientation, 4).feasible
    assert np.array_equal(mask.feasible(q.state, q.box, q.orientation), expected)


def test_physics_mask_rejects_hard_on_soft_that_the_heuristic_accepts(quick):
    state = PalletState(quick)
    assert StabilityOracle(quick).place(state, state.candidate(SOFT4, 0, 0, 0)).stable
    physics = make_mask("physics", quick).feasible(state, HARD6.__class__((6, 6, 4), 5000, 3), 0)
    heuristic = make_mask("heuristic", quick).feasible(state, HARD6.__class__((6, 6, 4), 5000, 3), 0)
    assert heuristic[0, 0] and not physics[0, 0]  # the paper's point: the heuristic ignores rigidity
    batch = make_mask("physics", quick).feasible_batch([(state, SOFT4, 0), (state, SOFT4, 1)])
    assert batch.shape == (2, 12, 12) and batch.dtype == bool
