"""Physics view of a pallet state: box parameters, top heights and release poses in metres."""
from __future__ import annotations

import numpy as np

from pallet_suite.pallet import POSE_WIDTH, PalletState, PlacedBox
from pallet_suite.physics.scene import GAP_M, BoxPhysics, box_physics

__all__ = ["POSE_WIDTH", "placed_physics", "top_z", "release_pose"]


def placed_physics(state: PalletState, index: int) -> BoxPhysics:
    placed = state.placed[index]
    return box_physics(state.scenario, placed.box, placed.orientation)


def top_z(state: PalletState, index: int) -> float:
    """Height of a placed box's top face (m) in its settled pose."""
    pose = state.poses[index]
    return float(pose[2] + placed_physics(state, index).height + pose[7])


def release_pose(state: PalletState, placed: PlacedBox, rng: np.random.Generator | None = None) -> np.ndarray:
    """Pose at which a teleported box is let go: centred over its cell, just above what lies below.

    With `rng`, the scenario's placement noise is added: x-y offsets and a yaw, always drawn in
    that order so a seed gives the same noise whatever the pile.
    """
    scenario = state.scenario
    scale = scenario.metres_per_unit * scenario.resolution
    x = (placed.cell[0] + placed.extent[0] / 2) * scale
    y = (placed.cell[1] + placed.extent[1] / 2) * scale
    z = max((top_z(state, j) for j in state.supporters(placed)), default=0.0) + GAP_M
    yaw = 0.0
    if rng is not None:
        noise = scenario.noise
        x += rng.normal(0.0, noise.xy_std) * scenario.metres_per_unit
        y += rng.normal(0.0, noise.xy_std) * scenario.metres_per_unit
        yaw = np.deg2rad(rng.normal(0.0, noise.yaw_std_deg))
    return np.array([x, y, z, np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2), 0.0])
