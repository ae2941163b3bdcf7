import numpy as np
import pytest

from pallet_suite.errors import PalletError
from pallet_suite.masks.geometric import HeuristicMask
from pallet_suite.pallet import PalletState
from pallet_suite.physics.oracle import StabilityOracle
from pallet_suite.planners.base import PlanningState
from pallet_suite.planners.registry import PLANNERS, make_planner
from pallet_suite.planners.rollout import run_episode


def test_unknown_planner_is_a_pallet_error(paper):
    with pytest.raises(PalletError, match="unknown planner"):
        make_planner("oracle-of-delphi", paper)


@pytest.mark.parametrize("name", list(PLANNERS))
def test_every_planner_plays_a_quick_episode(name, quick):
    stats = run_episode(quick, make_planner(name, quick, seed=1), seed=1)
    assert stats.length >= 1 and stats.end_reason in ("infeasible", "unstable", "success", None)
    assert stats.reward <= stats.utilization + 1e-9  # rewards are placed volume, less empty-slot penalties
    if name != "random":  # planners choosing among filled slots earn exactly their utilisation
        assert stats.reward == pytest.approx(stats.utilization)


def settled(scenario, boxes_at):
    """A pallet built through the oracle, so every box has a settled physics pose."""
    pallet, oracle = PalletState(scenario), StabilityOracle(scenario)
    for box, x, y in boxes_at:
        assert oracle.place(pallet, pallet.candidate(box, 0, x, y)).stable
    return pallet


def test_mask_planners_choose_heuristic_feasible_cells(paper):
    pallet = settled(paper, [(paper.box_types[2], 0, 0)])  # a hard 6x6x6 in the corner
    buffer = tuple(paper.box_types) + (None,)
    state = PlanningState(pallet, buffer)
    mask = HeuristicMask()
    for name in ("dbl", "heightmap-min", "greedy", "random-selection", "random-placement"):
        placement = make_planner(name, paper, seed=0).plan(state)
        box = buffer[placement.slot]
        assert box is not None
        assert mask.feasible(pallet, box, placement.orientation)[placement.cell], name


def test_dbl_fills_the_floor_from_the_corner(paper):
    pallet = PalletState(paper)
    pallet.place(paper.box_types[2], 0, 0, 0)
    placement = make_planner("dbl", paper).plan(PlanningState(pallet, (paper.box_types[2],)))
    assert placement.cell == (0, 6)  # lowest z, then smallest x, then smallest y


def test_heightmap_min_prefers_the_flat_box_lying_down(paper):
    placement = make_planner("heightmap-min", paper).plan(
        PlanningState(PalletState(paper), (paper.box_types[0],)))  # 6x6x4
    assert placement.orientation in (0, 1) and placement.cell == (0, 0)


def test_greedy_does_not_put_a_hard_box_on_a_soft_one(paper):
    soft, hard = paper.box_types[1], paper.box_types[2]
    # A 6-high floor of soft boxes with one hard box at (18, 18): every top is at the same height,
    # so only physics tells the planner that the hard top is the one to use.
    pallet = settled(paper, [(soft, x, y) for x in range(0, 18, 6) for y in range(0, 24, 6)]
                     + [(soft, 18, y) for y in range(0, 18, 6)] + [(hard, 18, 18)])
    placement = make_planner("greedy", paper).plan(PlanningState(pallet, (hard,)))
    assert placement.cell == (18, 18)


def test_random_planner_covers_the_action_space_and_reseeds(paper):
    planner = make_planner("random", paper, seed=3)
    state = PlanningState(PalletState(paper), tuple(paper.box_types) + (None,))
    first = [planner.plan(state) for _ in range(200)]
    planner.reset(3)
    assert [planner.plan(state) for _ in range(200)] == first
    assert {p.slot for p in first} == set(range(5))
    assert {p.orientation for p in first} == set(paper.orientations)
    xs = np.array([p.cell[0] for p in first])
    assert xs.min() == 0 and xs.max() == 24
