"""Greedy and the learned planner's `--verify` with `transport: {k}` in the scenario: a candidate holds only if
the pile with it still passes the transport test at k (`TransportOracle`, from `decision_oracle`), so their
check passes over a stable candidate that tips the pile."""
from __future__ import annotations

import gymnasium as gym
import numpy as np

from pallet_suite.physics.oracle import StabilityOracle
from pallet_suite.physics.transport import TransportOracle
from pallet_suite.plan import PlanStep
from pallet_suite.planners.base import Placement, PlanningState
from pallet_suite.planners.greedy import GreedyPlanner
from pallet_suite.planners.verify import decision_oracle, verify_candidates
from pallet_suite.simulate import build_state
from pallet_suite.train.agent import AgentConfig, build_policy
from pallet_suite.train.cell_obs import CellObserver
from pallet_suite.train.cell_planner import CellPolicyPlanner
from tests.envs.test_palletize_transport import four_light_boxes
from tests.physics.test_transport import LIGHT

COLUMN_TOP, FLOOR = Placement(0, 0, (9, 9)), Placement(0, 0, (0, 0))


def two_high(k: float | None) -> PlanningState:
    """Two light boxes in a column, 12 in (k-value 0.45 g, with a box beside it too); a third on top makes
    it 18 in (0.35 g)."""
    return PlanningState(build_state(four_light_boxes(k), [PlanStep(LIGHT, (9, 9), 0)] * 2), (LIGHT,))


def test_the_transport_oracle_turns_a_stable_drop_that_tips_the_pile_unstable() -> None:
    state = two_high(0.4).pallet
    oracle, gravity = TransportOracle(state.scenario), StabilityOracle(state.scenario)
    on_top = state.candidate(LIGHT, 0, 9, 9)
    assert gravity.judge(state, on_top).stable
    verdict = oracle.judge(state, on_top, np.random.default_rng(0))
    assert not verdict.stable and verdict.reason == "transport"
    assert oracle.judge(state, state.candidate(LIGHT, 0, 0, 0)).stable
    assert TransportOracle(two_high(0.3).pallet.scenario).judge(state, on_top).stable  # 18 in hold 0.3 g


def test_greedy_checks_transport_only_when_the_scenario_names_it() -> None:
    plain, aware = GreedyPlanner(four_light_boxes(None)), GreedyPlanner(four_light_boxes(0.4))
    assert type(plain.oracle) is StabilityOracle and isinstance(aware.oracle, TransportOracle)
    ranked = [COLUMN_TOP, FLOOR]
    rng = np.random.default_rng(0)
    assert verify_candidates(plain.oracle, two_high(None), ranked, 2, rng) == COLUMN_TOP
    assert verify_candidates(aware.oracle, two_high(0.4), ranked, 2, rng) == FLOOR


class RankedPlanner(CellPolicyPlanner):
    """The learned planner with its policy's ranking given: column top first, then the floor."""

    def ranked(self, state, count, observer=None):
        return [COLUMN_TOP, FLOOR][:count]


def _learned(k: float | None, verify: int) -> RankedPlanner:
    scenario = four_light_boxes(k)
    nvec = [scenario.buffer_size, len(scenario.orientations), *scenario.grid_shape[:2]]
    policy = build_policy(CellObserver(scenario).space, gym.spaces.MultiDiscrete(nvec), AgentConfig())
    return RankedPlanner(policy, scenario, None, verify=verify)


def test_the_learned_planners_verification_checks_transport_as_greedy_does() -> None:
    assert type(decision_oracle(four_light_boxes(None))) is StabilityOracle
    assert isinstance(decision_oracle(four_light_boxes(0.4)), TransportOracle)
    assert _learned(None, verify=2).plan(two_high(None)) == COLUMN_TOP
    assert _learned(0.4, verify=2).plan(two_high(0.4)) == FLOOR
    assert _learned(0.4, verify=0).plan(two_high(0.4)) == COLUMN_TOP  # unverified: the policy's choice stands
