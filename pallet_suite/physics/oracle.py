"""Stability oracle for teleported placements: drop the box, step MuJoCo, judge drift, tilt and sink.

Only the boxes the new load can reach are simulated (`pallet_suite.physics.reach`): free ones,
their close neighbours as fixed walls, the rest left out. A `CheckScene` is compiled once per
(pile, affected set, new box type and supporters) and can be rerun for many release poses, which
is what the labeller does; the oracle keeps the last few scenes, so repeated checks on one pile
(a planner trying candidates, the physics mask) compile each scene once.
"""
from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass

import mujoco
import numpy as np

from pallet_suite.pallet import POSE_WIDTH, PalletState, PlacedBox
from pallet_suite.physics.measure import PileMeasure, up_axis
from pallet_suite.physics.reach import affected
from pallet_suite.physics.scene import GAP_M, TIMESTEP, box_body_xml, box_physics, scene_xml
from pallet_suite.physics.world import placed_physics, release_pose
from pallet_suite.scenario import Noise, Scenario

__all__ = ["NEW", "SettleConfig", "Verdict", "affected_sets", "PileMeasure", "up_axis", "CheckScene",
           "StabilityOracle", "commit"]

NEW = -1  # index used for the box being placed
SCENES_KEPT = 8


@dataclass(frozen=True)
class SettleConfig:
    """How long to simulate and when the pile counts as settled."""

    max_time: float = 1.0
    min_time: float = 0.1
    check_every: int = 10
    linear_tol: float = 0.004   # m/s
    angular_tol: float = 0.04   # rad/s
    early_exit: bool = True


@dataclass(frozen=True)
class Verdict:
    """The oracle's judgement of one placement; distances in scenario units, tilt in degrees."""

    stable: bool
    reason: str | None          # "drift" | "tilt" | "sink" | None
    drift: float
    tilt_deg: float
    sink: float
    sim_time: float
    settled: np.ndarray          # (k, 8) settled poses of the simulated boxes, new box last
    simulated: tuple[int, ...]   # pile indices of the simulated boxes, NEW last

    def as_dict(self) -> dict:
        return {"stable": self.stable, "reason": self.reason, "drift": self.drift,
                "tilt_deg": self.tilt_deg, "sink": self.sink}


def affected_sets(state: PalletState, placed: PlacedBox, everything: bool = False,
                  reach: str = "load") -> tuple[list[int], list[int]]:
    """(free, fixed) pile indices for judging `placed`: every box free with `everything`, else the `reach` rule."""
    if everything:
        return list(range(len(state.placed))), []
    return affected(state, placed, reach)


class CheckScene:
    """A compiled scene for one pile, one affected set and one new box type; rerunnable per release pose."""

    def __init__(self, state: PalletState, placed: PlacedBox, free: list[int], fixed: list[int],
                 settle: SettleConfig = SettleConfig()) -> None:
        self.scenario, self.settle = state.scenario, settle
        self.free = list(free)
        self.poses = state.poses[self.free].copy()  # the reference, kept: the state may change later
        friction = self.scenario.friction
        bodies = [box_body_xml(f"s{i}", placed_physics(state, i), state.poses[i, :3], state.poses[i, 3:7],
                               free=False, crush=state.poses[i, 7], friction=friction) for i in fixed]
        physics = [placed_physics(state, i) for i in self.free]
        bodies += [box_body_xml(f"f{i}", phys, state.poses[i, :3], state.poses[i, 3:7], crush=state.poses[i, 7],
                                friction=friction) for i, phys in zip(self.free, physics)]
        new_phys = box_physics(self.scenario, placed.box, placed.orientation)
        bodies.append(box_body_xml("new", new_phys, (0, 0, -1), friction=friction))
        metres = self.scenario.metres_per_unit
        xml = scene_xml(bodies, (self.scenario.pallet_size[0] * metres, self.scenario.pallet_size[1] * metres))
        self.model = mujoco.MjModel.from_xml_string(xml)
        self.data = mujoco.MjData(self.model)
        # Bodies in order: world, one per fixed box, then a box and its lid per simulated box; each
        # simulated box has its free joint then its lid's slide joint.
        rows = np.arange(len(self.free) + 1)
        self.body_ids = 1 + len(fixed) + 2 * rows
        free_joint, crush_joint = 2 * rows, 2 * rows + 1
        self.qpos_index = self.model.jnt_qposadr[free_joint][:, None] + np.arange(7)
        self.crush_adr = self.model.jnt_qposadr[crush_joint]
        dof = self.model.jnt_dofadr[free_joint][:, None]
        self.linear_dof, self.angular_dof = dof + np.arange(3), dof + np.arange(3, 6)
        self.crush_dof = self.model.jnt_dofadr[crush_joint]
        self.heights = np.array([p.height for p in physics] + [new_phys.height])
        # Supporters as rows into the simulated set (-1: floor or a fixed box, which do not move).
        row_of = {i: r for r, i in enumerate(self.free)}
        self.support_rows = [[row_of.get(j, -1) for j in state.supporters(state.placed[i])] for i in self.free]
        self.support_rows.append([row_of.get(j, -1) for j in state.supporters(placed)])

    def run(self, release: np.ndarray) -> Verdict:
        """Release the new box at `release` (an 8-vector pose) and simulate until the verdict is known."""
        model, data, settle = self.model, self.data, self.settle
        mujoco.mj_resetData(model, data)
        reference = np.vstack([self.poses, release[None, :]])
        reference[-1, 2] -= GAP_M  # the new box is judged against where it lands, not where it is let go
        data.qpos[self.qpos_index] = reference[:, :7]
        data.qpos[self.crush_adr] = reference[:, 7]
        measure = PileMeasure(self.body_ids, self.crush_adr, self.heights, self.support_rows, self.scenario, reference)
        max_steps = int(round(settle.max_time / TIMESTEP))
        min_steps = int(round(settle.min_time / TIMESTEP))
        step, calm = 0, 0
        drift = tilt = sink = 0.0
        reason = None  # the first threshold crossed decides the reason
        while step < max_steps:
            mujoco.mj_step(model, data, nstep=settle.check_every)
            step += settle.check_every
            drift, tilt, sink, crossed = measure(data)
            reason = reason or crossed
            if not settle.early_exit:
                continue
            if reason is not None:
                break
            if step >= min_steps:
                calm = calm + 1 if self._calm() else 0
                if calm >= 2:
                    break
        settled = np.zeros((len(self.body_ids), POSE_WIDTH))
        settled[:, :7] = data.qpos[self.qpos_index]
        settled[:, 7] = data.qpos[self.crush_adr]
        return Verdict(reason is None, reason, drift, tilt, sink, step * TIMESTEP, settled, tuple(self.free) + (NEW,))

    def _calm(self) -> bool:
        qvel, settle = self.data.qvel, self.settle
        return (np.abs(qvel[self.linear_dof]).max() < settle.linear_tol
                and np.abs(qvel[self.angular_dof]).max() < settle.angular_tol
                and np.abs(qvel[self.crush_dof]).max() < settle.linear_tol)


def scene_key(state: PalletState, placed: PlacedBox, free: list[int], fixed: list[int]) -> tuple:
    """Everything a CheckScene depends on: the simulated boxes and their poses, the new box and its supporters."""
    boxes = [*free, *fixed]
    return (tuple(free), tuple(fixed), tuple(state.placed[i] for i in boxes), state.poses[boxes].tobytes(),
            placed.box, placed.orientation, tuple(state.supporters(placed)))


class StabilityOracle:
    """Judges teleported placements on a PileWorld and keeps settled poses as the next reference.

    `reach` picks the affected-set rule (`pallet_suite.physics.reach`); `simulate_all` frees every box.
    """

    def __init__(self, scenario: Scenario, settle: SettleConfig = SettleConfig(), simulate_all: bool = False,
                 reach: str = "load") -> None:
        self.scenario, self.settle, self.simulate_all, self.reach = scenario, settle, simulate_all, reach
        self._scenes: OrderedDict[tuple, CheckScene] = OrderedDict()

    def scene(self, state: PalletState, placed: PlacedBox) -> CheckScene:
        """The compiled scene judging `placed` on `state`: one of the last SCENES_KEPT if it matches."""
        free, fixed = affected_sets(state, placed, self.simulate_all, self.reach)
        key = scene_key(state, placed, free, fixed)
        scene = self._scenes.pop(key, None) or CheckScene(state, placed, free, fixed, self.settle)
        self._scenes[key] = scene
        if len(self._scenes) > SCENES_KEPT:
            self._scenes.popitem(last=False)
        return scene

    def judge(self, state: PalletState, placed: PlacedBox, rng: np.random.Generator | None = None,
              noise: Noise | None = None) -> Verdict:
        """Verdict for releasing `placed` onto `state`; with `rng`, under placement noise (`noise`, default
        the scenario's labelling noise), limited by the neighbours as a robot's placement is."""
        return self.scene(state, placed).run(release_pose(state, placed, rng, noise))

    def place(self, state: PalletState, placed: PlacedBox, rng: np.random.Generator | None = None) -> Verdict:
        """Judge and, if stable, add the box to `state` with every simulated box at its settled pose."""
        verdict = self.judge(state, placed, rng)
        if verdict.stable:
            commit(state, placed, verdict)
        return verdict


def commit(state: PalletState, placed: PlacedBox, verdict: Verdict) -> None:
    """Adopt a stable verdict's settled poses as the state's new reference."""
    for row, index in enumerate(verdict.simulated[:-1]):
        state.poses[index] = verdict.settled[row]
    state.add(placed, verdict.settled[-1])
