"""The pallet as the planner sees it: a 2-channel voxel grid (density, rigidity) and a heightmap.

Everything is in grid cells. `cell` is the grid index of a box's minimum corner after rotation;
the box drops to rest on the highest voxel under its footprint.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from pallet_suite.boxes import Box
from pallet_suite.errors import PlacementError
from pallet_suite.scenario import Scenario

# Pose row: bottom-centre position (m), quaternion (w, x, y, z), lid crush (m, <= 0).
POSE_WIDTH = 8


@dataclass(frozen=True)
class PlacedBox:
    """A box on the pallet: its type, orientation, minimum-corner cell and extent in cells."""

    box: Box
    orientation: int
    cell: tuple[int, int, int]
    extent: tuple[int, int, int]

    @property
    def top(self) -> int:
        return self.cell[2] + self.extent[2]


def box_extent(box: Box, orientation: int, resolution: float) -> tuple[int, int, int]:
    """Cells a box covers along x, y, z in `orientation`."""
    return tuple(max(1, int(round(s / resolution))) for s in box.oriented_size(orientation))


class PalletState:
    """Occupancy, material and height of the pallet after a sequence of placements."""

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.shape = scenario.grid_shape
        length, width, height = self.shape
        self.voxels = np.zeros((2, length, width, height), dtype=np.float32)
        self.heightmap = np.zeros((length, width), dtype=np.int32)
        self.placed: list[PlacedBox] = []
        # Settled physics pose of each placed box (see pallet_suite.physics.world.POSE_WIDTH).
        self.poses = np.zeros((0, POSE_WIDTH))

    def copy(self) -> "PalletState":
        other = PalletState.__new__(PalletState)
        other.scenario, other.shape = self.scenario, self.shape
        other.voxels, other.heightmap = self.voxels.copy(), self.heightmap.copy()
        other.placed = list(self.placed)
        other.poses = self.poses.copy()
        return other

    # ---- single placements -------------------------------------------------------------
    def extent(self, box: Box, orientation: int) -> tuple[int, int, int]:
        return box_extent(box, orientation, self.scenario.resolution)

    def in_bounds(self, x: int, y: int, extent: tuple[int, int, int]) -> bool:
        return 0 <= x and 0 <= y and x + extent[0] <= self.shape[0] and y + extent[1] <= self.shape[1]

    def drop_z(self, x: int, y: int, extent: tuple[int, int, int]) -> int:
        """Height (cells) at which a box with this footprint comes to rest."""
        return int(self.heightmap[x:x + extent[0], y:y + extent[1]].max())

    def fits(self, box: Box, orientation: int, x: int, y: int) -> bool:
        """Inside the pallet and under the height limit once dropped."""
        extent = self.extent(box, orientation)
        return self.in_bounds(x, y, extent) and self.drop_z(x, y, extent) + extent[2] <= self.shape[2]

    def support(self, x: int, y: int, extent: tuple[int, int, int]) -> tuple[float, int]:
        """Zhao et al.'s support ratio (bottom cells touching support) and supported corner count."""
        patch = self.heightmap[x:x + extent[0], y:y + extent[1]]
        z = patch.max()
        if z == 0:
            return 1.0, 4
        touching = patch == z
        corners = int(touching[0, 0]) + int(touching[0, -1]) + int(touching[-1, 0]) + int(touching[-1, -1])
        return float(touching.mean()), corners

    def candidate(self, box: Box, orientation: int, x: int, y: int) -> PlacedBox:
        """Where the box would rest if dropped at cell (x, y); PlacementError if off the pallet or too tall."""
        extent = self.extent(box, orientation)
        if not self.in_bounds(x, y, extent):
            raise PlacementError(f"cell ({x}, {y}) puts a {extent[0]}x{extent[1]} footprint off the "
                                 f"{self.shape[0]}x{self.shape[1]} pallet")
        z = self.drop_z(x, y, extent)
        if z + extent[2] > self.shape[2]:
            raise PlacementError(f"box at cell ({x}, {y}) would reach {z + extent[2]} cells, over the "
                                 f"height limit of {self.shape[2]}")
        return PlacedBox(box, orientation, (x, y, z), extent)

    def add(self, placed: PlacedBox, pose: np.ndarray | None = None) -> None:
        """Put a candidate on the pallet with its settled physics pose (its nominal pose if not simulated)."""
        x, y, z = placed.cell
        region = (slice(x, x + placed.extent[0]), slice(y, y + placed.extent[1]), slice(z, z + placed.extent[2]))
        self.voxels[0][region] = placed.box.density
        self.voxels[1][region] = placed.box.rigidity
        self.heightmap[x:x + placed.extent[0], y:y + placed.extent[1]] = placed.top
        self.placed.append(placed)
        if pose is None:  # not simulated: resting centred on its cell, upright, uncrushed
            metres = self.scenario.metres_per_unit * self.scenario.resolution
            row = np.zeros(POSE_WIDTH)
            row[:4] = [(x + placed.extent[0] / 2) * metres, (y + placed.extent[1] / 2) * metres, z * metres, 1.0]
        else:
            row = np.asarray(pose, dtype=np.float64)
        self.poses = np.vstack([self.poses, row[None, :]])

    def place(self, box: Box, orientation: int, x: int, y: int) -> PlacedBox:
        """Drop the box at cell (x, y) without physics (grid bookkeeping only)."""
        placed = self.candidate(box, orientation, x, y)
        self.add(placed)
        return placed

    def supporters(self, placed: PlacedBox) -> list[int]:
        """Indices of placed boxes whose top touches the bottom of `placed` under its footprint."""
        x, y, z = placed.cell
        lx, ly, _ = placed.extent
        return [j for j, o in enumerate(self.placed)
                if o.top == z and o.cell[0] < x + lx and x < o.cell[0] + o.extent[0]
                and o.cell[1] < y + ly and y < o.cell[1] + o.extent[1]]

    # ---- whole-grid maps (for masks) ----------------------------------------------------
    def drop_map(self, extent: tuple[int, int, int]) -> np.ndarray:
        """Drop height for every cell as an L x W int array; -1 where the footprint leaves the pallet."""
        out = np.full(self.shape[:2], -1, dtype=np.int32)
        if extent[0] > self.shape[0] or extent[1] > self.shape[1]:
            return out
        rows = sliding_window_view(self.heightmap, extent[0], axis=0).max(axis=-1)  # one axis at a time: exact
        windows = sliding_window_view(rows, extent[1], axis=1).max(axis=-1)
        out[:windows.shape[0], :windows.shape[1]] = windows
        return out

    def feasible_space(self, extent: tuple[int, int, int]) -> np.ndarray:
        """L x W bool: the box is on the pallet and under the height limit (the `none` mask)."""
        drop = self.drop_map(extent)
        return (drop >= 0) & (drop + extent[2] <= self.shape[2])

    def support_maps(self, extent: tuple[int, int, int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(drop height, support ratio, supported corners) for every cell; off-pallet cells get -1/0/0."""
        drop = self.drop_map(extent)
        ratio = np.zeros(self.shape[:2], dtype=np.float32)
        corners = np.zeros(self.shape[:2], dtype=np.int32)
        valid = drop >= 0
        if not valid.any():
            return drop, ratio, corners
        lx, ly = extent[:2]
        windows = sliding_window_view(self.heightmap, (lx, ly))
        n, m = windows.shape[:2]
        level = drop[:n, :m][:, :, None, None]
        touching = windows == level
        floor = drop[:n, :m] == 0
        ratio[:n, :m] = np.where(floor, 1.0, touching.mean(axis=(2, 3)))
        count = (touching[:, :, 0, 0].astype(np.int32) + touching[:, :, 0, -1] + touching[:, :, -1, 0]
                 + touching[:, :, -1, -1])
        corners[:n, :m] = np.where(floor, 4, count)
        return drop, ratio, corners

    # ---- summaries ---------------------------------------------------------------------
    @property
    def utilization(self) -> float:
        """Placed box volume over the pallet's volume up to the height limit."""
        return sum(p.box.volume for p in self.placed) / self.scenario.pallet_volume

    def occupancy(self) -> np.ndarray:
        return self.voxels[0] > 0
