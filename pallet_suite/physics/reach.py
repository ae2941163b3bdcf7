"""Which boxes a stability check simulates: the affected-set rules, numpy over the pile.

Three rules pick the free boxes; all hold the free boxes' close neighbours as fixed walls and leave
the rest of the pile out.

- `support`: every box under the new one, transitively, and every box resting (transitively) on
  those. Exact, but on a staggered pile (each box on four below it) it frees the whole pile, and
  one MuJoCo step of 64 free boxes costs ~40-100 ms.
- `load` (the oracle's default): the zone of influence of the new load. Each box hands the load it
  carries to its supporters in proportion to the contact area (statics of a box on several supports); a box
  below the new one is free if its share of the new box's weight is at least REACH of its crush
  capacity, because only the crush lid can move a fully supported box, and it gives way at its
  capacity. The new box's own supporters are always free (it may tip them), and so is everything
  resting on a free box, so free boxes carry their exact loads. A box loaded below REACH of its
  capacity stays at its settled pose, a fixed support.
- `crush` (the labeller's): `load`, freeing a loaded box only if it may move: its lid may give way (its
  dead load plus IMPACT times the new box's whole weight reaches its crush capacity) or its bottom
  is not fully supported. The dead load is what its top's contacts carry in the settled pile
  (`top_load`, measured by the oracle: the area share misjudges how a box on several supports
  spreads its weight, by up to half a soft box's capacity on the bench piles); for a pile that is
  not at rest (NaN loads: boxes put down without settling, whose contacts carry nothing) it is the
  weights above handed down by contact area. A fully supported box whose lid holds (dry friction)
  stays where it is, with everything under it, so it is a fixed support. On a 64-box staggered pile
  of soft boxes only the most loaded bottom boxes and those overhanging the pile's edge qualify.
  The rule judges piles; it does not build them (see `oracle.top_loads`).

Under the load and crush rules most free boxes are free only because they rest on a loaded box;
they are not loaded appreciably themselves, carry no box the check needs, and do not touch the new
box. Such a box only presses on the boxes under it with its dead weight, so `carried` names them and
the oracle can replace each by that pressure (the contact wrench it applies at the settled pile,
held constant) instead of simulating it. Simulated boxes per check on a 64-box staggered pile
(mean / max): load 19.5 / 33, load with static loads 13.7 / 23, crush 8.4 / 26, crush with static
loads 6.6 / 17.

`crushed_cells` goes one step further for a label map: where the supporters' lids together cannot
carry the new box, statics says it falls, and no check is needed at all.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from pallet_suite.boxes import Box
from pallet_suite.pallet import PalletState, PlacedBox
from pallet_suite.physics.scene import GRAVITY, box_physics
from pallet_suite.scenario import Scenario

REACHES = ("load", "crush", "support")
REACH = 0.05  # a share of the new weight under this fraction of a box's crush capacity leaves the box fixed
# The new box starts resting on its supports, so its weight comes on at once: a load applied suddenly
# presses at most twice its static value (an undamped spring's overshoot; MuJoCo's contacts are damped).
# The rule also takes the whole weight, not the box's share of it, so the share estimate cannot err low.
IMPACT = 2.0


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


@functools.lru_cache(maxsize=8)
def _pile_physics(scenario: Scenario, placed: tuple[PlacedBox, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(crush capacity N, weight N, lid travel m) of each box of a pile: the same for every candidate judged
    on it, so a label map (hundreds of candidates on one pile) builds them once, not per candidate (read only)."""
    phys = [box_physics(scenario, b.box, b.orientation) for b in placed]
    capacity = np.array([p.crush_capacity_n for p in phys], dtype=np.float64).reshape(len(placed))
    weight = np.array([p.mass * GRAVITY for p in phys], dtype=np.float64).reshape(len(placed))
    travel = np.array([p.crush_travel_m for p in phys], dtype=np.float64).reshape(len(placed))
    capacity.flags.writeable = weight.flags.writeable = travel.flags.writeable = False
    return capacity, weight, travel


def crushed_cells(state: PalletState, box: Box, orientation: int, cells: np.ndarray) -> np.ndarray:
    """bool[L, W]: the cells of `cells` (off the floor, on the pallet) where `box` must crush what it lands on.

    Statics of dry friction: the box rests on its supporters' lids only, and a lid carries at most its
    crush capacity before it slides, so when the capacities of all its supporters together are below
    the box's weight no resting state exists where it lands. Two conditions make the slide a collapse
    under the verdict rule: no column beside the footprint rises above the box's bottom (a wall the
    box could lean on or wedge against can carry it by friction), and every supporter's lid can travel
    past the sink threshold before it bottoms out or the box meets the next grid level. On 16 paper
    random-play maps (`pallet bench labels` seeds 0 and 1) the oracle's load rule said unstable on all
    828 cells this decides; of the 276 cells with too little capacity that a wall left to physics, 6 stood.
    """
    out = np.zeros(state.shape[:2], dtype=bool)
    if not state.placed or not cells.any():
        return out
    scenario = state.scenario
    lx, ly, _ = state.extent(box, orientation)
    drop = state.drop_map((lx, ly, 0))
    capacity, _, travel = _pile_physics(scenario, tuple(state.placed))
    step_m = scenario.resolution * scenario.metres_per_unit
    headroom = np.minimum(travel, step_m) + state.poses[:, 7] > scenario.thresholds.sink * scenario.metres_per_unit
    carried = np.zeros(out.shape)   # N the supporters' lids can carry, per cell
    give = np.ones(out.shape, dtype=bool)  # every supporter's lid can sink past the threshold
    for j, placed in enumerate(state.placed):
        (x0, y0, _), (ex, ey, _) = placed.cell, placed.extent
        xs, ys = slice(max(x0 - lx + 1, 0), x0 + ex), slice(max(y0 - ly + 1, 0), y0 + ey)
        on = drop[xs, ys] == placed.top
        carried[xs, ys] += np.where(on, capacity[j], 0.0)
        give[xs, ys] &= ~on | headroom[j]
    windows = sliding_window_view(np.pad(state.heightmap, 1), (lx + 2, ly + 2)).max(axis=(2, 3))
    around = np.full(out.shape, np.iinfo(np.int64).max)  # the highest column around each footprint
    around[:windows.shape[0], :windows.shape[1]] = windows
    weight = box_physics(scenario, box, orientation).mass * GRAVITY
    return cells & (carried < weight) & give & (around <= drop)


def _loaded(state: PalletState, placed: PlacedBox, cells: np.ndarray, extents: np.ndarray, areas: np.ndarray,
            carries: np.ndarray, supporters: np.ndarray, top_load: np.ndarray | None) -> np.ndarray:
    """bool[n]: boxes under `placed` whose share of its weight reaches REACH of their crush capacity and,
    with `top_load` (N per box), that may move under it: their lid may give way, or their bottom is
    not fully supported (they may rock or tip)."""
    n = len(state.placed)
    below = _closure_down(carries, supporters)
    capacity, pile, _ = _pile_physics(state.scenario, tuple(state.placed))
    weight = np.zeros(n + 1)
    weight[n] = box_physics(state.scenario, placed.box, placed.orientation).mass * GRAVITY
    share = _hand_down(areas, weight, cells[:, 2])[:n]
    loaded = below & (share >= REACH * capacity)
    if top_load is not None:
        dead = top_load if np.isfinite(top_load).all() else _hand_down(areas, np.append(pile, 0.0), cells[:, 2])[:n]
        footprint = extents[:n, 0] * extents[:n, 1]
        resting = (cells[:n, 2] == 0) | (areas[:n, :n].sum(axis=1) >= footprint)
        loaded &= (dead + IMPACT * weight[n] >= capacity) | ~resting
    return loaded


@dataclass(frozen=True)
class _Geometry:
    """The pile's boxes with the new one last, as every rule reads them: contact areas and who carries whom."""

    n: int
    cells: np.ndarray
    extents: np.ndarray
    areas: np.ndarray
    carries: np.ndarray     # bool[n, n]: box i rests on box j
    supporters: np.ndarray  # bool[n]: the new box rests on it
    near: np.ndarray        # bool[n + 1, n + 1]: touching or overlapping along every axis


def _geometry(state: PalletState, placed: PlacedBox) -> _Geometry:
    n = len(state.placed)
    cells, extents = _boxes(state, placed)
    areas = support_areas(cells, extents)
    return _Geometry(n, cells, extents, areas, areas[:n, :n] > 0, areas[n, :n] > 0,
                     (_overlaps(cells, extents) > -1).all(axis=2))


def _loaded_boxes(state: PalletState, placed: PlacedBox, g: _Geometry, top_load: np.ndarray | None) -> np.ndarray:
    return _loaded(state, placed, g.cells, g.extents, g.areas, g.carries, g.supporters, top_load)


def carrying(state: PalletState, placed: PlacedBox) -> list[int]:
    """Pile indices of the boxes that carry `placed`: its supporters and everything under them, transitively
    (the column that a horizontal push on `placed` loads down to the pallet)."""
    g = _geometry(state, placed)
    return np.flatnonzero(_closure_down(g.carries, g.supporters)).tolist()


def _free_fixed(g: _Geometry, reach: str, loaded) -> tuple[list[int], list[int]]:
    """(free, fixed) under `reach`; `loaded()` gives the loaded boxes (load and crush rules only)."""
    if reach == "support":
        free = _closure_up(g.carries, _closure_down(g.carries, g.supporters))
    elif reach in ("load", "crush"):
        free = _closure_up(g.carries, g.supporters | loaded())
    else:
        raise ValueError(f"reach must be one of {REACHES}, got {reach!r}")
    judged = np.append(free, True)
    fixed = ~free & g.near[:g.n][:, judged].any(axis=1)
    return np.flatnonzero(free).tolist(), np.flatnonzero(fixed).tolist()


def _carried(g: _Geometry, free: list[int], loaded: np.ndarray) -> list[int]:
    in_free = np.zeros(g.n, dtype=bool)
    in_free[free] = True
    needed = (_closure_up(g.carries, g.supporters) | loaded | g.near[g.n, :g.n]) & in_free
    needed = _closure_down(g.carries & in_free, needed)  # what they rest on, within the free set
    return np.flatnonzero(in_free & ~needed).tolist()


def _check_rule(reach: str, top_load: np.ndarray | None) -> None:
    if reach in ("load", "crush") and (reach == "crush") != (top_load is not None):
        raise ValueError("the crush rule, and only it, takes the settled top loads")


def affected(state: PalletState, placed: PlacedBox, reach: str = "load",
             top_load: np.ndarray | None = None) -> tuple[list[int], list[int]]:
    """(free, fixed) pile indices for judging `placed` under the `reach` rule (see the module doc);
    `crush` needs `top_load`, the load (N) each box's top bears in the settled pile."""
    _check_rule(reach, top_load)
    g = _geometry(state, placed)
    return _free_fixed(g, reach, lambda: _loaded_boxes(state, placed, g, top_load))


def carried(state: PalletState, placed: PlacedBox, free: list[int], top_load: np.ndarray | None = None) -> list[int]:
    """The boxes of `free` (a `load` or, with `top_load`, `crush` free set) that only load the rest with
    their dead weight.

    The check needs every box the new one may tip (resting, transitively, on its supporters), every
    loaded box (it may crush), every box touching the new one, and every free box one of those rests
    on; the rest of `free` carries none of them, so it only presses on what it rests on.
    """
    g = _geometry(state, placed)
    return _carried(g, free, _loaded_boxes(state, placed, g, top_load))


def split(state: PalletState, placed: PlacedBox, reach: str, top_load: np.ndarray | None,
          static_loads: bool) -> tuple[list[int], list[int], list[int]]:
    """(free, fixed, carried): `affected` and, with `static_loads`, `carried` on one reading of the pile's
    geometry and loads (a label map asks this for every candidate cell)."""
    _check_rule(reach, top_load)
    g = _geometry(state, placed)
    loaded = _loaded_boxes(state, placed, g, top_load) if reach in ("load", "crush") else None
    free, fixed = _free_fixed(g, reach, lambda: loaded)
    return free, fixed, _carried(g, free, loaded) if static_loads else []
