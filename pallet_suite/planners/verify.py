"""Decision-time verification: drop the best few candidates in the stability oracle and keep one that holds.

Shared by the greedy planner and the learned planner's `--verify K`, so both spend simulations the
same way: each candidate, best first, is dropped `samples` times with the scenario's labelling
noise (the planner's own seeded draws); the first that stays well inside the thresholds (half of
each) in every sample wins; failing that the first that is stable in every sample; failing that
the best-ranked one (`verify_candidates`) or none (`first_holding`). Both judge with the same oracle
(`decision_oracle`): with a scenario that names a transport test, a candidate holds only if the pile with
it also passes that test.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from pallet_suite.physics.oracle import StabilityOracle
from pallet_suite.physics.transport import TransportOracle
from pallet_suite.planners.base import Placement, PlanningState
from pallet_suite.scenario import Scenario


def decision_oracle(scenario: Scenario) -> StabilityOracle:
    """The oracle a planner checks its candidates with: gravity alone, or, when the scenario names a
    transport test (`transport: {k: ...}`), gravity and that test at k on the pile dropped exactly
    (`TransportOracle`), so a planner prefers candidates that keep the pile transport-safe (when none does,
    `verify_candidates` still plays the best-ranked one, and the episode may end transport-unsafe)."""
    return StabilityOracle(scenario) if scenario.transport_k is None else TransportOracle(scenario)


def verify_candidates(oracle: StabilityOracle, state: PlanningState, ranked: Sequence[Placement], samples: int,
                      rng: np.random.Generator) -> Placement:
    """The chosen placement among `ranked` (best first, at least one)."""
    return first_holding(oracle, state, ranked, samples, rng) or ranked[0]


def first_holding(oracle: StabilityOracle, state: PlanningState, ranked: Sequence[Placement], samples: int,
                  rng: np.random.Generator) -> Placement | None:
    """The first of `ranked` well inside the thresholds in every sample, else the first stable in every
    sample, else None."""
    pallet, limits = state.pallet, oracle.scenario.thresholds
    first_stable = None
    for placement in ranked:
        candidate = pallet.candidate(state.buffer[placement.slot], placement.orientation, *placement.cell)
        verdicts = [oracle.judge(pallet, candidate, rng) for _ in range(samples)]
        if not all(v.stable for v in verdicts):
            continue
        if all(v.drift < limits.drift / 2 and v.tilt_deg < limits.tilt_deg / 2 and v.sink < limits.sink / 2
               for v in verdicts):
            return placement
        first_stable = first_stable or placement
    return first_stable
