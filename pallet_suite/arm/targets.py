"""What the Palletize task aims at: the planner that picks a target and the planned pose of a box.

The planned pose is the teleport oracle's release pose lowered by its release gap: where the box
stands once put down, in the pallet frame (bottom centre, quaternion, lid crush).
"""
from __future__ import annotations

import numpy as np

from pallet_suite.pallet import PalletState, PlacedBox
from pallet_suite.physics.scene import GAP_M
from pallet_suite.physics.world import release_pose
from pallet_suite.planners.base import Planner
from pallet_suite.scenario import Scenario

TargetPlanner = Planner


def make_target_planner(planner: str | Planner, scenario: Scenario, seed: int = 0) -> Planner:
    """A Planner as given, or the named one from the planner registry."""
    if isinstance(planner, Planner):
        return planner
    from pallet_suite.planners.registry import make_planner

    return make_planner(planner, scenario, seed=seed)


def planned_pose(pallet: PalletState, placed: PlacedBox) -> np.ndarray:
    """The 8-vector pose `placed` should come to rest at (pallet frame, the oracle's convention)."""
    pose = release_pose(pallet, placed)
    pose[2] -= GAP_M
    return pose
