"""One test per rule of DESIGN.md's physics semantics, with the margins it asks for.

Margins are measured with early exit off (the pile settles for the full simulated second): a
collapse must sink at least twice the sink threshold, a stable stack at most half of it, for
every noise seed.
"""

import numpy as np
import pytest

from pallet_suite.pallet import PalletState
from pallet_suite.physics.oracle import SettleConfig, StabilityOracle, commit
from tests.conftest import HARD6, HARD8, SOFT4, SOFT6

SEEDS = (None, 0, 1, 2)


def stack(scenario, boxes, seed, early_exit=False):
    """Place (box, x, y) in order, committing stable ones; return the last verdict."""
    oracle = StabilityOracle(scenario, SettleConfig(early_exit=early_exit))
    rng = None if seed is None else np.random.default_rng(seed)
    state = PalletState(scenario)
    verdict = None
    for box, x, y in boxes:
        placed = state.candidate(box, 0, x, y)
        verdict = oracle.judge(state, placed, rng)
        assert verdict.stable or (box, x, y) == boxes[-1], f"support for the last box fell first: {verdict}"
        commit(state, placed, verdict)
    return verdict


def assert_stable(paper, boxes):
    for seed in SEEDS:
        verdict = stack(paper, boxes, seed)
        assert verdict.stable, (seed, verdict.as_dict())
        assert verdict.sink <= paper.thresholds.sink / 2, (seed, verdict.sink)
        assert verdict.drift <= paper.thresholds.drift / 2, (seed, verdict.drift)
        assert verdict.tilt_deg <= paper.thresholds.tilt_deg / 2, (seed, verdict.tilt_deg)


def assert_collapses(paper, boxes):
    for seed in SEEDS:
        verdict = stack(paper, boxes, seed)
        assert not verdict.stable and verdict.reason == "sink", (seed, verdict.as_dict())
        assert verdict.sink >= 2 * paper.thresholds.sink, (seed, verdict.sink)


def test_box_on_the_floor_is_stable(paper):
    assert_stable(paper, [(HARD8, 0, 0)])
    assert_stable(paper, [(SOFT4, 19, 19)])


def test_hard_heavy_box_on_soft_box_collapses(paper):
    assert_collapses(paper, [(SOFT6, 5, 5), (HARD6, 5, 5)])


def test_hard_box_shared_by_two_soft_boxes_collapses(paper):
    assert_collapses(paper, [(SOFT6, 0, 0), (SOFT6, 6, 0), (HARD6, 3, 0)])
    assert_collapses(paper, [(SOFT6, 0, 0), (SOFT6, 6, 0), (HARD8, 2, 0)])


@pytest.mark.parametrize("below, above", [(HARD6, SOFT6), (HARD6, HARD8), (SOFT6, SOFT4), (HARD8, HARD6)],
                         ids=["soft-on-hard", "hard-on-hard", "soft-on-soft", "hard-on-hard-8"])
def test_well_supported_pairs_are_stable(paper, below, above):
    assert_stable(paper, [(below, 4, 4), (above, 4, 4)])


def test_centre_of_mass_beyond_the_support_tips(paper):
    for seed in SEEDS:
        verdict = stack(paper, [(HARD6, 0, 0), (HARD6, 4, 0)], seed)  # 2 of 6 columns supported
        assert not verdict.stable and verdict.reason == "tilt", (seed, verdict.as_dict())
        assert verdict.tilt_deg >= 2 * paper.thresholds.tilt_deg


def test_overhang_with_centre_of_mass_inside_holds(paper):
    assert_stable(paper, [(HARD6, 0, 0), (SOFT6, 2, 0)])  # 4 of 6 columns supported


def test_bridge_over_two_supports_of_equal_height_holds(paper):
    assert_stable(paper, [(HARD6, 0, 0), (HARD6, 8, 0), (HARD8, 3, 0)])
    assert_stable(paper, [(SOFT6, 0, 0), (SOFT6, 8, 0), (SOFT6, 4, 0)])


def test_light_soft_tower_compresses_without_collapsing(paper):
    assert_stable(paper, [(SOFT6, 0, 0), (SOFT4, 0, 0), (SOFT4, 0, 0), (SOFT4, 0, 0)])
    assert_stable(paper, [(SOFT6, 0, 0), (SOFT6, 0, 0), (SOFT6, 0, 0)])


def test_early_exit_gives_the_same_verdicts(paper):
    cases = [[(SOFT6, 5, 5), (HARD6, 5, 5)], [(HARD6, 0, 0), (HARD6, 4, 0)], [(HARD6, 4, 4), (SOFT6, 4, 4)]]
    for boxes in cases:
        full, fast = stack(paper, boxes, 0), stack(paper, boxes, 0, early_exit=True)
        assert (full.stable, full.reason) == (fast.stable, fast.reason)
        assert fast.sim_time < full.sim_time


def test_calibration_numbers_regression(paper):
    """Crush depth and settling sinks drift between MuJoCo releases (KNOWN.md): pin them here."""
    oracle = StabilityOracle(paper, SettleConfig(early_exit=False))
    state = PalletState(paper)
    soft = state.candidate(SOFT6, 0, 5, 5)
    commit(state, soft, oracle.judge(state, soft))
    crushed = oracle.judge(state, state.candidate(HARD6, 0, 5, 5))
    lid = -crushed.settled[0, 7] / paper.metres_per_unit
    assert 1.9 <= lid <= 2.5, lid                   # travel 2.0 in, limit overshoot allowed
    assert 1.9 <= crushed.sink <= 2.5, crushed.sink
    held = oracle.judge(state, state.candidate(SOFT6, 0, 5, 5))
    assert 0.02 <= held.sink <= 0.09, held.sink     # soft on soft: ~0.056 in of settling (3.3.7)
    assert -held.settled[0, 7] / paper.metres_per_unit <= 0.01  # the lid itself creeps ~0.002 in/s


def test_seeded_verdicts_are_deterministic(paper):
    a = stack(paper, [(HARD6, 0, 0), (SOFT6, 3, 0)], 7, early_exit=True)
    b = stack(paper, [(HARD6, 0, 0), (SOFT6, 3, 0)], 7, early_exit=True)
    assert a.as_dict() == b.as_dict() and np.array_equal(a.settled, b.settled)


def test_unaffected_boxes_are_not_simulated_and_verdicts_agree(paper):
    from pallet_suite.physics.oracle import affected_sets

    state = PalletState(paper)
    far = StabilityOracle(paper)
    for box, x, y in [(HARD6, 0, 0), (HARD6, 18, 18), (SOFT6, 18, 0), (SOFT6, 0, 0)]:
        placed = state.candidate(box, 0, x, y)
        commit(state, placed, far.judge(state, placed))
    new = state.candidate(HARD6, 0, 18, 0)  # onto the soft box at (18, 0)
    free, fixed = affected_sets(state, new)
    assert free == [2] and fixed == []
    everything = StabilityOracle(paper, simulate_all=True).judge(state, new)
    subset = far.judge(state, new)
    assert len(everything.simulated) == 5 and len(subset.simulated) == 2
    assert (everything.stable, everything.reason) == (subset.stable, subset.reason) == (False, "sink")


def test_loaded_soft_lid_does_not_creep_over_a_long_hold(paper):
    """Arm placements take ~10 s of simulated time: a soft box bearing two light ones must hold."""
    import mujoco

    from pallet_suite.physics.scene import box_body_xml, box_physics, scene_xml

    inch = paper.metres_per_unit
    bodies = [box_body_xml(f"b{i}", box_physics(paper, SOFT6, 0), (0.2, 0.2, (6 * i + 0.05) * inch))
              for i in range(3)]
    model = mujoco.MjModel.from_xml_string(scene_xml(bodies, (0.6, 0.6)))
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data, nstep=int(10 / model.opt.timestep))
    crush = -data.qpos[model.jnt_qposadr[model.joint("b0_crush").id]] / inch
    assert crush < 0.1, crush  # ~0.04 in after 10 s on mujoco 3.3.7
