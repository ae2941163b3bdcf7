"""Statics that say a placement stands, so the labeller need not simulate it (`LabelConfig.stand_statics`).

A rigid box resting on supports that cannot move stands if its centre of mass lies inside the convex
hull of its contact patches: its weight then has a resultant inside the support, so no support can
lift off and no edge can act as a pivot. Two things make the supports immobile under the new load,
by the test the crush rule (`pallet_suite.physics.reach`) applies to the boxes under a candidate:
every box that carries it, down to the pallet, rests on the floor or fully on immobile boxes (so it
cannot rock or tip), and its lid holds its dead load (what its top bears in the settled pile) plus
IMPACT times the new box's whole weight (dry friction: below its crush capacity a lid does not move).
The pile must be at rest (finite `top_loads`), or its contacts do not carry its weights.

The contact patches are the overlaps of the new box's collision footprint at its release pose (the
noisy pose a check would drop it from) with the tops of its supporters at their settled poses; only
tops within LEVEL_M of the highest one count. A supporter tilted over UPRIGHT_DEG, another box under
the footprint whose top rises within LEVEL_M of it, or a neighbour beside it whose collision footprint
at its settled pose comes within TOUCH_M of the box's (a neighbour turned by placement noise reaches
past its grid cells; the release pose keeps clear of the cells only, so the contact solver would push
the box, a drift no statics of the box alone foresees) leaves the cell to physics. MuJoCo's
soft contacts and the drop make the boundary fuzzy: on paper, real and holdout_soft_heavy
random-play maps the oracle's load rule called boxes unstable whose centre of mass lay up to 0.16 in
inside the hull (a 12 x 6 x 8 carton standing tall), and none beyond; the rule asks STAND_MARGIN_CELLS
of a grid cell (0.5 in on those presets).
"""
from __future__ import annotations

import numpy as np

from pallet_suite.pallet import PalletState, PlacedBox
from pallet_suite.physics.measure import up_axis
from pallet_suite.physics.reach import IMPACT, support_areas
from pallet_suite.physics.scene import SIDE_CLEARANCE_M, BoxPhysics, box_physics
from pallet_suite.physics.world import top_z

STAND_MARGIN_CELLS = 0.5  # the centre of mass must lie this far (grid cells) inside the support hull
LEVEL_M = 0.001           # supporter tops within this of the highest one form the support surface
UPRIGHT_DEG = 1.0         # a supporter tilted more than this leaves the cell to physics
TOUCH_M = 0.0005          # a neighbour's collision footprint this close to the box's leaves the cell to physics


def immobile_boxes(state: PalletState, weight_n: float, top_load: np.ndarray) -> np.ndarray:
    """bool[n]: the pile's boxes that cannot move when a box of `weight_n` newtons lands on them or above
    them: on the floor or fully supported by immobile boxes, their lid holding their dead load `top_load`
    (N per box, `oracle.top_loads`) plus IMPACT times `weight_n`. None of them if `top_load` is not finite
    (a pile not at rest)."""
    n = len(state.placed)
    immobile = np.zeros(n, dtype=bool)
    if not n or not np.isfinite(top_load).all():
        return immobile
    cells = np.array([b.cell for b in state.placed]).reshape(n, 3)
    extents = np.array([b.extent for b in state.placed]).reshape(n, 3)
    areas = support_areas(cells, extents)
    capacity = np.array([box_physics(state.scenario, b.box, b.orientation).crush_capacity_n for b in state.placed])
    holds = top_load + IMPACT * weight_n < capacity
    full = areas.sum(axis=1) >= extents[:, 0] * extents[:, 1]
    for i in np.argsort(cells[:, 2], kind="stable"):  # supporters before what they carry
        below = areas[i] > 0
        immobile[i] = holds[i] and (cells[i, 2] == 0 or (full[i] and immobile[below].all()))
    return immobile


def _rectangle(x: float, y: float, half: tuple[float, float], yaw: float) -> np.ndarray:
    """(4, 2) corners, counter-clockwise, of a `half`-sized rectangle centred at (x, y) and turned by `yaw`."""
    c, s = np.cos(yaw), np.sin(yaw)
    corners = np.array([[-half[0], -half[1]], [half[0], -half[1]], [half[0], half[1]], [-half[0], half[1]]])
    return corners @ np.array([[c, s], [-s, c]]) + (x, y)


def _clip(polygon: np.ndarray, convex: np.ndarray) -> np.ndarray:
    """The part of `polygon` inside the counter-clockwise convex polygon `convex` (Sutherland-Hodgman)."""
    for a, b in zip(convex, np.roll(convex, -1, axis=0)):
        if not len(polygon):
            break
        edge = b - a
        side = edge[0] * (polygon[:, 1] - a[1]) - edge[1] * (polygon[:, 0] - a[0])
        kept = []
        for k in range(len(polygon)):
            m = (k + 1) % len(polygon)
            if side[k] >= 0:
                kept.append(polygon[k])
            if (side[k] >= 0) != (side[m] >= 0):
                kept.append(polygon[k] + side[k] / (side[k] - side[m]) * (polygon[m] - polygon[k]))
        polygon = np.array(kept).reshape(-1, 2)
    return polygon


def _hull(points: np.ndarray) -> np.ndarray:
    """Convex hull, counter-clockwise (Andrew's monotone chain); fewer than 3 points if degenerate."""
    points = sorted(set(map(tuple, np.round(points, 12))))
    if len(points) < 3:
        return np.array(points).reshape(-1, 2)

    def chain(ordered):
        out: list = []
        for p in ordered:
            while len(out) >= 2 and ((out[-1][0] - out[-2][0]) * (p[1] - out[-2][1])
                                     - (out[-1][1] - out[-2][1]) * (p[0] - out[-2][0])) <= 0:
                out.pop()
            out.append(p)
        return out[:-1]

    return np.array(chain(points) + chain(points[::-1]))


def _depth(hull: np.ndarray, point: np.ndarray) -> float:
    """Distance (m) of `point` inside the counter-clockwise convex `hull` (negative outside; -inf if degenerate)."""
    if len(hull) < 3:
        return -np.inf
    edges = np.roll(hull, -1, axis=0) - hull
    cross = edges[:, 0] * (point[1] - hull[:, 1]) - edges[:, 1] * (point[0] - hull[:, 0])
    return float((cross / np.linalg.norm(edges, axis=1)).min())


def _yaw(quat: np.ndarray) -> float:
    return float(2 * np.arctan2(quat[3], quat[0]))


def support_depth(state: PalletState, placed: PlacedBox, release: np.ndarray) -> float | None:
    """How far (m) the centre of `placed`, released at `release` (an 8-vector pose), lies inside the convex hull
    of its contact patches on its supporters' tops (negative outside); None where the support is not one
    level surface of upright boxes (a supporter tilted over UPRIGHT_DEG, or another box under the footprint
    within LEVEL_M of the highest supporter top) or where a neighbour rising beside the box touches it
    (`_touches_a_neighbour`: it would push the box, or carry part of it)."""
    supporters = state.supporters(placed)
    if not supporters:
        return None
    tops = np.array([top_z(state, j) for j in supporters])
    high = tops.max()
    (x0, y0, z0), (lx, ly, _) = placed.cell, placed.extent
    for j, other in enumerate(state.placed):
        (ox, oy, _), (ex, ey, _) = other.cell, other.extent
        under = other.top < z0 and ox < x0 + lx and x0 < ox + ex and oy < y0 + ly and y0 < oy + ey
        if under and top_z(state, j) > high - LEVEL_M:
            return None
    if any(up_axis(state.poses[j, 3:7])[2] < np.cos(np.radians(UPRIGHT_DEG)) for j in supporters):
        return None
    phys = box_physics(state.scenario, placed.box, placed.orientation)
    footprint = _rectangle(release[0], release[1], _collision_half(phys), _yaw(release[3:7]))
    if _touches_a_neighbour(state, footprint, high, high + phys.height):
        return None
    patches = [_clip(footprint, _collision_rectangle(state, j)) for j, top in zip(supporters, tops)
               if top >= high - LEVEL_M]
    return _depth(_hull(np.vstack(patches)), release[:2])


def _collision_half(phys: BoxPhysics) -> tuple[float, float]:
    """Half sizes (m) of a box's collision footprint (`scene.box_body_xml`: SIDE_CLEARANCE_M narrower)."""
    return phys.half_size[0] - SIDE_CLEARANCE_M / 2, phys.half_size[1] - SIDE_CLEARANCE_M / 2


def _collision_rectangle(state: PalletState, index: int, grow: float = 0.0) -> np.ndarray:
    """The collision footprint of pile box `index` at its settled pose, grown by `grow` (m) on every side."""
    placed, pose = state.placed[index], state.poses[index]
    half = _collision_half(box_physics(state.scenario, placed.box, placed.orientation))
    return _rectangle(pose[0], pose[1], (half[0] + grow, half[1] + grow), _yaw(pose[3:7]))


def _touches_a_neighbour(state: PalletState, footprint: np.ndarray, bottom: float, top: float) -> bool:
    """Whether a pile box spanning heights between `bottom` and `top` (m), above the support surface, comes
    within TOUCH_M of `footprint` (a box turned at its settled pose may reach past its grid cells)."""
    centre = footprint.mean(axis=0)
    reach = np.linalg.norm(footprint[0] - centre)
    for j in range(len(state.placed)):
        pose = state.poses[j]
        if pose[2] >= top or top_z(state, j) <= bottom + LEVEL_M:
            continue
        rectangle = _collision_rectangle(state, j, TOUCH_M)
        if np.linalg.norm(rectangle.mean(axis=0) - centre) > reach + np.linalg.norm(rectangle[0] - pose[:2]):
            continue
        if len(_clip(footprint, rectangle)) >= 3:
            return True
    return False


def stands(state: PalletState, placed: PlacedBox, release: np.ndarray, immobile: np.ndarray) -> bool:
    """True if statics says `placed`, released at `release`, stands: every supporter is `immobile`
    (`immobile_boxes` for its weight) and its centre lies STAND_MARGIN_CELLS inside its support hull."""
    supporters = state.supporters(placed)
    if not supporters or not immobile[supporters].all():
        return False
    depth = support_depth(state, placed, release)
    cell = state.scenario.resolution * state.scenario.metres_per_unit
    return depth is not None and depth >= STAND_MARGIN_CELLS * cell
