"""Rebuilding what the learned mask needs (voxels, heightmap, buffer boxes) from an env observation.

The same scaling also turns a planner's state into the policy's input (`encode`).

The env scales its observation (see `pallet_suite.envs.palletize`): voxel density and rigidity by
the catalog's largest values, box sizes by the pallet's largest dimension. Undoing that gives the
raw voxel grid, and the heightmap follows from it (boxes are solid, so a column's height is one
above its highest filled voxel). That is all `Encoding.encode` reads, so the main process can run
the mask for every env from the observations it already has.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from pallet_suite.boxes import Box
from pallet_suite.pallet import PalletState
from pallet_suite.scenario import Scenario


class ObservationCodec:
    """Observation <-> (PalletState with voxels and heightmap, buffer boxes with None for empty slots).

    `reference` is the scenario whose catalog sets the density and rigidity scales (for a trained policy,
    the one it was trained on, so another catalog's boxes are read on the scale it learnt); by default
    `scenario` itself, as the env scales its own observation."""

    def __init__(self, scenario: Scenario, reference: Scenario | None = None) -> None:
        self.scenario = scenario
        types = (reference or scenario).box_types
        self.voxel_scale = np.array([max(b.density for b in types), max(b.rigidity for b in types)],
                                    np.float32)[:, None, None, None]
        size = max(scenario.pallet_size[0], scenario.pallet_size[1], scenario.max_height)
        self.buffer_scale = np.array([size] * 3 + list(self.voxel_scale.ravel()), np.float64)

    def encode(self, state: PalletState, buffer: Sequence[Box | None]) -> dict[str, np.ndarray]:
        """The env's observation of a pallet and buffer (what a planner feeds the policy)."""
        rows = np.zeros((self.scenario.buffer_size, 5), np.float32)
        for i, box in enumerate(buffer):
            if box is not None:
                rows[i] = box.features() / self.buffer_scale
        return {"pallet": (state.voxels / self.voxel_scale).astype(np.float32), "buffer": rows}

    def state(self, pallet: np.ndarray) -> PalletState:
        state = PalletState(self.scenario)
        state.voxels = np.asarray(pallet, np.float32) * self.voxel_scale
        filled = state.voxels[0] > 0
        height = filled.shape[2]
        top = height - np.argmax(filled[:, :, ::-1], axis=2)
        state.heightmap = np.where(filled.any(axis=2), top, 0).astype(np.int32)
        return state

    def buffer(self, rows: np.ndarray) -> list[Box | None]:
        boxes: list[Box | None] = []
        resolution = self.scenario.resolution
        for row in np.asarray(rows, np.float64):
            if not row.any():
                boxes.append(None)
                continue
            raw = row * self.buffer_scale
            size = tuple(float(np.round(s / resolution) * resolution) for s in raw[:3])
            boxes.append(Box(size, float(np.round(raw[3], 3)), float(np.round(raw[4], 4))))
        return boxes
