"""Arm-mode stability verdict: the teleport oracle's drift / tilt / sink measure on the arm's pile.

The measure itself is `pallet_suite.physics.oracle.CheckScene._measure`, called on a view of the
robosuite simulation that has the attributes it reads (data, body ids, lid joints, heights,
supporters, thresholds). Every box on the pallet is judged, plus the new one, against its pose
before the placement (the new box against its planned pose).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pallet_suite.pallet import PalletState, PlacedBox
from pallet_suite.physics.oracle import CheckScene, _up_axis
from pallet_suite.physics.scene import box_physics


@dataclass
class _PileView:
    """The attributes `CheckScene._measure` reads, pointing into the arm env's simulation."""

    data: object
    body_ids: np.ndarray
    crush_adr: np.ndarray
    heights: np.ndarray
    support_rows: list[list[int]]
    state: PalletState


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
    view = _PileView(env.sim.data._data, env.box_body_ids[bodies], env.box_crush_adr[bodies], heights,
                     support_rows, pallet)
    ref_top = reference[:, 2] + heights + reference[:, 7]
    ref_up = np.array([_up_axis(q) for q in reference[:, 3:7]])
    drift, tilt, sink, reason = CheckScene._measure(view, reference, ref_top, ref_up,
                                                    pallet.scenario.metres_per_unit)
    return ArmVerdict(reason is None, reason, drift, tilt, sink)
