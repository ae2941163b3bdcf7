"""Per-cell channels of a placement option: the input of the per-cell policy and of the 2D mask network.

One option (a box in one orientation on the current pallet) becomes float32[CHANNELS, L, W],
indexed by the box's minimum corner like the action and the label. Channels:

  the greedy terms (`pallet_suite.planners.features.TERMS`): drop, top, gap, contact, corner,
    headroom, support, on_soft, on_hard, floor;
  corners         supported footprint corners / 4 (1 on the floor);
  half supports   share of each half of the footprint (low x, high x, low y, high y) resting on
                  what lies below: a box whose centre of mass is past its support tips;
  top rigidity    mean and minimum rigidity of the box tops the footprint rests on, and the
                  smallest rigidity in any column under the footprint (a soft box deep in the
                  stack crushes too), over the reference catalog's largest;
  top density     mean density of those tops;
  the box         strength (density x rigidity over the reference catalog's largest), density,
                  rigidity, mass over the reference's heaviest box, and its extent over (L, W, H);
  the episode     share of the catalog's hard boxes still to come and the pallet's utilisation.

The last two (`CONTEXT_CHANNELS`), `headroom` and `corner` depend on the episode or on
where the pallet's corner is, not on physics: the mask network leaves them out (`MASK_CHANNELS`).

Box properties are read against the `BoxScales` of a reference catalog, the one the encoder is made
for: a trained network keeps the catalog it was trained on as its reference, so the boxes of any other
catalog are read on the scale it learnt (values above 1 where a box is stronger or heavier than any it saw).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from pallet_suite.boxes import Box
from pallet_suite.pallet import PalletState
from pallet_suite.planners.features import (TERMS, BoxScales, Footprint, FootprintTerms, StepContext, top_values,
                                            window_min)
from pallet_suite.scenario import Scenario

EXTRA = ("corners", "support_x_low", "support_x_high", "support_y_low", "support_y_high", "top_rigidity_mean",
         "top_rigidity_min", "column_rigidity_min", "top_density_mean")
BOX = ("strength", "density", "rigidity", "mass", "length", "width", "height")
CONTEXT = ("hard_left", "utilization")
NAMES = TERMS + EXTRA + BOX + CONTEXT
CHANNELS = len(NAMES)
MASK_CHANNELS = tuple(i for i, n in enumerate(NAMES) if n not in CONTEXT + ("headroom", "corner"))


@dataclass(frozen=True)
class EncodingContext:
    """What every option of one pallet state shares: the greedy step context, per-column maps, and what
    `OptionEncoder.encode` has worked out per footprint (filled as options are encoded: the options of
    a buffer share footprints, two box types of one base or orientations that only swap the height)."""

    step: StepContext
    top_rigidity: np.ndarray  # float[L, W] rigidity of each column's top box (0 where empty)
    top_density: np.ndarray   # float[L, W] density of each column's top box (0 where empty)
    column_min: np.ndarray    # float[L, W] smallest rigidity in each column (inf where empty)
    footprints: dict[tuple[int, int], "_FootprintEncoding"] = field(default_factory=dict)


@dataclass(frozen=True)
class _FootprintEncoding:
    """The height-free part of the encoding of one footprint (x-y extent) on one pallet state."""

    drop: np.ndarray                # int[L, W] drop height (-1 where the footprint leaves the pallet)
    terms: FootprintTerms | None    # None where the footprint is larger than the pallet
    extra: np.ndarray | None        # float32[len(EXTRA), n, m] the support detail channels


@dataclass(frozen=True)
class OptionEncoder:
    """Turns (pallet, box, orientation) into the option's channels and its fit map.

    `scenario` is the reference whose catalog sets the box scales (for a trained network, the scenario it
    was trained on); the pallet encoded may be any scenario's, its boxes any that fit it."""

    scenario: Scenario

    def __post_init__(self) -> None:
        object.__setattr__(self, "scales", BoxScales.of(self.scenario.box_types))

    def context(self, pallet: PalletState) -> EncodingContext:
        """The part of the encoding shared by every option on `pallet` (work it out once per state)."""
        rigidity = pallet.voxels[1]
        column_min = np.where(pallet.heightmap > 0, np.where(rigidity > 0, rigidity, np.inf).min(axis=2), np.inf)
        return EncodingContext(StepContext.of(pallet, self.scales), top_values(pallet, rigidity),
                               top_values(pallet, pallet.voxels[0]), column_min)

    def encode(self, pallet: PalletState, box: Box, orientation: int,
               context: EncodingContext | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(float32[CHANNELS, L, W] channels, bool[L, W] cells where the box fits on the pallet)."""
        context = context or self.context(pallet)
        length, width, height = pallet.shape
        extent = pallet.extent(box, orientation)
        lx, ly, lz = extent
        shared = context.footprints.get((lx, ly))
        if shared is None:
            shared = context.footprints[(lx, ly)] = self._footprint(pallet, extent, context)
        fits = (shared.drop >= 0) & (shared.drop + lz <= height)
        out = np.zeros((CHANNELS, length, width), dtype=np.float32)
        if shared.terms is not None:
            n, m = shared.terms.footprint.below.shape
            terms = shared.terms.terms(lz, context.step)
            for i, name in enumerate(TERMS):
                out[i, :n, :m] = terms[name]
            out[len(TERMS):len(TERMS) + len(EXTRA), :n, :m] = shared.extra
        scales = self.scales
        values = (scales.strength_of(box), box.density / scales.density, box.rigidity / scales.rigidity,
                  box.density * box.volume / scales.mass, lx / length, ly / width, lz / height,
                  context.step.hard_left, pallet.utilization)
        for i, value in enumerate(values, start=len(TERMS) + len(EXTRA)):
            out[i] = value
        out[:, ~fits] = 0.0
        return out, fits

    def _footprint(self, pallet: PalletState, extent: tuple[int, int, int],
                   context: EncodingContext) -> _FootprintEncoding:
        """What every option with this footprint shares on `pallet`: drop map, height-free terms, detail."""
        drop = pallet.drop_map(extent)
        if extent[0] > pallet.shape[0] or extent[1] > pallet.shape[1]:
            return _FootprintEncoding(drop, None, None)
        footprint = Footprint.of(pallet, extent, drop)
        return _FootprintEncoding(drop, FootprintTerms.of(pallet, footprint, context.step, context.top_rigidity),
                                  self._support_detail(footprint, context))

    def _support_detail(self, footprint: Footprint, context: EncodingContext) -> np.ndarray:
        """The EXTRA channels over the n x m corners where the footprint is on the pallet."""
        lx, ly, _ = footprint.extent
        touching = footprint.touching
        floor = footprint.below == 0
        hx, hy = max(lx // 2, 1), max(ly // 2, 1)
        along_x, along_y = footprint.along_x, footprint.along_y
        halves = [along_x[:, :, :hx].sum(axis=2) / (hx * ly), along_x[:, :, lx - hx:].sum(axis=2) / (hx * ly),
                  along_y[:, :, :hy].sum(axis=2) / (lx * hy), along_y[:, :, ly - hy:].sum(axis=2) / (lx * hy)]
        corners = (touching[:, :, 0, 0].astype(np.float32) + touching[:, :, 0, -1] + touching[:, :, -1, 0]
                   + touching[:, :, -1, -1]) / 4
        count = np.maximum(footprint.count, 1)
        mean_rig, mean_den = footprint.touched_sum(np.stack([context.top_rigidity, context.top_density])) / count
        tops = np.where(touching, sliding_window_view(context.top_rigidity, (lx, ly)), np.inf)
        min_rig = tops.reshape(*tops.shape[:2], -1).min(axis=2)  # one contiguous axis: the same minimum, faster
        col_min = window_min(context.column_min, (lx, ly))
        rs = self.scales.rigidity
        out = np.stack([np.where(floor, 1.0, corners)]
                       + [np.where(floor, 1.0, h) for h in halves]
                       + [np.where(floor, 1.0, mean_rig / rs), np.where(floor, 1.0, np.minimum(min_rig, rs) / rs),
                          np.where(np.isfinite(col_min), np.minimum(col_min, rs) / rs, 1.0),
                          np.where(floor, 0.0, mean_den / self.scales.density)])
        return out.astype(np.float32)
