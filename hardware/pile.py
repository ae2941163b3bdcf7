"""Does the pile the cell built hold? The stability oracle judges each box where the arm really let it go.

The boxes are judged in placing order, each released at the x-y position and yaw the tool reached
(not the planned ones) just above what it rests on, with the settled poses of the boxes below
carried forward: the same physics that labels plans in simulation, fed with executed placements.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pallet_suite.pallet import PalletState, PlacedBox
from pallet_suite.physics.oracle import StabilityOracle, commit
from pallet_suite.physics.world import release_pose
from pallet_suite.scenario import Scenario


@dataclass(frozen=True)
class Executed:
    """A box as the cell placed it: the planned placement, and the reached top-centre x-y (m, pallet frame) and yaw."""

    placed: PlacedBox
    xy: tuple[float, float]
    yaw: float


def judge_pile(scenario: Scenario, executed: list[Executed]) -> list[dict]:
    """One verdict per box, in placing order: `stable`, `reason` (drift/tilt/sink) and the measured figures."""
    oracle = StabilityOracle(scenario)
    state = PalletState(scenario)
    verdicts = []
    for box in executed:
        release = release_pose(state, box.placed)
        release[:2] = box.xy
        release[3:7] = [np.cos(box.yaw / 2), 0.0, 0.0, np.sin(box.yaw / 2)]
        verdict = oracle.scene(state, box.placed).run(release)
        commit(state, box.placed, verdict)  # what physics says happened is what the next box rests on
        verdicts.append({key: (round(value, 4) if isinstance(value, float) else value)
                         for key, value in verdict.as_dict().items()})
    return verdicts
