"""Stability oracle for teleported placements: drop the box, step MuJoCo, judge drift, tilt and sink.

Only the boxes the new load can reach are simulated (`pallet_suite.physics.reach`): free ones,
their close neighbours as fixed walls, the rest left out. Free boxes that only carry dead weight
(`reach.carried`) are replaced by the wrench they apply to the boxes under them in the settled pile,
read from one `mj_forward` of the scene with them, and held constant while the check runs. A
`CheckScene` is compiled once per (pile, affected set, new box type and supporters) and can be rerun
for many release poses, which is what the labeller does; the oracle keeps the last few scenes, so
repeated checks on one pile (a planner trying candidates, the physics mask) compile each scene once.
"""
from __future__ import annotations

from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from pallet_suite.pallet import POSE_WIDTH, PalletState, PlacedBox
from pallet_suite.physics.measure import PileMeasure, up_axis
from pallet_suite.physics.reach import affected, split
from pallet_suite.physics.scene import GAP_M, GRAVITY, TIMESTEP, box_body_xml, box_physics, scene_xml
from pallet_suite.physics.world import placed_physics, release_pose
from pallet_suite.scenario import Noise, Scenario

__all__ = ["NEW", "SettleConfig", "Verdict", "affected_sets", "PileMeasure", "up_axis", "CheckScene",
           "StabilityOracle", "commit", "top_loads", "carried_wrenches"]

NEW = -1  # index used for the box being placed
SCENES_KEPT = 8
REST_ACCELERATION = GRAVITY / 2  # m/s^2: a pile whose boxes accelerate faster is not at rest
PARKED = np.array([0.0, 0.0, 10.0, 1.0, 0.0, 0.0, 0.0])  # the new box's pose, far above the pile, while loads are read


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
    reason: str | None          # "drift" | "tilt" | "sink" | None ("transport": `transport.TransportOracle`)
    drift: float
    tilt_deg: float
    sink: float
    sim_time: float
    settled: np.ndarray          # (k, 8) settled poses of the simulated boxes, new box last
    simulated: tuple[int, ...]   # pile indices of the simulated boxes, NEW last

    def as_dict(self) -> dict:
        return {"stable": self.stable, "reason": self.reason, "drift": self.drift,
                "tilt_deg": self.tilt_deg, "sink": self.sink}


def affected_sets(state: PalletState, placed: PlacedBox, everything: bool = False, reach: str = "load",
                  top_load: np.ndarray | None = None) -> tuple[list[int], list[int]]:
    """(free, fixed) pile indices for judging `placed`: every box free with `everything`, else the `reach`
    rule (`crush` measures `top_loads(state)` unless given them)."""
    if everything:
        return list(range(len(state.placed))), []
    if reach == "crush" and top_load is None:
        top_load = top_loads(state)
    return affected(state, placed, reach, top_load)


class CheckScene:
    """A compiled scene for one pile, one affected set and one new box type; rerunnable per release pose.

    The boxes of `free` named in `carried` are not simulated: each presses on the free boxes under
    it with the wrench it applies in the settled pile (`carried_wrenches`).
    """

    def __init__(self, state: PalletState, placed: PlacedBox, free: list[int], fixed: list[int],
                 settle: SettleConfig = SettleConfig(), carried: Sequence[int] = ()) -> None:
        self.scenario, self.settle = state.scenario, settle
        self.free = [i for i in free if i not in set(carried)]
        self.poses = state.poses[self.free].copy()  # the reference, kept: the state may change later
        bodies = [box_body_xml(f"s{i}", placed_physics(state, i), state.poses[i, :3], state.poses[i, 3:7],
                               free=False, crush=state.poses[i, 7]) for i in fixed]
        physics = [placed_physics(state, i) for i in self.free]
        bodies += [box_body_xml(f"f{i}", phys, state.poses[i, :3], state.poses[i, 3:7], crush=state.poses[i, 7])
                   for i, phys in zip(self.free, physics)]
        new_phys = box_physics(self.scenario, placed.box, placed.orientation)
        bodies.append(box_body_xml("new", new_phys, (0, 0, -1)))
        metres = self.scenario.metres_per_unit
        xml = scene_xml(bodies, (self.scenario.pallet_size[0] * metres, self.scenario.pallet_size[1] * metres),
                        pallet_friction=self.scenario.pallet_friction)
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
        self.load_bodies, self.load_wrenches = np.zeros(0, dtype=int), np.zeros((0, 6))
        if carried:
            loads = carried_wrenches(CheckScene(state, placed, free, fixed, settle), carried)
            self.load_bodies = np.array([self.body_ids[row_of[i]] + part for i, part in loads], dtype=int)
            self.load_wrenches = np.array(list(loads.values())).reshape(-1, 6)

    def rest(self, new_pose: np.ndarray) -> None:
        """Reset the data to the settled pile with the new box at `new_pose` (7 numbers) and the carried loads on."""
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[self.qpos_index[:-1]] = self.poses[:, :7]
        self.data.qpos[self.crush_adr[:-1]] = self.poses[:, 7]
        self.data.qpos[self.qpos_index[-1]] = new_pose
        self.data.xfrc_applied[self.load_bodies] = self.load_wrenches

    def run(self, release: np.ndarray) -> Verdict:
        """Release the new box at `release` (an 8-vector pose) and simulate until the verdict is known."""
        model, data, settle = self.model, self.data, self.settle
        reference = np.vstack([self.poses, release[None, :]])
        reference[-1, 2] -= GAP_M  # the new box is judged against where it lands, not where it is let go
        self.rest(reference[-1, :7])
        data.qpos[self.crush_adr[-1]] = reference[-1, 7]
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
                calm = calm + 1 if self.calm() else 0
                if calm >= 2:
                    break
        settled = np.zeros((len(self.body_ids), POSE_WIDTH))
        settled[:, :7] = data.qpos[self.qpos_index]
        settled[:, 7] = data.qpos[self.crush_adr]
        return Verdict(reason is None, reason, drift, tilt, sink, step * TIMESTEP, settled, tuple(self.free) + (NEW,))

    def calm(self) -> bool:
        """Every simulated box (and lid) moving slower than the settle tolerances."""
        qvel, settle = self.data.qvel, self.settle
        return (np.abs(qvel[self.linear_dof]).max() < settle.linear_tol
                and np.abs(qvel[self.angular_dof]).max() < settle.angular_tol
                and np.abs(qvel[self.crush_dof]).max() < settle.linear_tol)


def top_loads(state: PalletState) -> np.ndarray:
    """Newtons each box's top bears in the settled pile: its lid's dry-friction force in one `mj_forward`
    of the whole pile, every box free (a copy of the first box stands in for the new one, parked away).

    The contacts carry the pile's weights once the boxes under a load have been simulated under
    it, as the load and support rules do when they place boxes (a tower of three soft boxes: within
    2 %); the crush rule holds lightly loaded boxes fixed, so it judges piles but does not build them.
    All NaN if the pile is not at rest (a box accelerating at over REST_ACCELERATION, e.g. falling
    because it was put down without settling): its contacts then do not carry its weights.
    """
    if not state.placed:
        return np.zeros(0)
    everything = list(range(len(state.placed)))
    scene = CheckScene(state, state.placed[0], everything, [])
    scene.rest(PARKED)
    model, data = scene.model, scene.data
    mujoco.mj_forward(model, data)
    if np.abs(data.qacc[scene.linear_dof[:-1]]).max() > REST_ACCELERATION:
        return np.full(len(state.placed), np.nan)
    rows = np.flatnonzero(data.efc_type[:data.nefc] == mujoco.mjtConstraint.mjCNSTR_FRICTION_DOF)
    force = np.zeros(model.nv)
    force[data.efc_id[rows]] = np.abs(data.efc_force[rows])
    return force[scene.crush_dof[:-1]]


def carried_wrenches(full: CheckScene, carried: Sequence[int]) -> dict[tuple[int, int], np.ndarray]:
    """{(pile index, 0 for the box, 1 for its lid): wrench} the `carried` boxes apply to the other free
    boxes of `full` (a scene simulating all of them) in the settled pile, the new box parked away.

    A wrench is the summed contact force (world frame) and its torque about the body's centre of
    mass, as `MjData.xfrc_applied` takes it.
    """
    model, data = full.model, full.data
    full.rest(PARKED)
    mujoco.mj_forward(model, data)
    owner = {int(full.body_ids[row]) + part: (index, part) for row, index in enumerate(full.free) for part in (0, 1)}
    heavy = set(carried)
    wrenches: dict[tuple[int, int], np.ndarray] = {}
    local = np.zeros(6)
    for i in range(data.ncon):
        contact = data.contact[i]
        bodies = (int(model.geom_bodyid[contact.geom1]), int(model.geom_bodyid[contact.geom2]))
        ends = (owner.get(bodies[0]), owner.get(bodies[1]))
        if None in ends or (ends[0][0] in heavy) == (ends[1][0] in heavy):
            continue  # not between a carried box and a simulated one
        mujoco.mj_contactForce(model, data, i, local)
        force = contact.frame.reshape(3, 3).T @ local[:3]  # what geom1 exerts on geom2, world frame
        side = 1 if ends[0][0] in heavy else 0  # the simulated end
        push = force if side else -force
        wrench = np.concatenate([push, np.cross(contact.pos - data.xipos[bodies[side]], push)])
        wrenches[ends[side]] = wrenches.get(ends[side], 0) + wrench
    return wrenches


def scene_key(state: PalletState, placed: PlacedBox, free: list[int], fixed: list[int],
              carried: Sequence[int] = ()) -> tuple:
    """Everything a CheckScene depends on: the simulated boxes and their poses, the new box and its supporters."""
    boxes = [*free, *fixed]
    return (tuple(free), tuple(fixed), tuple(carried), tuple(state.placed[i] for i in boxes),
            state.poses[boxes].tobytes(), placed.box, placed.orientation, tuple(state.supporters(placed)))


class StabilityOracle:
    """Judges teleported placements on a PileWorld and keeps settled poses as the next reference.

    `reach` picks the affected-set rule (`pallet_suite.physics.reach`); `simulate_all` frees every box;
    `static_loads` (load and crush rules) replaces the free boxes that only carry dead weight by their
    loads. The defaults simulate every box the load rule frees, so placed piles stay settled under
    their loads; the labeller, which only judges, uses the crush rule with static loads.
    """

    def __init__(self, scenario: Scenario, settle: SettleConfig = SettleConfig(), simulate_all: bool = False,
                 reach: str = "load", static_loads: bool = False) -> None:
        self.scenario, self.settle, self.simulate_all, self.reach = scenario, settle, simulate_all, reach
        self.static_loads = static_loads and reach != "support" and not simulate_all
        self._scenes: OrderedDict[tuple, CheckScene] = OrderedDict()
        self._top_loads: OrderedDict[tuple, np.ndarray] = OrderedDict()

    def top_load(self, state: PalletState) -> np.ndarray | None:
        """`top_loads(state)` if the rule needs them (the crush rule), measured once per pile state."""
        if self.reach != "crush" or self.simulate_all:
            return None
        key = (tuple(state.placed), state.poses.tobytes())
        loads = self._top_loads.pop(key, None)
        self._top_loads[key] = top_loads(state) if loads is None else loads
        if len(self._top_loads) > SCENES_KEPT:
            self._top_loads.popitem(last=False)
        return self._top_loads[key]

    def parts(self, state: PalletState, placed: PlacedBox) -> tuple[list[int], list[int], list[int]]:
        """(free, fixed, carried) pile indices for judging `placed`: the affected sets and, with static
        loads, the free boxes the scene replaces by their loads."""
        if self.simulate_all:
            return list(range(len(state.placed))), [], []
        return split(state, placed, self.reach, self.top_load(state), self.static_loads)

    def scene(self, state: PalletState, placed: PlacedBox) -> CheckScene:
        """The compiled scene judging `placed` on `state`: one of the last SCENES_KEPT if it matches."""
        free, fixed, carry = self.parts(state, placed)
        key = scene_key(state, placed, free, fixed, carry)
        scene = self._scenes.pop(key, None) or CheckScene(state, placed, free, fixed, self.settle, carry)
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
