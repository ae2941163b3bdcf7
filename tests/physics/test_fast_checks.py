"""The crush rule and the static loads shrink a check's scene without changing its verdicts.

Reference: the load rule simulating every box it frees (`reach="load", static_loads=False`).
"""
import mujoco
import numpy as np
import pytest

from pallet_suite.labelling.labeller import LabelConfig, Labeller
from pallet_suite.pallet import PalletState
from pallet_suite.physics.oracle import CheckScene, StabilityOracle, affected_sets, carried_wrenches, top_loads
from pallet_suite.physics.piles import staggered_pile
from pallet_suite.physics.reach import affected, carried
from pallet_suite.physics.scene import GRAVITY, LID_THICKNESS_M, box_physics
from pallet_suite.physics.world import placed_physics, release_pose
from tests.conftest import HARD6, SOFT4, SOFT6


@pytest.fixture(scope="module")
def pile40(paper):
    return staggered_pile(paper, SOFT4, 40)


def weight(state, index):
    return placed_physics(state, index).mass * GRAVITY


def test_top_loads_are_the_weight_above_and_nan_for_a_pile_not_at_rest(paper):
    oracle, state = StabilityOracle(paper), PalletState(paper)  # the load rule settles what it places
    for _ in range(3):
        assert oracle.place(state, state.candidate(SOFT6, 0, 5, 5)).stable
    loads = top_loads(state)
    phys = box_physics(paper, SOFT6, 0)
    lid = phys.density * 4 * phys.half_size[0] * phys.half_size[1] * LID_THICKNESS_M * GRAVITY
    assert loads[0] == pytest.approx(weight(state, 1) + weight(state, 2) + lid, rel=0.05)
    assert loads[2] == pytest.approx(lid, rel=0.05)
    unsettled = PalletState(paper)
    unsettled.place(SOFT6, 0, 5, 5)
    unsettled.place(SOFT6, 0, 5, 5)
    assert np.isnan(top_loads(unsettled)).all()


def test_the_crush_rule_frees_a_loaded_box_only_if_its_lid_may_give_way(paper, pile40):
    placed = pile40.candidate(SOFT4, 0, 18, 18)  # over the most loaded corner of the pile
    load_free, _ = affected(pile40, placed, "load")
    capacity = np.array([placed_physics(pile40, i).crush_capacity_n for i in range(len(pile40.placed))])
    unloaded, _ = affected(pile40, placed, "crush", np.zeros(len(capacity)))
    at_capacity, _ = affected(pile40, placed, "crush", capacity)
    supporters = pile40.supporters(placed)
    assert set(supporters) <= set(unloaded) < set(load_free)
    assert at_capacity == load_free
    # A heavy box still frees the soft boxes it may crush.
    hard_free, _ = affected_sets(pile40, pile40.candidate(HARD6, 0, 18, 18))
    assert len(hard_free) > len(supporters)


def test_carried_boxes_press_with_their_weight_and_leave_the_verdict(paper, pile40):
    placed = pile40.candidate(SOFT4, 0, 10, 10)
    free, fixed = affected_sets(pile40, placed, reach="load")
    heavy = carried(pile40, placed, free)
    assert heavy and set(heavy) < set(free)
    full = CheckScene(pile40, placed, free, fixed)
    wrenches = carried_wrenches(full, heavy)
    pressed = -sum(w[2] for w in wrenches.values())
    assert 0 < pressed <= sum(weight(pile40, i) for i in heavy)
    reduced = CheckScene(pile40, placed, free, fixed, carried=heavy)
    assert reduced.model.nv < full.model.nv
    for seed in range(3):
        release = release_pose(pile40, placed, np.random.default_rng(seed))
        a, b = full.run(release), reduced.run(release)
        assert a.stable == b.stable and b.drift == pytest.approx(a.drift, abs=0.02)
        assert b.sink == pytest.approx(a.sink, abs=0.02) and b.tilt_deg == pytest.approx(a.tilt_deg, abs=0.5)


def test_a_scene_without_carried_boxes_reruns_bit_identically(paper, pile40):
    placed = pile40.candidate(SOFT4, 0, 3, 3)
    free, fixed = affected_sets(pile40, placed)
    scene = CheckScene(pile40, placed, free, fixed)
    release = release_pose(pile40, placed, np.random.default_rng(1))
    first = scene.run(release)
    mujoco.mj_step(scene.model, scene.data)  # leave the data dirty: run must reset it
    again = scene.run(release)
    assert first.as_dict() == again.as_dict() and np.array_equal(first.settled, again.settled)


def test_fast_checks_label_a_staggered_pile_as_the_reference(paper, pile40):
    cells = np.zeros(pile40.shape[:2], dtype=bool)
    cells[8:14, 8:14] = cells[17:20, 17:20] = True  # inside the pile, and over its most loaded corner
    simulated = LabelConfig(stand_statics=False)  # the reach rules judge every cell, none stands by statics
    fast = Labeller.for_scenario(paper, simulated).label(pile40, SOFT4, 0, cells=cells)
    reference = Labeller(StabilityOracle(paper, reach="load", static_loads=False), simulated).label(
        pile40, SOFT4, 0, cells=cells)
    hard = Labeller.for_scenario(paper, simulated).label(pile40, HARD6, 0, cells=cells)
    hard_reference = Labeller(StabilityOracle(paper, reach="load", static_loads=False), simulated).label(
        pile40, HARD6, 0, cells=cells)
    assert fast.sims == reference.sims > 30
    assert (fast.feasible == reference.feasible).all()
    # The heavy box agrees on every cell but the pile's most loaded corner (17, 17), a partial crush at the
    # threshold: the load rule's stops at 0.42 in, the static loads' constant weights carry it to 0.51 in
    # (0.5 allowed). Static loads may only err strict there, never call feasible what is not.
    assert not (hard.feasible & ~hard_reference.feasible).any()
    assert np.argwhere(hard.feasible != hard_reference.feasible).tolist() in ([], [[17, 17]])
