"""Physics view of a pallet state: box parameters, top heights and release poses in metres."""
from __future__ import annotations

import numpy as np

from pallet_suite.pallet import POSE_WIDTH, PalletState, PlacedBox
from pallet_suite.physics.scene import GAP_M, SIDE_CLEARANCE_M, BoxPhysics, box_physics
from pallet_suite.scenario import Noise

__all__ = ["POSE_WIDTH", "placed_physics", "top_z", "release_pose", "side_clearance", "limit_to_clearance"]


def placed_physics(state: PalletState, index: int) -> BoxPhysics:
    placed = state.placed[index]
    return box_physics(state.scenario, placed.box, placed.orientation)


def top_z(state: PalletState, index: int) -> float:
    """Height of a placed box's top face (m) in its settled pose."""
    pose = state.poses[index]
    return float(pose[2] + placed_physics(state, index).height + pose[7])


def release_pose(state: PalletState, placed: PlacedBox, rng: np.random.Generator | None = None,
                 noise: Noise | None = None) -> np.ndarray:
    """Pose at which a placed box is let go: centred over its cell, just above what lies below.

    With `rng`, placement noise is added (`noise`, default the scenario's labelling noise): x-y
    offsets and a yaw, always drawn in that order so a seed gives the same noise whatever the pile.
    The error is then limited the way a robot lowering a box into a slot limits it: the box cannot
    be pushed into a neighbour that rises above its bottom face (or past the pallet edge), so the
    offset stops at contact and the yaw is cut to what the clearance left on each side admits (a box
    in a tight slot goes in square). An unstable verdict then means the pile failed, not that the
    contact solver separated two overlapping boxes.
    """
    scenario = state.scenario
    metres = scenario.metres_per_unit
    scale = metres * scenario.resolution
    x = (placed.cell[0] + placed.extent[0] / 2) * scale
    y = (placed.cell[1] + placed.extent[1] / 2) * scale
    z = max((top_z(state, j) for j in state.supporters(placed)), default=0.0) + GAP_M
    yaw = 0.0
    if rng is not None:
        noise = scenario.noise if noise is None else noise
        dx = rng.normal(0.0, noise.xy_std) * metres
        dy = rng.normal(0.0, noise.xy_std) * metres
        yaw = np.deg2rad(rng.normal(0.0, noise.yaw_std_deg))
        dx, dy, yaw = limit_to_clearance(state, placed, dx, dy, yaw)
        x, y = x + dx, y + dy
    return np.array([x, y, z, np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2), 0.0])


def side_clearance(state: PalletState, placed: PlacedBox) -> np.ndarray:
    """Free distance (m) from each side face of `placed` to the nearest obstacle: (-x, +x, -y, +y).

    An obstacle is a column beside the footprint that rises above the box's bottom, or the pallet
    edge; the boxes' own side clearance counts as free.
    """
    heightmap, (x0, y0, z0), (lx, ly, _) = state.heightmap, placed.cell, placed.extent
    cell = state.scenario.metres_per_unit * state.scenario.resolution
    along_x = heightmap[:, y0:y0 + ly].max(axis=1) > z0   # obstacle per column x
    along_y = heightmap[x0:x0 + lx, :].max(axis=0) > z0   # obstacle per row y

    def free_cells(blocked: np.ndarray) -> int:
        hits = np.flatnonzero(blocked)
        return int(hits[0]) if len(hits) else len(blocked)

    cells = (free_cells(along_x[:x0][::-1]), free_cells(along_x[x0 + lx:]),
             free_cells(along_y[:y0][::-1]), free_cells(along_y[y0 + ly:]))
    return np.array(cells, dtype=np.float64) * cell + SIDE_CLEARANCE_M / 2


def limit_to_clearance(state: PalletState, placed: PlacedBox, dx: float, dy: float,
                       yaw: float) -> tuple[float, float, float]:
    """(dx, dy, yaw) cut so the moved and turned footprint stays clear of the neighbours."""
    left, right, front, back = side_clearance(state, placed)
    dx, dy = float(np.clip(dx, -left, right)), float(np.clip(dy, -front, back))
    room_x, room_y = min(left + dx, right - dx), min(front + dy, back - dy)
    phys = box_physics(state.scenario, placed.box, placed.orientation)
    hx, hy = phys.half_size[0], phys.half_size[1]

    def fits(angle: float) -> bool:
        c, s = np.cos(angle), abs(np.sin(angle))
        return hx * (c - 1) + hy * s <= room_x and hy * (c - 1) + hx * s <= room_y

    if fits(yaw):
        return dx, dy, float(yaw)
    low, high = 0.0, abs(float(yaw))
    for _ in range(30):
        mid = (low + high) / 2
        low, high = (mid, high) if fits(mid) else (low, mid)
    return dx, dy, float(np.copysign(low, yaw))
