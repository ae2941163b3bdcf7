"""Per-cell terms of a placement: what the greedy score weighs and what the per-cell policy reads.

For one option (a box in one orientation) every term is an L x W map over the box's minimum
corner, scaled to about [0, 1] (cells where the footprint leaves the pallet hold 0):

  drop, top          drop height and top of the placed box, over the height limit
  gap                empty volume trapped under the box, over the box volume
  contact            share of the box's side faces touching a wall or a neighbouring stack
  corner             (x + y) / (L + W), packing from one corner
  headroom           unusable headroom left above: 0 < H - top < the smallest box still to come
  support            share of the footprint resting on what lies below (1 on the floor)
  on_soft, on_hard   share of the footprint resting on soft / hard box tops
  floor              1 where the box rests on the pallet floor

`StepContext` holds the per-step facts the terms need (boxes still to come, the catalog's split
into hard and soft boxes). What a planner reads about a box is computed from its size, density and
rigidity against `BoxScales`, never looked up by the box: any box that fits the pallet can be read.
"""
from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from functools import cached_property, lru_cache
from typing import Sequence

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from pallet_suite.boxes import Box
from pallet_suite.pallet import PalletState
from pallet_suite.planners.rules import bottom_left

TERMS = ("drop", "top", "gap", "contact", "corner", "headroom", "support", "on_soft", "on_hard", "floor")


@dataclass(frozen=True)
class BoxScales:
    """What a box's properties are read against: the strength (density x rigidity), density, rigidity and
    mass (density x volume, in the scenario's units) that count as 1.

    A planner fixes its scales once, from a reference catalog (`of`: its largest values), and reads every
    box against them, so a box of another catalog is read as the same numbers the planner was built on: a
    trained planner keeps the scales of the catalog it was trained on (that catalog is in its metadata),
    greedy takes those of the catalog it plans.
    """

    strength: float
    density: float
    rigidity: float
    mass: float

    @classmethod
    def of(cls, boxes: Sequence[Box]) -> "BoxScales":
        """The largest strength, density, rigidity and mass among `boxes` (a catalog's box types)."""
        if not boxes:
            raise ValueError("box scales need at least one box")
        return cls(max(b.density * b.rigidity for b in boxes), max(b.density for b in boxes),
                   max(b.rigidity for b in boxes), max(b.density * b.volume for b in boxes))

    def strength_of(self, box: Box) -> float:
        """The box's density x rigidity over the reference's (1 = as strong as the reference's strongest)."""
        return box.density * box.rigidity / self.strength

    def is_hard(self, box: Box) -> bool:
        """Whether the box counts as hard: at least half the reference's strongest strength."""
        return self.strength_of(box) >= 0.5


@dataclass(frozen=True)
class StepContext:
    """Per-step facts: smallest side still to come (cells), share of hard boxes still to come, and
    the rigidity from which a box top counts as hard."""

    smallest_side: float
    hard_left: float
    hard_rigidity: float

    @classmethod
    def of(cls, pallet: PalletState, scales: BoxScales) -> "StepContext":
        """The facts of `pallet`'s scenario at this step, its boxes read against `scales`."""
        scenario = pallet.scenario
        placed = Counter(p.box for p in pallet.placed)
        left = Counter()
        for box, count in scenario.catalog:  # a box listed twice counts twice
            left[box] += count
        left.subtract(placed)
        remaining = [box for box, count in left.items() if count > 0]
        smallest = min((min(b.size) / scenario.resolution for b in remaining), default=0.0)
        hard = {b for b in scenario.box_types if scales.is_hard(b)}
        total_hard = sum(count for box, count in scenario.catalog if box in hard)
        hard_left = sum(left[b] for b in hard) / total_hard if total_hard else 0.0
        rigidity = min((b.rigidity for b in hard), default=np.inf)
        return cls(smallest, hard_left, rigidity)


@dataclass(frozen=True)
class Footprint:
    """How a footprint rests at every corner where it is on the pallet (n x m corners): which of the
    columns under it meet the box's bottom. It depends on the footprint (x-y extent) alone, not on the
    box's height: the greedy terms and the per-cell channels of every option with this footprint read it,
    so it is worked out once per footprint and pallet state."""

    extent: tuple[int, int, int]
    below: np.ndarray     # float64[n, m] drop height of the box's bottom
    touching: np.ndarray  # bool[n, m, lx, ly] columns whose top meets the bottom
    along_x: np.ndarray   # int[n, m, lx] touching columns in each footprint row along x
    along_y: np.ndarray   # int[n, m, ly] touching columns in each footprint column along y

    @classmethod
    def of(cls, pallet: PalletState, extent: tuple[int, int, int], drop: np.ndarray) -> "Footprint":
        """The footprint of `extent` (which must fit on the pallet) over its on-pallet corners."""
        lx, ly, _ = extent
        length, width = pallet.heightmap.shape
        n, m = length - lx + 1, width - ly + 1
        windows = sliding_window_view(pallet.heightmap, (lx, ly))
        below = drop[:n, :m].astype(np.float64)
        touching = windows == below[:, :, None, None]
        along_x = touching.sum(axis=3)
        return cls(extent, below, touching, along_x, touching.sum(axis=2))

    @cached_property
    def count(self) -> np.ndarray:
        """int[n, m]: columns of the footprint meeting the box's bottom."""
        return self.along_x.sum(axis=2)

    def touched_sum(self, column_maps: np.ndarray) -> np.ndarray:
        """float[C, n, m]: each of the C per-column maps (float[C, L, W]) summed over the touching columns."""
        lx, ly, _ = self.extent
        windows = sliding_window_view(column_maps, (lx, ly), axis=(1, 2))
        return np.einsum("cnmij,nmij->cnm", windows, self.touching, optimize=False)


@dataclass(frozen=True)
class FootprintTerms:
    """The terms of one footprint on one pallet state, for any box height: the height-free terms are
    worked out once (`of`), `terms(lz)` adds those that depend on the box's height. Options that share a
    footprint (two box types of the same base, or orientations that only swap the height) share this."""

    pallet: PalletState
    footprint: Footprint
    flat: dict[str, np.ndarray]  # float[n, m] drop, corner, support, on_soft, on_hard, floor
    under: np.ndarray            # int[n, m] summed column heights under the footprint
    sides: np.ndarray            # int[n, m, 2 (lx + ly)] side neighbours' heights over the box's bottom

    @classmethod
    def of(cls, pallet: PalletState, footprint: Footprint, context: StepContext,
           top_rigidity: np.ndarray | None = None) -> "FootprintTerms":
        """The height-free terms of `footprint` on `pallet` (`top_rigidity`: `top_values` of the rigidity
        channel, when the caller has it already)."""
        length, width, height = pallet.shape
        lx, ly, _ = footprint.extent
        n, m = footprint.below.shape
        below, area = footprint.below, lx * ly
        on_soft, on_hard = _support_shares(pallet, footprint, context.hard_rigidity, top_rigidity)
        flat = {"drop": below / height, "corner": bottom_left((length, width))[:n, :m],
                "support": np.where(below == 0, 1.0, footprint.count / area), "on_soft": on_soft,
                "on_hard": on_hard, "floor": (below == 0).astype(np.float64)}
        return cls(pallet, footprint, flat, window_sum(pallet.heightmap, (lx, ly)),
                   _side_heights(pallet.heightmap, (lx, ly), height) - below.astype(np.int64)[:, :, None])

    def terms(self, lz: int, context: StepContext) -> dict[str, np.ndarray]:
        """Every term of `TERMS` as float[n, m] for a box `lz` cells high on this footprint."""
        height = self.pallet.shape[2]
        lx, ly, _ = self.footprint.extent
        below = self.footprint.below
        top = below + lz
        area = lx * ly
        headroom = height - top
        computed = {
            "top": top / height,
            "gap": (below * area - self.under) / (area * lz),
            "contact": np.clip(self.sides, 0, lz).sum(axis=2) / (2 * (lx + ly) * lz),
            "headroom": ((headroom > 0) & (headroom < context.smallest_side)) * headroom / height,
        }
        return {name: self.flat[name] if name in self.flat else computed[name] for name in TERMS}


def window_sum(values: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Sum of `values` (2-D) over every size[0] x size[1] window, from a summed-area table."""
    table = np.zeros((values.shape[0] + 1, values.shape[1] + 1), dtype=np.result_type(values, np.int64))
    table[1:, 1:] = values.cumsum(axis=0).cumsum(axis=1)
    lx, ly = size
    return table[lx:, ly:] - table[:-lx, ly:] - table[lx:, :-ly] + table[:-lx, :-ly]


def window_min(values: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Minimum of `values` (2-D) over every size[0] x size[1] window (one axis at a time, shifted slices)."""
    lx, ly = size
    n, m = values.shape[0] - lx + 1, values.shape[1] - ly + 1
    if n < 1 or m < 1:
        raise ValueError(f"a {lx}x{ly} window does not fit in {values.shape[0]}x{values.shape[1]}")
    rows = values[:n].copy()
    for i in range(1, lx):
        np.minimum(rows, values[i:i + n], out=rows)
    out = rows[:, :m].copy()
    for j in range(1, ly):
        np.minimum(out, rows[:, j:j + m], out=out)
    return out


def cell_terms(pallet: PalletState, extent: tuple[int, int, int], drop: np.ndarray,
               context: StepContext, footprint: Footprint | None = None) -> dict[str, np.ndarray]:
    """Every term of `TERMS` as float[L, W] for a footprint `extent` with drop heights `drop`."""
    length, width, _ = pallet.shape
    lx, ly, lz = extent
    n, m = length - lx + 1, width - ly + 1
    if n <= 0 or m <= 0:
        return {name: np.zeros((length, width)) for name in TERMS}
    terms = FootprintTerms.of(pallet, footprint or Footprint.of(pallet, extent, drop), context).terms(lz, context)
    return {name: pad_corners(value, (length, width)) for name, value in terms.items()}


def pad_corners(values: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """float[L, W] (`shape`): the n x m per-corner `values` at the low corner, 0 where the footprint leaves."""
    out = np.zeros(shape)
    out[:values.shape[0], :values.shape[1]] = values
    return out


def _side_heights(heightmap: np.ndarray, footprint: tuple[int, int], height: int) -> np.ndarray:
    """int[n, m, 2 (lx + ly)]: at each corner where the footprint is on the pallet, the heights of the
    columns along its four sides (low x, high x, low y, high y), a wall beyond the pallet's edge counting
    as 4 x `height` (higher than any box side). The contact term clips them to the box's side, so a
    footprint's neighbours are gathered once for every box height that shares it (one gather instead of
    four sliding windows per option)."""
    padded = np.pad(heightmap, 1, constant_values=height * 4)
    return padded.ravel()[_side_index(*heightmap.shape, *footprint)]


@lru_cache(maxsize=None)
def _side_index(length: int, width: int, lx: int, ly: int) -> np.ndarray:
    """Flat indices into the (L + 2) x (W + 2) padded heightmap of `_side_heights`' columns (a footprint
    at corner (x, y) covers padded rows x + 1 .. x + lx and columns y + 1 .. y + ly)."""
    n, m, row = length - lx + 1, width - ly + 1, width + 2
    x, y = np.arange(n)[:, None, None], np.arange(m)[None, :, None]
    along_y, along_x = np.arange(ly)[None, None, :], np.arange(lx)[None, None, :]
    sides = [x * row + y + 1 + along_y, (x + lx + 1) * row + y + 1 + along_y,
             (x + 1 + along_x) * row + y, (x + 1 + along_x) * row + y + ly + 1]
    index = np.concatenate([np.broadcast_to(side, (n, m, side.shape[2])) for side in sides], axis=2)
    index.setflags(write=False)
    return index


def _support_shares(pallet: PalletState, footprint: Footprint, hard_rigidity: float,
                    top_rigidity: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(soft share, hard share) of the footprint resting on soft / hard box tops, float[n, m] each.

    Counted, not summed: off the floor every column meeting the bottom is a box top, soft or hard, so the
    hard count is the rest of `footprint.count`; on the floor no box top meets it."""
    heightmap = pallet.heightmap
    top_rigidity = top_values(pallet, pallet.voxels[1]) if top_rigidity is None else top_rigidity
    soft_top = (heightmap > 0) & (top_rigidity < hard_rigidity)
    lx, ly, _ = footprint.extent
    touching = footprint.touching.reshape(*footprint.below.shape, lx * ly)  # one contiguous axis: a faster sum
    soft = (touching & sliding_window_view(soft_top, (lx, ly)).reshape(touching.shape)).sum(axis=2)
    hard = np.where(footprint.below > 0, footprint.count - soft, 0)
    return soft / (lx * ly), hard / (lx * ly)


def top_values(pallet: PalletState, voxels: np.ndarray) -> np.ndarray:
    """float[L, W]: the voxel value (density or rigidity) of the top box of each column (0 where empty)."""
    heightmap = pallet.heightmap
    columns = np.indices(heightmap.shape)
    return np.where(heightmap > 0, voxels[columns[0], columns[1], np.clip(heightmap - 1, 0, None)], 0.0)
