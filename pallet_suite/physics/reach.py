"""Which boxes a stability check simulates: the affected-set rules, numpy over the pile.

Two rules pick the free boxes; both hold the free boxes' close neighbours as fixed walls and leave
the rest of the pile out.

- `support`: every box under the new one, transitively, and every box resting (transitively) on
  those. Exact, but on a staggered pile (each box on four below it) it frees the whole pile, and
  one MuJoCo step of 64 free boxes costs ~40-100 ms.
- `load` (default): the zone of influence of the new load. Each box hands the load it carries to
  its supporters in proportion to the contact area (statics of a box on several supports); a box
  below the new one is free if its share of the new box's weight is at least REACH of its crush
  capacity, because only the crush lid can move a fully supported box, and it gives way at its
  capacity. The new box's own supporters are always free (it may tip them), and so is everything
  resting on a free box, so free boxes carry their exact loads. A box loaded below REACH of its
  capacity stays at its settled pose, a fixed support.
"""
from __future__ import annotations

import numpy as np

from pallet_suite.pallet import PalletState, PlacedBox
from pallet_suite.physics.scene import GRAVITY, box_physics

REACHES = ("load", "support")
REACH = 0.05  # a share of the new weight under this fraction of a box's crush capacity leaves the box fixed


def _boxes(state: PalletState, placed: PlacedBox) -> tuple[np.ndarray, np.ndarray]:
    """(n + 1, 3) minimum cells and extents of the pile's boxes, the new one last."""
    boxes = [*state.placed, placed]
    return np.array([b.cell for b in boxes]).reshape(-1, 3), np.array([b.extent for b in boxes]).reshape(-1, 3)


def _overlaps(cells: np.ndarray, extents: np.ndarray) -> np.ndarray:
    """(m, m, 3) overlap length per axis of every pair of boxes (negative: the gap between them)."""
    low, high = cells[:, None, :], (cells + extents)[:, None, :]
    return np.minimum(high, high.transpose(1, 0, 2)) - np.maximum(low, low.transpose(1, 0, 2))


def support_areas(cells: np.ndarray, extents: np.ndarray) -> np.ndarray:
    """(m, m) contact area (cells^2) where box j's top carries box i's bottom (row i, column j)."""
    overlap = _overlaps(cells, extents)
    touching = (cells + extents)[None, :, 2] == cells[:, None, 2]
    return np.where(touching, np.clip(overlap[:, :, 0], 0, None) * np.clip(overlap[:, :, 1], 0, None), 0)


def _closure_up(carries: np.ndarray, free: np.ndarray) -> np.ndarray:
    """`free` grown by every box resting, transitively, on a free one."""
    while True:
        grown = free | carries[:, free].any(axis=1)
        if (grown == free).all():
            return free
        free = grown


def _closure_down(carries: np.ndarray, below: np.ndarray) -> np.ndarray:
    """`below` grown by every box under one of them, transitively."""
    while True:
        grown = below | carries[below].any(axis=0)
        if (grown == below).all():
            return below
        below = grown


def _hand_down(areas: np.ndarray, weights: np.ndarray, heights: np.ndarray) -> np.ndarray:
    """Newtons each box's top carries when every box hands its weight and load to its supporters
    in proportion to contact area, processed top down."""
    share = areas / np.maximum(areas.sum(axis=1, keepdims=True), 1)
    load = np.zeros(len(weights))
    for i in np.argsort(-heights, kind="stable"):
        load += (weights[i] + load[i]) * share[i]
    return load


def affected(state: PalletState, placed: PlacedBox, reach: str = "load") -> tuple[list[int], list[int]]:
    """(free, fixed) pile indices for judging `placed` under the `reach` rule (see the module doc)."""
    n = len(state.placed)
    cells, extents = _boxes(state, placed)
    areas = support_areas(cells, extents)
    carries = areas[:n, :n] > 0
    supporters = areas[n, :n] > 0
    if reach == "support":
        free = _closure_up(carries, _closure_down(carries, supporters))
    elif reach == "load":
        below = _closure_down(carries, supporters)
        capacity = np.array([box_physics(state.scenario, b.box, b.orientation).crush_capacity_n for b in state.placed])
        weight = np.zeros(n + 1)
        weight[n] = box_physics(state.scenario, placed.box, placed.orientation).mass * GRAVITY
        share = _hand_down(areas, weight, cells[:, 2])[:n]
        loaded = below & (share >= REACH * capacity.reshape(n))
        free = _closure_up(carries, supporters | loaded)
    else:
        raise ValueError(f"reach must be one of {REACHES}, got {reach!r}")
    near = (_overlaps(cells, extents) > -1).all(axis=2)[:n]  # touching or overlapping along every axis
    judged = np.append(free, True)
    fixed = ~free & near[:, judged].any(axis=1)
    return np.flatnonzero(free).tolist(), np.flatnonzero(fixed).tolist()
