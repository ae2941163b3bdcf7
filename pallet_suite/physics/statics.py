"""Statics that say a placement stands, so the labeller need not simulate it (`LabelConfig.stand_statics`).

A rigid box resting on supports that cannot move stands if its centre of mass lies inside the convex
hull of its contact patches: its weight then has a resultant inside the support, so no support can
lift off and no edge can act as a pivot. Two things make the supports immobile under the new load,
by the test the crush rule (`pallet_suite.physics.reach`) applies to the boxes under a candidate:
every box that carries it, down to the pallet, rests on the floor or fully on immobile boxes (so it
cannot rock or tip), and its lid holds its dead load (what its top bears in the settled pile) plus
IMPACT times the new box's whole weight (dry friction: below its crush capacity a lid does not move).
The pile must be at rest (finite `top_loads`), or its contacts do not carry its weights. No box of the
column may be over MASS_RATIO times lighter than the new box: MuJoCo's contacts give way in proportion
to the inverse inertia they push against (`pallet_suite.physics.scene`), so a light box under a heavy
eccentric load sinks into what carries it at the loaded edge and tilts (on `general` catalog draws, boxes
11 to 36 times heavier than their hard supporter tipped with their centre up to 1.9 in inside the
hull; up to 3.6 times heavier, on `real`, none did). A supporter
that would be immobile but for its lid (it holds its own dead load, but may give way under the new
box) is no support and no danger: only the patches on immobile supporters count, so the box can stand
on those alone, and a lid that gives way sinks away from the box until what it carries is below its
capacity, while the box, its centre inside the immobile supports, would have to lift its centre of
mass to follow it.

The contact patches are the overlaps of the new box's collision footprint at its release pose (the
noisy pose a check would drop it from) with the tops of its supporters at their settled poses; only
tops within LEVEL_M of the highest one count. A supporter tilted over UPRIGHT_DEG, another box under
the footprint whose top rises within LEVEL_M of it, or a neighbour whose settled pose overlaps the box
by more than PUSH_M (a neighbour turned or shifted at its settled pose reaches past its grid cells, and
the release pose keeps clear of the cells only, so the contact solver pushes the box aside: a carton
on `real` overlapped ~20 mm by a neighbour turned 11 degrees drifted 0.78 in, past the drift limit)
leaves the cell to physics; a smaller overlap is taken off the margin. So does a tilted box among those
neighbours (its footprint is read as upright), and a slender box: one standing over SLENDER times taller than
its narrower base side, which the drop can set rocking (on a `general` draw a 6 x 4 x 10 in box standing on a
supporter turned 7.4 degrees tipped in 1 of 60 drops with its centre 1.96 in inside the hull; at 8 in tall, 0
of 60). MuJoCo's soft contacts and the drop make the boundary fuzzy: on paper, real and holdout_soft_heavy
random-play maps the oracle's load rule called boxes unstable whose centre of mass lay up to 0.16 in inside
the hull (a 12 x 6 x 8 carton standing tall), on `general` and `holdout_flat` draws up to 0.42 in, and none
beyond among ~130,000 draws the rule decided but for the slender box above; the rule asks STAND_MARGIN_M
(half an inch, whatever the grid's resolution).
"""
from __future__ import annotations

import numpy as np

from pallet_suite.boxes import Box
from pallet_suite.errors import PalletError
from pallet_suite.pallet import PalletState, PlacedBox
from pallet_suite.physics.measure import up_axis
from pallet_suite.physics.reach import IMPACT, support_areas
from pallet_suite.physics.scene import GRAVITY, SIDE_CLEARANCE_M, BoxPhysics, box_physics

STAND_MARGIN_M = 0.0127   # the centre of mass must lie this far (m, half an inch) inside the support hull
SLENDER = 2.0             # a box standing more than this many times taller than its narrower base side: physics
LEVEL_M = 0.001           # supporter tops within this of the highest one form the support surface
UPRIGHT_DEG = 1.0         # a supporter tilted more than this leaves the cell to physics
PUSH_M = 0.0025           # a neighbour overlapping the box's footprint deeper than this leaves the cell to physics
MASS_RATIO = 3.0          # a box more than this many times heavier than one that carries it leaves the cell to physics


def immobile_boxes(state: PalletState, weight_n: float, top_load: np.ndarray) -> np.ndarray:
    """bool[n]: the pile's boxes that cannot move when a box of `weight_n` newtons lands on them or above
    them: on the floor or fully supported by immobile boxes, their lid holding their dead load `top_load`
    (N per box, `oracle.top_loads`) plus IMPACT times `weight_n`, and at least 1 / MASS_RATIO of the box's
    mass. None of them if `top_load` is not finite (a pile not at rest)."""
    return _columns(state, weight_n, top_load, _pile_physics(state))[0]


def _pile_physics(state: PalletState) -> list[BoxPhysics]:
    """The physics (mass, size, crush capacity) of each box of the pile, in pile order."""
    return [box_physics(state.scenario, b.box, b.orientation) for b in state.placed]


def _columns(state: PalletState, weight_n: float, top_load: np.ndarray,
             phys: list[BoxPhysics]) -> tuple[np.ndarray, np.ndarray]:
    """(immobile, lid only), bool[n] each: `immobile_boxes`, and the boxes that would be immobile but for their
    lid, which holds their dead load but may give way under IMPACT times `weight_n` more; `phys` is
    `_pile_physics(state)`."""
    n = len(state.placed)
    immobile, lid_only = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
    if not n or not np.isfinite(top_load).all():
        return immobile, lid_only
    cells = np.array([b.cell for b in state.placed]).reshape(n, 3)
    extents = np.array([b.extent for b in state.placed]).reshape(n, 3)
    areas = support_areas(cells, extents)
    capacity = np.array([p.crush_capacity_n for p in phys])
    heavy = np.array([p.mass for p in phys]) * GRAVITY * MASS_RATIO >= weight_n  # not many times lighter than the box
    holds = (top_load + IMPACT * weight_n < capacity) & heavy
    full = areas.sum(axis=1) >= extents[:, 0] * extents[:, 1]
    for i in np.argsort(cells[:, 2], kind="stable"):  # supporters before what they carry
        resting = cells[i, 2] == 0 or (full[i] and immobile[areas[i] > 0].all())
        immobile[i] = holds[i] and resting
        lid_only[i] = resting and not holds[i] and heavy[i] and top_load[i] < capacity[i]
    return immobile, lid_only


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
    """The turn (rad) about z of a pose quaternion (w, x, y, z), read as a yaw alone (boxes off upright are
    left to physics before their footprints matter)."""
    return float(2 * np.arctan2(quat[3], quat[0]))


def _collision_half(phys: BoxPhysics) -> tuple[float, float]:
    """Half sizes (m) of a box's collision footprint (`scene.box_body_xml`: SIDE_CLEARANCE_M narrower)."""
    return phys.half_size[0] - SIDE_CLEARANCE_M / 2, phys.half_size[1] - SIDE_CLEARANCE_M / 2


def _axes(rectangle: np.ndarray) -> np.ndarray:
    """(2, 2) unit normals of a rectangle's edges (the other two edges are parallel to these)."""
    edges = rectangle[1:3] - rectangle[:2]
    return np.stack([-edges[:, 1], edges[:, 0]], axis=1) / np.linalg.norm(edges, axis=1)[:, None]


def _overlap(a: np.ndarray, b: np.ndarray) -> float:
    """How far (m) two rectangles (4 corners each) overlap along the axis that separates them best (separating
    axis theorem): the shortest move that parts them; zero or negative if they are apart."""
    axes = np.vstack([_axes(a), _axes(b)])
    pa, pb = axes @ a.T, axes @ b.T
    return float(np.minimum(pa.max(axis=1) - pb.min(axis=1), pb.max(axis=1) - pa.min(axis=1)).min())


class StandRule:
    """The stand rule for one box type and orientation on one pile: the pile's boxes read once (which cannot
    move under the box, their tops, upright or not, their collision footprints at their settled poses),
    then asked per candidate and release pose, as a label map does for hundreds of cells.

    `top_load` is the dead load (N) each box's top bears in the settled pile (`oracle.top_loads`).
    """

    def __init__(self, state: PalletState, box: Box, orientation: int, top_load: np.ndarray) -> None:
        scenario = state.scenario
        self.state = state
        self.box, self.orientation = box, orientation
        self.phys = box_physics(scenario, box, orientation)
        pile = _pile_physics(state)
        self.immobile, self.lid_only = _columns(state, self.phys.mass * GRAVITY, top_load, pile)
        poses = state.poses
        self.bottoms = poses[:, 2]
        self.tops = np.array([poses[i, 2] + p.height + poses[i, 7] for i, p in enumerate(pile)])
        self.upright = np.array([up_axis(q)[2] >= np.cos(np.radians(UPRIGHT_DEG)) for q in poses[:, 3:7]], dtype=bool)
        self.rectangles = [_rectangle(pose[0], pose[1], _collision_half(p), _yaw(pose[3:7])) for p, pose in zip(pile, poses)]
        self.radii = np.array([np.hypot(*_collision_half(p)) for p in pile])
        self.cells = np.array([b.cell for b in state.placed]).reshape(-1, 3)
        self.ends = self.cells + np.array([b.extent for b in state.placed]).reshape(-1, 3)
        height, base = self.phys.height, 2 * min(self.phys.half_size[:2])
        self.slender = height > SLENDER * base

    def depth(self, placed: PlacedBox, release: np.ndarray) -> float | None:
        """How far (m) the centre of `placed`, released at `release` (an 8-vector pose), lies inside the convex
        hull of its contact patches on its immobile supporters' tops (negative outside), less how far a neighbour may
        push it (`push`); None where the support is not one level surface of upright boxes (a supporter
        tilted over UPRIGHT_DEG, or another box under the footprint within LEVEL_M of the highest supporter
        top) or where a neighbour overlaps the box by more than PUSH_M."""
        return self._support_depth(placed, release, self.state.supporters(placed), None)

    def _support_depth(self, placed: PlacedBox, release: np.ndarray, supporters: list[int],
                       enough: float | None) -> float | None:
        """`depth`, given the supporters; with `enough`, a lower bound of it where that bound already reaches
        `enough` (the depth in the deepest single patch: the hull holds every patch), and a depth inside the
        hull below `enough` returned before the push is looked for (the push only lowers it)."""
        if not supporters or not self.upright[supporters].all():
            return None
        high = self.tops[supporters].max()
        (x0, y0, z0), (lx, ly, _) = placed.cell, placed.extent
        under = ((self.ends[:, 2] < z0) & (self.cells[:, 0] < x0 + lx) & (x0 < self.ends[:, 0])
                 & (self.cells[:, 1] < y0 + ly) & (y0 < self.ends[:, 1]))
        if (self.tops[under] > high - LEVEL_M).any():
            return None
        half = _collision_half(self.phys)
        footprint = _rectangle(release[0], release[1], half, _yaw(release[3:7]))
        carrying = [j for j in supporters if self.tops[j] >= high - LEVEL_M and self.immobile[j]]
        # The centre of the footprint lies min(half) inside it; in a patch (footprint and top, both convex) as
        # deep as in the shallower of the two.
        inside = max((min(min(half), _depth(self.rectangles[j], release[:2])) for j in carrying), default=-np.inf)
        if carrying and (enough is None or inside - PUSH_M < enough):
            inside = _depth(_hull(np.vstack([_clip(footprint, self.rectangles[j]) for j in carrying])), release[:2])
        if enough is not None and inside < enough:
            return inside
        push = self.push(footprint, high, high + self.phys.height)
        return None if push > PUSH_M else inside - push

    def push(self, footprint: np.ndarray, bottom: float, top: float) -> float:
        """The deepest overlap (m) of a pile box rising above the support surface with the new box, whose
        collision footprint at its release pose is `footprint` and which spans heights `bottom` to `top` (m):
        how far the contact solver may push the box. The overlap with one box is the shortest move that parts
        the two, sideways (`_overlap`) or up and down; zero if none overlaps. A neighbour turned or shifted at
        its settled pose may reach past its grid cells, and the release pose keeps clear of the cells only.
        Infinite if such a box is tilted over UPRIGHT_DEG."""
        centre = footprint.mean(axis=0)
        rising = np.minimum(top, self.tops) - np.maximum(bottom, self.bottoms)
        close = np.hypot(*(self.state.poses[:, :2] - centre).T) <= self.radii + np.hypot(*_collision_half(self.phys))
        push = 0.0
        for j in np.flatnonzero((rising > 0) & (self.tops > bottom + LEVEL_M) & close):
            if not self.upright[j]:
                return np.inf  # its footprint is read as upright: how far it reaches is unknown
            push = max(push, min(float(rising[j]), _overlap(footprint, self.rectangles[j])))
        return push

    def stands(self, placed: PlacedBox, release: np.ndarray) -> bool:
        """True if statics says `placed`, released at `release`, stands: it is not slender, every supporter
        cannot move (`immobile_boxes`) or may only give way by its lid, and its centre lies STAND_MARGIN_M
        inside the hull of its patches on the immobile ones, less any push."""
        if (placed.box, placed.orientation) != (self.box, self.orientation):
            raise PalletError(f"this stand rule judges {self.box} in orientation {self.orientation}, not "
                              f"{placed.box} in orientation {placed.orientation}")
        supporters = self.state.supporters(placed)
        if self.slender or not supporters or not (self.immobile | self.lid_only)[supporters].all():
            return False
        depth = self._support_depth(placed, release, supporters, STAND_MARGIN_M)
        return depth is not None and depth >= STAND_MARGIN_M
