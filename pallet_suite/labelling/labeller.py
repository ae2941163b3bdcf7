"""Label one feasibility map: every grid cell of a (pallet state, box, orientation) judged by physics.

Order of decisions per cell (the paper's labelling, Zhang et al. Sec. III-C, and one shortcut of ours):
off the pallet or over the height limit -> infeasible; resting on the pallet floor -> stable
(shortcut); under 25 % support -> unstable (shortcut); resting only on lids whose crush capacities
together are below the box's weight, with no wall beside it -> unstable (the statics shortcut,
`pallet_suite.physics.reach.crushed_cells`; `LabelConfig(crush_statics=False)` simulates those
cells); otherwise the stability oracle drops the box with the scenario's placement noise, `draws`
times, and the rule (all | majority) decides. A draw whose box rests on supports that cannot move, its
centre of mass well inside their contact patches at the noisy release pose, is stable without
simulation (the stand shortcut, `pallet_suite.physics.statics.StandRule`; `LabelConfig(stand_statics=False)`
simulates it): a cell is simulated only if one of its draws needs physics.

Noise for cell (x, y) comes from a generator seeded by (seed, x, y), so a map does not depend on
the order in which cells are visited, on batching or on the worker that labels it. The fast path
compiles one `CheckScene` per distinct scene (free, fixed and carried sets and the new box's
supporters, which is all a scene depends on for a given box) and reruns it for every cell that
shares it; the plain path asks `StabilityOracle.judge` per cell. Both run the same model from the
same state, so their labels are the same (tests/labelling/test_labeller.py checks it).

`Labeller.for_scenario` judges with the crush rule and static loads (`pallet_suite.physics.reach`),
which simulate ~7 boxes per check where the oracle's load rule simulates ~20 on a 64-box
staggered pile; tests/physics/test_fast_checks.py holds them to the load rule's labels.

With a scenario that names an arm (`real`), a stable cell is feasible only if that arm can also
carry the box there (`pallet_suite.motion.reach`, the predicate every planner and target uses), so
a label map says where a box can go, not only where it would stand. A query has no buffer slot, so
the labels judge the pick from slot 0; the env and the targets still check the actual slot.
`LabelConfig(arm_reach=False)` labels stability alone (for a mask that cannot see where the arm is).

With a scenario that names a transport test (`transport: {k: ...}`), a stable (and reachable) cell is
feasible only if the column that would carry the box passes the acceleration test at k
(`pallet_suite.physics.transport.pallet_verdict`, EUMOS 40509). The column is the box and every box
under it down to the pallet (`pallet_suite.physics.reach.carrying`): the boxes a horizontal push on
the new box loads directly, so the label is about the placement, and a pile that already fails
elsewhere does not make every cell infeasible. The test runs on the column alone, so neighbours that
would hold it sideways are left out and the criteria are judged on the column's own height and
footprint (the standard's 2 % layer shift is then of a narrower footprint): the check is stricter
than the whole pile's test. Identical columns (the same boxes and poses relative to the column's
corner, e.g. every floor cell) are tested once per map. `LabelConfig(transport=False)` labels
stability alone; without a transport key the labels are those of stability alone, bit for bit.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from pallet_suite.boxes import Box
from pallet_suite.errors import PalletError
from pallet_suite.motion.reach import ArmReach
from pallet_suite.pallet import PalletState, PlacedBox
from pallet_suite.physics.oracle import CheckScene, SettleConfig, StabilityOracle, Verdict, top_loads
from pallet_suite.physics.reach import carrying, crushed_cells
from pallet_suite.physics.statics import StandRule
from pallet_suite.physics.transport import pallet_verdict
from pallet_suite.physics.world import release_pose

MIN_SUPPORT = 0.25
RULES = ("all", "majority")


@dataclass(frozen=True)
class LabelConfig:
    """How each simulated cell is decided: `draws` noisy drops, combined by `rule`; with `arm_reach` (and a
    scenario that names an arm) a stable cell the arm cannot reach is infeasible; with `crush_statics` a
    cell whose supporters' lids cannot carry the box is unstable without simulation; with `stand_statics`
    a draw whose box rests, centre well inside, on supports that cannot move is stable without
    simulation; with `transport` (and a scenario that names a transport k) a stable cell whose column
    fails the transport test at k is infeasible."""

    draws: int = 1
    rule: str = "all"
    arm_reach: bool = True
    crush_statics: bool = True
    stand_statics: bool = True
    transport: bool = True

    def __post_init__(self) -> None:
        if not isinstance(self.draws, int) or self.draws < 1:
            raise PalletError(f"draws must be a positive integer, got {self.draws!r}")
        if self.rule not in RULES:
            raise PalletError(f"rule must be one of {', '.join(RULES)}, got {self.rule!r}")
        for name in ("arm_reach", "crush_statics", "stand_statics", "transport"):
            if not isinstance(getattr(self, name), bool):
                raise PalletError(f"{name} must be true or false, got {getattr(self, name)!r}")

    def decided(self, stable: int, unstable: int) -> bool | None:
        """The cell's label once enough draws are in, else None (so draws can stop early)."""
        if self.rule == "all":
            if unstable:
                return False
            return True if stable == self.draws else None
        need = self.draws // 2 + 1
        if stable >= need:
            return True
        if unstable > self.draws - need:
            return False
        return None


@dataclass(frozen=True)
class Shortcuts:
    """Per-cell masks of the decisions made without physics (all bool[L, W])."""

    fits: np.ndarray         # on the pallet and under the height limit
    floor: np.ndarray        # fits and rests on the pallet floor: stable
    low_support: np.ndarray  # fits, off the floor, support ratio below MIN_SUPPORT: unstable
    crushed: np.ndarray      # fits, off the floor, supported enough, but its supporters' lids must give way: unstable

    @property
    def to_simulate(self) -> np.ndarray:
        return self.fits & ~self.floor & ~self.low_support & ~self.crushed


@dataclass(frozen=True)
class LabelMap:
    """A labelled map: feasible cells, which cells were simulated (at least one draw), how many simulations ran, which
    cells the map decides (all of them, unless `label` was asked for some cells only), which stable
    cells the scenario's arm could not reach (none without an arm) and which stable, reachable cells
    failed the scenario's transport test (none without one)."""

    feasible: np.ndarray     # bool[L, W]
    simulated: np.ndarray    # bool[L, W]
    sims: int
    labelled: np.ndarray     # bool[L, W]: decided by a shortcut or simulated
    unreachable: np.ndarray  # bool[L, W]: stable, but out of the arm's reach (so not feasible)
    unsafe: np.ndarray       # bool[L, W]: stable and reachable, but its column fails the transport test (so not feasible)
    transport_tests: int     # transport tests run (identical columns share one)


def shortcuts(state: PalletState, box: Box, orientation: int, crush_statics: bool = True) -> Shortcuts:
    """The part of the label decided without simulation: fit, floor and support shortcuts for every cell
    and, with `crush_statics`, the cells where the supporters' lids cannot carry the box."""
    drop, ratio, _ = state.support_maps(state.extent(box, orientation))
    fits = state.feasible_space(state.extent(box, orientation))
    floor = fits & (drop == 0)
    low = fits & ~floor & (ratio < MIN_SUPPORT)
    crushed = crushed_cells(state, box, orientation, fits & ~floor & ~low) if crush_statics else np.zeros_like(fits)
    return Shortcuts(fits, floor, low, crushed)


def cell_rng(seed: int, x: int, y: int) -> np.random.Generator:
    """The noise stream of cell (x, y) for a map labelled with `seed`."""
    return np.random.default_rng([seed, x, y])


def transport_column(state: PalletState, placed: PlacedBox) -> PalletState:
    """The pile the transport check of `placed` tests: `placed` (at its release pose) on the boxes that carry
    it (`reach.carrying`, at their settled poses), moved so the column's footprint starts at cell (0, 0)
    and its poses rounded to the nanometre, so that identical columns anywhere give the same state."""
    rows = sorted(carrying(state, placed), key=lambda i: state.placed[i].cell[2])
    boxes = [state.placed[i] for i in rows] + [placed]
    poses = np.vstack([state.poses[rows], release_pose(state, placed)[None, :]])
    corner = np.array([b.cell[:2] for b in boxes]).min(axis=0)
    poses[:, :2] -= corner * state.scenario.resolution * state.scenario.metres_per_unit
    column = PalletState(state.scenario)
    for b, pose in zip(boxes, np.round(poses, 9)):
        column.add(replace(b, cell=(b.cell[0] - int(corner[0]), b.cell[1] - int(corner[1]), b.cell[2])), pose)
    return column


class Labeller:
    """Labels maps for one scenario; `fast=False` asks the oracle per cell instead of rerunning one compiled scene
    per distinct scene (the same labels: the check of the fast path), the shortcuts of `config` taken either way.
    `arm` (the scenario's arm) makes the stable cells it cannot reach infeasible; `transport_k` (g) makes
    the stable cells whose column fails the transport test at that k infeasible."""

    def __init__(self, oracle: StabilityOracle, config: LabelConfig = LabelConfig(), fast: bool = True,
                 arm: ArmReach | None = None, transport_k: float | None = None) -> None:
        self.oracle, self.config, self.fast, self.arm, self.transport_k = oracle, config, fast, arm, transport_k

    @classmethod
    def for_scenario(cls, scenario, config: LabelConfig = LabelConfig(), settle: SettleConfig = SettleConfig(),
                     fast: bool = True) -> "Labeller":
        """A labeller judging with the crush rule and static loads (the oracle's default load rule, which
        simulates every box it frees, is the reference: `pallet bench labels` reports the agreement);
        with the scenario's arm judging reach when it names one and `config.arm_reach` asks for it, and its
        transport test when it names one and `config.transport` asks for it."""
        arm = ArmReach(scenario) if config.arm_reach and scenario.arm is not None else None
        transport_k = scenario.transport_k if config.transport else None
        return cls(StabilityOracle(scenario, settle, reach="crush", static_loads=True), config, fast, arm, transport_k)

    def label(self, state: PalletState, box: Box, orientation: int, seed: int = 0,
              cells: np.ndarray | None = None) -> LabelMap:
        """The feasibility map of `box` in `orientation` on `state`.

        With `cells` (bool[L, W]) only those cells are simulated; the others that need physics are
        left infeasible, unsimulated and outside `labelled` (sparse labels, sampling studies).
        """
        cuts = shortcuts(state, box, orientation, self.config.crush_statics)
        todo = cuts.to_simulate if cells is None else cuts.to_simulate & cells
        feasible = cuts.floor.copy()
        simulated = np.zeros_like(todo)
        rule = self._stand_rule(state, box, orientation) if todo.any() else None
        scenes: dict[tuple, CheckScene] = {}
        sims = 0
        for x, y in np.argwhere(todo):
            placed = state.candidate(box, orientation, int(x), int(y))
            judge = None
            rng = cell_rng(seed, int(x), int(y))
            stable = unstable = 0
            verdict = None
            while verdict is None:
                release = release_pose(state, placed, rng)
                if rule is not None and rule.stands(placed, release):
                    stable += 1
                else:
                    judge = judge or self._scene_judge(state, placed, scenes)
                    if judge(release).stable:
                        stable += 1
                    else:
                        unstable += 1
                    sims += 1
                    simulated[x, y] = True
                verdict = self.config.decided(stable, unstable)
            feasible[x, y] = verdict
        labelled = ~cuts.to_simulate | todo
        unreachable = self._unreachable(state, box, orientation, feasible & labelled)
        unsafe, tests = self._unsafe(state, box, orientation, feasible & labelled & ~unreachable)
        return LabelMap(feasible & ~unreachable & ~unsafe, simulated, sims, labelled, unreachable, unsafe, tests)

    def _stand_rule(self, state: PalletState, box: Box, orientation: int) -> StandRule | None:
        """The stand shortcut's rule for `box` on `state` (`statics.StandRule`); None without the shortcut. The
        dead loads are the oracle's (measured once per pile) or, for a rule that needs none, measured here."""
        if not self.config.stand_statics:
            return None
        loads = self.oracle.top_load(state)
        return StandRule(state, box, orientation, top_loads(state) if loads is None else loads)

    def _unreachable(self, state: PalletState, box: Box, orientation: int, stable: np.ndarray) -> np.ndarray:
        """The `stable` cells the arm cannot carry `box` to (picked from buffer slot 0); none without an arm."""
        unreachable = np.zeros_like(stable)
        if self.arm is not None:
            for x, y in np.argwhere(stable):
                unreachable[x, y] = self.arm.why_not(state, box, orientation, (int(x), int(y))) is not None
        return unreachable

    def _unsafe(self, state: PalletState, box: Box, orientation: int, stable: np.ndarray) -> tuple[np.ndarray, int]:
        """(the `stable` cells whose column fails the transport test at `transport_k`, tests run); none without it.

        Only the verdict is wanted, so each test stops at its first failing direction (`pallet_verdict`)."""
        unsafe = np.zeros_like(stable)
        if self.transport_k is None:
            return unsafe, 0
        passed: dict[tuple, bool] = {}
        for x, y in np.argwhere(stable):
            column = transport_column(state, state.candidate(box, orientation, int(x), int(y)))
            key = (tuple(column.placed), column.poses.tobytes())
            if key not in passed:
                passed[key] = pallet_verdict(column, self.transport_k)["passed"]
            unsafe[x, y] = not passed[key]
        return unsafe, len(passed)

    def _scene_judge(self, state: PalletState, placed: PlacedBox, scenes: dict) -> Callable[[np.ndarray], Verdict]:
        """A function release pose -> Verdict for one cell: a shared compiled scene (fast) or the oracle's (plain)."""
        if not self.fast:
            return lambda release: self.oracle.scene(state, placed).run(release)
        free, fixed, carried = self.oracle.parts(state, placed)
        key = (tuple(free), tuple(fixed), tuple(carried), tuple(state.supporters(placed)))
        scene = scenes.get(key)
        if scene is None:
            scene = scenes[key] = CheckScene(state, placed, free, fixed, self.oracle.settle, carried)
        return scene.run
