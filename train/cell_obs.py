"""The per-cell policy's observation: the channels of every distinct option in the buffer.

An option is a (buffer slot, orientation) pair. Two slots holding the same box type, or two
orientations giving the same extent, are the same option; only the first (lowest slot, then lowest
orientation index, as `pallet_suite.planners.options` orders them) gets a row, so no probability
is split between identical choices. The observation is

  cells    float32[K, CHANNELS, L, W]  `pallet_suite.cells` channels of each option row
  rows     float32[K]                  the row's action index slot * O + orientation index, -1 unused
  allowed  float32[K, L, W]            1 where the mask allows the cell (within the pallet's geometry)

K is the most distinct options a buffer of this scenario can hold. With the learned mask the env
process fills `allowed` with the geometric fit only, and the main process narrows it with the
network (`pallet_suite.train.online_mask.CellMaskVecEnv`), so no weights live in the env processes.
"""
from __future__ import annotations

from typing import Sequence

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from pallet_suite.boxes import Box
from pallet_suite.cells import CHANNELS, MASK_CHANNELS, OptionEncoder
from pallet_suite.masks.base import MaskProvider
from pallet_suite.masks.cellnet import CellEncoding
from pallet_suite.masks.learned import LearnedMask
from pallet_suite.pallet import PalletState, box_extent
from pallet_suite.scenario import Scenario


def max_options(scenario: Scenario) -> int:
    """The most distinct (box, extent) options a buffer can hold: the N types with the most extents (with a
    catalog drawn every episode, any N boxes: every orientation a distinct extent)."""
    if scenario.catalog_draw is not None:
        return scenario.buffer_size * len(scenario.orientations)
    counts = sorted((len({_extent(scenario, box, o) for o in scenario.orientations}) for box in scenario.box_types),
                    reverse=True)
    return sum(counts[:scenario.buffer_size])


def _extent(scenario: Scenario, box: Box, orientation: int) -> tuple[int, int, int]:
    return box_extent(box, orientation, scenario.resolution)


def option_rows(scenario: Scenario, buffer: Sequence[Box | None]) -> list[tuple[int, int, int, Box]]:
    """(action row, slot, orientation index, box) of every distinct option, in planner order."""
    rows, seen_boxes = [], set()
    count = len(scenario.orientations)
    for slot, box in enumerate(buffer):
        if box is None or box in seen_boxes:
            continue
        seen_boxes.add(box)
        extents = set()
        for index, orientation in enumerate(scenario.orientations):
            extent = _extent(scenario, box, orientation)
            if extent not in extents:
                extents.add(extent)
                rows.append((slot * count + index, slot, index, box))
    return rows


class CellObserver:
    """Builds the per-cell observation of a pallet and buffer, with an optional mask provider.

    `reference` is the scenario whose catalog sets the box scales (`pallet_suite.cells.OptionEncoder`):
    for a trained policy, the one it was trained on; by default `scenario` itself."""

    def __init__(self, scenario: Scenario, mask: MaskProvider | None = None, reference: Scenario | None = None) -> None:
        self.scenario, self.mask = scenario, mask
        self.encoder = OptionEncoder(reference or scenario)
        self.k = max_options(scenario)
        length, width, _ = scenario.grid_shape
        self.space = spaces.Dict({
            "cells": spaces.Box(-np.inf, np.inf, (self.k, CHANNELS, length, width), np.float32),
            "rows": spaces.Box(-1, scenario.buffer_size * len(scenario.orientations), (self.k,), np.float32),
            "allowed": spaces.Box(0.0, 1.0, (self.k, length, width), np.float32),
        })

    def observe(self, pallet: PalletState, buffer: Sequence[Box | None]) -> dict[str, np.ndarray]:
        length, width, _ = self.scenario.grid_shape
        cells = np.zeros((self.k, CHANNELS, length, width), np.float32)
        rows = np.full(self.k, -1.0, np.float32)
        allowed = np.zeros((self.k, length, width), np.float32)
        context = self.encoder.context(pallet)
        options = option_rows(self.scenario, buffer)
        for k, (row, _, index, box) in enumerate(options):
            cells[k], fits = self.encoder.encode(pallet, box, self.scenario.orientations[index], context)
            rows[k], allowed[k] = row, fits
        if self.mask is None or not options:
            return {"cells": cells, "rows": rows, "allowed": allowed}
        if isinstance(self.mask, LearnedMask) and isinstance(self.mask.encoding, CellEncoding):
            # the per-cell mask network reads these very channels: one batched pass, no second encoding
            allowed[:len(options)] *= self.mask.feasible_encoded(cells[:len(options)][:, list(MASK_CHANNELS)])
        else:
            for k, (_, _, index, box) in enumerate(options):
                allowed[k] *= np.asarray(self.mask.feasible(pallet, box, self.scenario.orientations[index]), bool)
        return {"cells": cells, "rows": rows, "allowed": allowed}


class CellObservation(gym.ObservationWrapper):
    """A PalletEnv (possibly wrapped) whose observation is the per-cell one (see the module docstring)."""

    def __init__(self, env: gym.Env, mask: MaskProvider | None) -> None:
        super().__init__(env)
        self.pallet_env = env.unwrapped
        self.observer = CellObserver(self.pallet_env.scenario, mask)
        self.observation_space = self.observer.space

    def observation(self, observation) -> dict[str, np.ndarray]:
        env = self.pallet_env
        return self.observer.observe(env.state, env.sequence.buffer)
