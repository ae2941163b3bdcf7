"""Masks from geometry alone: `none` (on the pallet, under the height limit) and Zhao et al.'s heuristic."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pallet_suite.boxes import Box
from pallet_suite.masks.base import MaskProvider
from pallet_suite.pallet import PalletState


class NoMask(MaskProvider):
    """Only excludes cells where the box would leave the pallet or pass the height limit."""

    name = "none"

    def feasible(self, state: PalletState, box: Box, orientation: int) -> np.ndarray:
        return state.feasible_space(state.extent(box, orientation))


@dataclass(frozen=True)
class HeuristicRule:
    """Stable if support > r4 with 4 corners, > r3 with >= 3 corners, or > r_any (Zhao et al. 2021)."""

    ratio_four_corners: float = 0.6
    ratio_three_corners: float = 0.8
    ratio_any: float = 0.95


class HeuristicMask(MaskProvider):
    """Zhao et al.'s support-ratio and corner rule; blind to density and rigidity by design."""

    name = "heuristic"

    def __init__(self, rule: HeuristicRule = HeuristicRule()) -> None:
        self.rule = rule

    def feasible(self, state: PalletState, box: Box, orientation: int) -> np.ndarray:
        extent = state.extent(box, orientation)
        drop, ratio, corners = state.support_maps(extent)
        rule = self.rule
        supported = (((ratio > rule.ratio_four_corners) & (corners == 4))
                     | ((ratio > rule.ratio_three_corners) & (corners >= 3))
                     | (ratio > rule.ratio_any))
        return supported & (drop >= 0) & (drop + extent[2] <= state.shape[2])
