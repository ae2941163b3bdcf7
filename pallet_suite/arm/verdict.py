"""Arm-mode stability verdict: the teleport oracle's drift / tilt / sink measure on the arm's pile.

The measure itself is the oracle's `PileMeasure`, pointed at the robosuite simulation's bodies
and lid joints. Every box on the pallet is judged, plus the new one, against its pose
before the placement (the new box against its planned pose).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pallet_suite.pallet import PlacedBox
from pallet_suite.physics.oracle import PileMeasure
from pallet_suite.physics.scene import box_physics


@dataclass(frozen=True)
class ArmVerdict:
    """Arm-mode judgement; distances in scenario units, tilt in degrees."""

    stable: bool
    reason: str | None
    drift: float
    tilt_deg: float
    sink: float

    def as_dict(self) -> dict:
        return {"stable": self.stable, "reason": self.reason, "drift": self.drift, "tilt_deg": self.tilt_deg,
                "sink": self.sink}


def reference_poses(env, planned: np.ndarray) -> np.ndarray:
    """World-frame reference rows (pos, quat, crush): the pile before the placement, then the plan."""
    rows = np.vstack([env.pallet.poses, planned[None, :]]).copy()
    rows[:, :3] += env.pallet_origin
    return rows


def judge_arm(env, placed: PlacedBox, body: int, reference: np.ndarray) -> ArmVerdict:
    """Measure the arm env's pile (pile boxes + `body`) against `reference` with the oracle's thresholds."""
    pallet = env.pallet
    bodies = list(env.pallet_bodies) + [body]
    heights = np.array([box_physics(pallet.scenario, p.box, p.orientation).height
                        for p in [*pallet.placed, placed]])
    support_rows = [pallet.supporters(p) for p in pallet.placed] + [pallet.supporters(placed)]
    measure = PileMeasure(env.box_body_ids[bodies], env.box_crush_adr[bodies], heights, support_rows,
                          pallet.scenario, reference)
    drift, tilt, sink, reason = measure(env.sim.data._data)
    return ArmVerdict(reason is None, reason, drift, tilt, sink)
