"""The stand rule (`pallet_suite.physics.statics`): a box on supports that cannot move, its centre well
inside their contact patches, stands; physics (the oracle's load rule, every box it frees simulated)
agrees on every draw it decides, and it leaves to physics the boxes that could crush, tip or rest on a
pile that is not at rest."""
import numpy as np
import pytest

from pallet_suite.boxes import Box
from pallet_suite.errors import PalletError
from pallet_suite.labelling.labeller import cell_rng, shortcuts
from pallet_suite.labelling.states import mid_episode_queries
from pallet_suite.pallet import PalletState
from pallet_suite.physics.oracle import StabilityOracle, top_loads
from pallet_suite.physics.scene import GRAVITY, SIDE_CLEARANCE_M, box_physics
from pallet_suite.physics.statics import PUSH_M, STAND_MARGIN_M, StandRule, immobile_boxes
from pallet_suite.physics.world import release_pose
from pallet_suite.scenario import load_scenario
from tests.conftest import HARD6, SOFT4

HARD4 = Box((6, 6, 4), 5000, 3)
INCH = 0.0254


def pile(scenario, *placements):
    """A state built by the oracle (settled poses), from (box, x, y) placements that must hold."""
    state, oracle = PalletState(scenario), StabilityOracle(scenario)
    for box, x, y in placements:
        assert oracle.place(state, state.candidate(box, 0, x, y)).stable
    return state


def immobile(state, box, orientation=0):
    return immobile_boxes(state, box_physics(state.scenario, box, orientation).mass * GRAVITY, top_loads(state))


def rule(state, box, orientation=0):
    return StandRule(state, box, orientation, top_loads(state))


def test_a_box_centred_on_a_hard_one_stands_and_physics_agrees(quick):
    state = pile(quick, (HARD4, 0, 0))
    placed = state.candidate(HARD4, 0, 0, 0)
    release = release_pose(state, placed)
    # Centred on an equal box: the hull is the collision footprint, its edges half a box minus the clearance away.
    assert rule(state, HARD4).depth(placed, release) == pytest.approx(3 * INCH - SIDE_CLEARANCE_M / 2, abs=1e-3)
    assert immobile(state, HARD4).all() and rule(state, HARD4).stands(placed, release)
    assert StabilityOracle(quick).judge(state, placed).stable


def test_a_box_over_the_edge_is_left_to_physics(quick):
    # Shifted three cells, the box's centre sits on the edge of the hard box below: statics cannot say.
    state = pile(quick, (HARD4, 0, 0))
    placed = state.candidate(HARD4, 0, 3, 0)
    release = release_pose(state, placed)
    assert abs(rule(state, HARD4).depth(placed, release)) < STAND_MARGIN_M
    assert not rule(state, HARD4).stands(placed, release)


def test_a_lid_that_may_give_way_leaves_the_box_to_physics(quick):
    # A hard box weighs more than half the soft box's crush capacity: the lid may move, so no shortcut,
    # although the centre is well inside the soft box; physics says it crushes it.
    state = pile(quick, (SOFT4, 0, 0))
    assert 2 * box_physics(quick, HARD4, 0).mass * GRAVITY > box_physics(quick, SOFT4, 0).crush_capacity_n
    placed = state.candidate(HARD4, 0, 0, 0)
    release = release_pose(state, placed)
    assert not immobile(state, HARD4).any() and not rule(state, HARD4).stands(placed, release)
    assert not StabilityOracle(quick).judge(state, placed).stable


def test_a_box_stands_on_its_immobile_supporters_alone_beside_a_lid_that_may_give_way(paper):
    # An 8 x 6 hard box across a hard and a soft (but dense) 6 x 6 x 4: with six of its eight cells (and its
    # centre, 2 in inside) on the hard box it stands there whatever the soft lid does; shifted two cells, its
    # centre is over the edge between them and physics must judge it.
    state = pile(paper, (HARD4, 0, 0), (Box((6, 6, 4), 4000, 0.5), 6, 0))
    long_box = Box((8, 6, 6), 5000, 3)
    stand = rule(state, long_box)
    assert stand.immobile.tolist() == [True, False] and stand.lid_only.tolist() == [False, True]
    on_hard, across = state.candidate(long_box, 0, 0, 0), state.candidate(long_box, 0, 2, 0)
    release = release_pose(state, on_hard)
    assert stand.depth(on_hard, release) == pytest.approx(2 * INCH - SIDE_CLEARANCE_M / 2, abs=1e-3)
    assert stand.stands(on_hard, release) and StabilityOracle(paper).judge(state, on_hard).stable
    assert not stand.stands(across, release_pose(state, across))


def test_a_box_many_times_heavier_than_its_supporter_is_left_to_physics(quick):
    # A hard 6 x 6 x 6 two cells off the centre of a hard 6 x 6 x 4, its centre 1 in inside the edge: on a box of
    # its own density it stands; on one 25 times lighter (as strong), MuJoCo's contacts give way at the
    # loaded edge and both tip, so the rule must not decide it.
    for density, heavy_enough in ((5000, True), (200, False)):
        state = pile(quick, (Box((6, 6, 4), density, 3), 0, 0))
        placed = state.candidate(HARD6, 0, 2, 0)
        release = release_pose(state, placed)
        assert rule(state, HARD6).immobile.tolist() == [heavy_enough]
        assert rule(state, HARD6).stands(placed, release) == heavy_enough
        assert StabilityOracle(quick).judge(state, placed).stable == heavy_enough


def test_a_lid_that_gives_way_below_makes_the_column_above_mobile(quick):
    # Two soft boxes: a 25 N box leaves the top lid holding (0 + 2 x 25 N < 58 N) but not the bottom one,
    # which carries the top box too (12 + 2 x 25 N > 58 N), so neither is a support that cannot move.
    state = pile(quick, (SOFT4, 0, 0), (SOFT4, 0, 0))
    medium = Box((6, 6, 4), 1100, 3)
    assert immobile(state, SOFT4).tolist() == [True, True]
    assert immobile(state, medium).tolist() == [False, False]


def test_a_pile_not_at_rest_has_no_immobile_box(quick):
    state = pile(quick, (HARD4, 0, 0))
    loads = np.full(1, np.nan)
    assert not immobile_boxes(state, 1.0, loads).any()


def test_a_tilted_supporter_leaves_the_box_to_physics(quick):
    state = pile(quick, (HARD4, 0, 0))
    angle = np.radians(2.0)
    state.poses[0, 3:7] = [np.cos(angle / 2), np.sin(angle / 2), 0.0, 0.0]
    placed = state.candidate(HARD4, 0, 0, 0)
    assert rule(state, HARD4).depth(placed, release_pose(state, placed)) is None


@pytest.mark.parametrize("preset,seed,maps", [("paper", 27, 2), ("holdout_soft_heavy", 29, 2), ("real", 21, 2)])
def test_physics_says_stable_on_every_draw_the_rule_decides_on_random_play(preset, seed, maps):
    scenario = load_scenario(preset=preset)
    oracle, decided, left = StabilityOracle(scenario), 0, 0
    for q in mid_episode_queries(scenario, maps, seed=seed):
        stand = rule(q.state, q.box, q.orientation)
        for x, y in np.argwhere(shortcuts(q.state, q.box, q.orientation).to_simulate):
            placed = q.state.candidate(q.box, q.orientation, int(x), int(y))
            release = release_pose(q.state, placed, cell_rng(q.seed, int(x), int(y)))
            if stand.stands(placed, release):
                assert oracle.scene(q.state, placed).run(release).stable, (q.seed, x, y)
                decided += 1
            else:
                left += 1
    assert decided >= 40 and left > 0  # the rule was exercised, and it did not decide everything


def test_a_turned_neighbour_reaching_over_the_footprint_leaves_the_box_to_physics(quick):
    # A tall hard box beside the support, turned at its settled pose, reaches past its grid cells into the
    # new box's footprint: the contact solver would push the box, so statics must not decide. Turned 3
    # degrees, it overlaps by under PUSH_M, and the push only eats into the margin.
    state = pile(quick, (HARD4, 0, 0), (HARD6, 6, 0))
    placed = state.candidate(HARD4, 0, 0, 0)
    release = release_pose(state, placed)
    square = rule(state, HARD4).depth(placed, release)
    for degrees, pushed in ((3.0, True), (10.0, False)):
        yaw = np.radians(degrees)
        state.poses[1, 3:7] = [np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]
        depth = rule(state, HARD4).depth(placed, release)
        if pushed:
            assert square - PUSH_M <= depth < square
        else:
            assert depth is None


def test_a_slender_box_is_left_to_physics_where_the_drop_can_tip_it(paper):
    # A general-catalog case (found in review): a 6 x 4 x 10 in box standing on a hard 13 x 7 x 9 in one
    # turned 7.4 degrees, its centre 1.96 in inside the patch, tips in draw 1 of the labels' noise.
    state = pile(paper, (Box((13, 7, 9), 4460.5, 0.83), 0, 0))
    yaw = np.radians(7.4)
    state.poses[0, 3:7] = [np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]
    tall, eight = Box((6, 4, 10), 1566.7, 0.52), Box((6, 4, 8), 1566.7, 0.52)
    placed = state.candidate(tall, 0, 3, 1)
    release = release_pose(state, placed, cell_rng(1, 3, 1))
    assert not StabilityOracle(paper).scene(state, placed).run(release).stable
    assert rule(state, tall).depth(placed, release) > STAND_MARGIN_M  # deep inside, yet it tips
    assert not rule(state, tall).stands(placed, release)
    low = state.candidate(eight, 0, 3, 1)  # twice as tall as its narrower side: not slender
    assert rule(state, eight).stands(low, release_pose(state, low, cell_rng(1, 3, 1)))


def test_a_tilted_neighbour_leaves_the_box_to_physics(quick):
    # Its footprint is read as upright, so how far it reaches over the new box is unknown.
    state = pile(quick, (HARD4, 0, 0), (HARD6, 6, 0))
    placed = state.candidate(HARD4, 0, 0, 0)
    release = release_pose(state, placed)
    assert rule(state, HARD4).depth(placed, release) is not None
    angle = np.radians(2.0)
    state.poses[1, 3:7] = [np.cos(angle / 2), np.sin(angle / 2), 0.0, 0.0]
    assert rule(state, HARD4).depth(placed, release) is None


@pytest.mark.parametrize("preset,seed", [("paper", 31), ("general", 33)])
def test_the_quick_path_of_stands_decides_as_the_depth_does(preset, seed):
    """`stands` stops early where a single patch is deep enough or the hull too shallow; its decision must be
    that of the full `depth` on every draw."""
    scenario, checked = load_scenario(preset=preset), 0
    for q in mid_episode_queries(scenario, 2, seed=seed):
        stand = rule(q.state, q.box, q.orientation)
        for x, y in np.argwhere(shortcuts(q.state, q.box, q.orientation).to_simulate):
            placed = q.state.candidate(q.box, q.orientation, int(x), int(y))
            release = release_pose(q.state, placed, cell_rng(q.seed, int(x), int(y)))
            supporters = q.state.supporters(placed)
            movable = not supporters or not (stand.immobile | stand.lid_only)[supporters].all()
            depth = stand.depth(placed, release)
            full = not (stand.slender or movable) and depth is not None and depth >= STAND_MARGIN_M
            assert stand.stands(placed, release) == full, (q.seed, x, y)
            checked += 1
    assert checked > 50


def test_a_rule_refuses_a_box_it_was_not_built_for(quick):
    state = pile(quick, (HARD4, 0, 0))
    placed = state.candidate(HARD6, 0, 0, 0)
    with pytest.raises(PalletError, match="this stand rule judges"):
        rule(state, HARD4).stands(placed, release_pose(state, placed))
