"""The scene cache, structural body ids and the vectorised measure change no verdict.

tests/physics/data/verdicts_reference.json holds the verdicts of 300 paper-preset placements
(tests/physics/reference_cases.py) from the oracle that compiled a scene per judge and measured
with a per-box Python loop; the support-closure rule reproduces them, affected sets included.
"""
import json

import numpy as np
import pytest

from pallet_suite.physics.oracle import StabilityOracle, affected_sets
from tests.physics.reference_cases import FIXTURE, cases


@pytest.fixture(scope="module")
def reference():
    return json.loads(FIXTURE.read_text())


def test_support_rule_reproduces_the_recorded_verdicts(reference):
    oracle = None
    for (state, placed, rng), expected in zip(cases(), reference, strict=True):
        oracle = oracle or StabilityOracle(state.scenario, reach="support")
        assert list(affected_sets(state, placed, reach="support")) == [expected["free"], expected["fixed"]]
        verdict = oracle.judge(state, placed, rng)
        assert (verdict.stable, verdict.reason) == (expected["stable"], expected["reason"])
        assert verdict.sim_time == pytest.approx(expected["sim_time"], abs=1e-12)
        for name in ("drift", "tilt_deg", "sink"):
            assert getattr(verdict, name) == pytest.approx(expected[name], abs=1e-9), name


def test_a_cached_scene_gives_the_verdict_of_a_fresh_one(paper):
    state, placed, _ = next(c for c in cases() if len(c[0].placed) > 10)
    cached = StabilityOracle(paper)
    rngs = [np.random.default_rng(s) for s in range(3)]
    first = [cached.judge(state, placed, rng).as_dict() for rng in rngs]
    again = [cached.judge(state, placed, np.random.default_rng(s)).as_dict() for s in range(3)]
    fresh = [StabilityOracle(paper).judge(state, placed, np.random.default_rng(s)).as_dict() for s in range(3)]
    assert first == again == fresh and len(cached._scenes) == 1
