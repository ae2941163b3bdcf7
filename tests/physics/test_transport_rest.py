"""The transport test's rest: begun under a pyramidal friction cone (cheap steps), finished under the scene's
elliptic one, it leaves a pile at rest under the pulses' physics, within a millimetre of the rest under the
elliptic cone alone, and these piles keep the k-values that rest gives them (`pallet_suite.physics.transport`,
module docstring: on other piles a verdict at k = mu can change, as it does when the pile moves by 0.5 mm)."""
from __future__ import annotations

import mujoco
import numpy as np
import pytest

from pallet_suite.benchmarks.physics import random_stable_piles
from pallet_suite.errors import PalletError
from pallet_suite.physics.transport import PRE_SETTLE_CONE, TransportTest
from pallet_suite.scenario import load_scenario

ELLIPTIC = mujoco.mjtCone.mjCONE_ELLIPTIC
PAPER = load_scenario(preset="paper")
SEEDS = (1, 4)  # seeded random stable plays that reach 20 boxes; both piles pass 0.5 g with a k-value of 0.5 in x


@pytest.fixture(scope="module")
def piles():
    return [random_stable_piles(PAPER, (20,), seed)[20] for seed in SEEDS]


def rested_under(state, cone: int) -> TransportTest:
    """A TransportTest of `state` whose pulses start from a rest under `cone` alone (the elliptic cone: how the
    test rested a pile before the pyramid; the pyramid: the rest without its elliptic finish)."""
    test = TransportTest(state)
    assert test._rest_under((cone,)) is None
    test.scene.model.opt.cone = ELLIPTIC
    test.rested = test._poses()
    return test


def drift_at_rest(test: TransportTest) -> float:
    """The largest x-y drift (scenario units) of any box in 0.2 s of gravity alone from the test's rested pile."""
    test._start(test.rested)
    measure, peak = test._measure(test.rested), 0.0
    for _ in range(20):
        mujoco.mj_step(test.scene.model, test.scene.data, nstep=5)
        peak = max(peak, float(measure.per_box(test.scene.data)[0].max()))
    return peak


def test_the_pulses_run_under_the_elliptic_cone_from_a_pile_at_rest_under_it(piles):
    assert PRE_SETTLE_CONE != ELLIPTIC
    for state in piles:
        test = TransportTest(state)
        assert test.scene.model.opt.cone == ELLIPTIC
        # Settled once (under the pyramid alone) the same piles still drift 0.002-0.003 in under the elliptic
        # cone; the elliptic finish brings that to 0.0002-0.0003 in.
        assert drift_at_rest(test) < 0.001
        assert drift_at_rest(rested_under(state, PRE_SETTLE_CONE)) > 0.001


def test_the_two_cone_rest_gives_the_k_values_of_the_elliptic_rest(piles):
    for state in piles:
        fast, elliptic = TransportTest(state), rested_under(state, ELLIPTIC)
        assert fast.k_value("x")[0] == elliptic.k_value("x")[0] == 0.5
        assert np.abs(fast.rested[:, :3] - elliptic.rested[:, :3]).max() < 0.001  # metres


def test_a_pile_that_does_not_stand_freed_is_refused():
    """Seed 5 strands a 10-box pile that falls apart with every box free, under either rest."""
    state = random_stable_piles(PAPER, (10,), 5)[10]
    with pytest.raises(PalletError, match="does not stand"):
        TransportTest(state)


def test_a_pile_the_two_cone_rest_tips_is_rested_under_the_elliptic_cone_alone():
    """Seed 7's 10-box pile drifts past the oracle's limit under the two-cone rest but stands under the
    elliptic one: the test falls back to that rest (whose verdict it is) instead of refusing the pile."""
    state = random_stable_piles(PAPER, (10,), 7)[10]
    test = TransportTest(state)  # built: the fallback rested it
    assert test._rest_under((PRE_SETTLE_CONE, ELLIPTIC)) == "drift"
    assert test._rest_under((ELLIPTIC,)) is None
    assert test.scene.model.opt.cone == ELLIPTIC
