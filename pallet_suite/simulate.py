"""Run a plan through the stability oracle: the contract behind `pallet simulate`."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pallet_suite.errors import PlacementError, PlanError
from pallet_suite.pallet import PalletState
from pallet_suite.physics.oracle import StabilityOracle, commit
from pallet_suite.physics.world import release_pose
from pallet_suite.plan import PlanStep
from pallet_suite.scenario import Scenario


@dataclass
class SimulationReport:
    """Verdict per placement up to the first unstable one (the pile has collapsed after it)."""

    state: PalletState
    steps: list[dict] = field(default_factory=list)
    first_unstable: int | None = None

    @property
    def stable(self) -> bool:
        return self.first_unstable is None

    def as_dict(self) -> dict:
        return {"stable": self.stable, "first_unstable": self.first_unstable,
                "utilization": round(self.state.utilization, 6), "steps": self.steps}


def _candidate(state: PalletState, step: PlanStep, index: int):
    try:
        return state.candidate(step.box, step.orientation, *step.cell)
    except PlacementError as exc:
        raise PlanError(f"placements[{index}]: {exc}") from None


def simulate_plan(scenario: Scenario, steps: list[PlanStep], noise_seed: int | None = None,
                  oracle: StabilityOracle | None = None) -> SimulationReport:
    """Place the plan's boxes one by one, judging each with physics; stop at the first collapse.

    With `noise_seed`, each release gets the scenario's execution noise from that seed.
    """
    oracle = oracle or StabilityOracle(scenario)
    rng = np.random.default_rng(noise_seed) if noise_seed is not None else None
    report = SimulationReport(PalletState(scenario))
    for index, step in enumerate(steps):
        placed = _candidate(report.state, step, index)
        verdict = oracle.judge(report.state, placed, rng, scenario.execution_noise)
        report.steps.append({"index": index, "stable": verdict.stable,
                             "z": placed.cell[2] * scenario.resolution,
                             "drift": round(verdict.drift, 4), "tilt_deg": round(verdict.tilt_deg, 3),
                             "sink": round(verdict.sink, 4), "reason": verdict.reason})
        if not verdict.stable:
            report.first_unstable = index
            break
        commit(report.state, placed, verdict)
    return report


def build_state(scenario: Scenario, steps: list[PlanStep], physics: bool = True) -> PalletState:
    """The pallet after a plan; with `physics`, every placement is settled by the oracle and must hold."""
    if physics:
        report = simulate_plan(scenario, steps)
        if not report.stable:
            raise PlanError(f"placements[{report.first_unstable}] is unstable, so the pile after the plan "
                            f"does not exist (run `pallet simulate` to see why)")
        return report.state
    state = PalletState(scenario)
    for index, step in enumerate(steps):
        placed = _candidate(state, step, index)
        state.add(placed, release_pose(state, placed))
    return state
