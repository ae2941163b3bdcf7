"""Stability oracle for teleported placements: drop the box, step MuJoCo, judge drift, tilt and sink.

Only the boxes the new load can reach are simulated: the boxes under the new one (transitively)
and everything resting on those, free; their close neighbours as fixed walls; the rest left out.
The scene is compiled once per (pile, affected set) and can be rerun for many release poses,
which is what the labeller does.
"""
from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from pallet_suite.physics.scene import GAP_M, TIMESTEP, box_body_xml, box_physics, scene_xml
from pallet_suite.pallet import POSE_WIDTH, PalletState, PlacedBox
from pallet_suite.physics.world import placed_physics, release_pose
from pallet_suite.scenario import Noise, Scenario

NEW = -1  # index used for the box being placed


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


def affected_sets(state: PalletState, placed: PlacedBox, everything: bool = False) -> tuple[list[int], list[int]]:
    """(free, fixed) pile indices for judging `placed`.

    Free: every box under the new one, transitively, plus every box resting (transitively) on
    those, so their load is exact. Fixed: other boxes within one cell of a free one.
    """
    n = len(state.placed)
    if everything:
        return list(range(n)), []
    below: set[int] = set()
    frontier = state.supporters(placed)
    while frontier:
        j = frontier.pop()
        if j not in below:
            below.add(j)
            frontier.extend(state.supporters(state.placed[j]))
    free = set(below)
    grew = True
    while grew:
        grew = False
        for i in range(n):
            if i not in free and any(s in free for s in state.supporters(state.placed[i])):
                free.add(i)
                grew = True
    boxes = [state.placed[i] for i in free] + [placed]
    fixed = [i for i in range(n) if i not in free and any(_near(state.placed[i], b) for b in boxes)]
    return sorted(free), fixed


def _near(a: PlacedBox, b: PlacedBox, margin: int = 1) -> bool:
    return all(a.cell[k] - margin < b.cell[k] + b.extent[k] and b.cell[k] - margin < a.cell[k] + a.extent[k]
               for k in range(3))


class PileMeasure:
    """Worst drift, tilt and sink of a set of bodies against their reference poses, and the verdict.

    Shared by the teleport oracle and the robosuite task, so both judge a pile by the same rule:
    x-y drift and tilt per box, and sink as the drop of a box's top beyond the mean drop of the
    tops it rests on (`support_rows`: rows of supporters in this set, -1 for the floor or a fixed box).
    """

    def __init__(self, body_ids: np.ndarray, crush_adr: np.ndarray, heights: np.ndarray,
                 support_rows: list[list[int]], scenario: Scenario, reference: np.ndarray) -> None:
        self.body_ids, self.crush_adr, self.heights = body_ids, crush_adr, heights
        self.support_rows, self.thresholds = support_rows, scenario.thresholds
        self.unit = scenario.metres_per_unit
        self.reference = reference
        self.ref_top = reference[:, 2] + heights + reference[:, 7]
        self.ref_up = np.array([up_axis(q) for q in reference[:, 3:7]])

    def __call__(self, data: mujoco.MjData) -> tuple[float, float, float, str | None]:
        pos = data.xpos[self.body_ids]
        up = data.xmat[self.body_ids][:, 6:9]
        crush = data.qpos[self.crush_adr]
        drift = np.linalg.norm(pos[:, :2] - self.reference[:, :2], axis=1) / self.unit
        tilt = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", up, self.ref_up), -1.0, 1.0)))
        top_drop = self.ref_top - (pos[:, 2] + self.heights * up[:, 2] + crush)
        support_drop = np.array([np.mean([top_drop[s] if s >= 0 else 0.0 for s in rows]) if rows else 0.0
                                 for rows in self.support_rows])
        sink = (top_drop - support_drop) / self.unit
        worst = (float(drift.max()), float(tilt.max()), float(sink.max()))
        reason = None
        if worst[2] > self.thresholds.sink:
            reason = "sink"
        elif worst[1] > self.thresholds.tilt_deg:
            reason = "tilt"
        elif worst[0] > self.thresholds.drift:
            reason = "drift"
        return (*worst, reason)


class CheckScene:
    """A compiled scene for one pile, one affected set and one new box type; rerunnable per release pose."""

    def __init__(self, state: PalletState, placed: PlacedBox, free: list[int], fixed: list[int],
                 settle: SettleConfig = SettleConfig()) -> None:
        self.state, self.placed, self.settle = state, placed, settle
        self.free = list(free)
        scenario = state.scenario
        bodies = []
        for i in fixed:
            pose = state.poses[i]
            bodies.append(box_body_xml(f"s{i}", placed_physics(state, i), pose[:3], pose[3:7], free=False,
                                       crush=pose[7], friction=scenario.friction))
        for i in self.free:
            pose = state.poses[i]
            bodies.append(box_body_xml(f"f{i}", placed_physics(state, i), pose[:3], pose[3:7], crush=pose[7],
                                       friction=scenario.friction))
        self.new_phys = box_physics(scenario, placed.box, placed.orientation)
        bodies.append(box_body_xml("new", self.new_phys, (0, 0, -1), friction=scenario.friction))
        metres = scenario.metres_per_unit
        xml = scene_xml(bodies, (scenario.pallet_size[0] * metres, scenario.pallet_size[1] * metres))
        self.model = mujoco.MjModel.from_xml_string(xml)
        self.data = mujoco.MjData(self.model)
        names = [f"f{i}" for i in self.free] + ["new"]
        self.body_ids = np.array([self.model.body(n).id for n in names])
        self.qpos_adr = np.array([self.model.jnt_qposadr[self.model.joint(f"{n}_free").id] for n in names])
        self.dof_adr = np.array([self.model.jnt_dofadr[self.model.joint(f"{n}_free").id] for n in names])
        self.crush_adr = np.array([self.model.jnt_qposadr[self.model.joint(f"{n}_crush").id] for n in names])
        self.crush_dof = np.array([self.model.jnt_dofadr[self.model.joint(f"{n}_crush").id] for n in names])
        self.heights = np.array([placed_physics(state, i).height for i in self.free] + [self.new_phys.height])
        # Supporters as rows into the simulated set (-1: floor or a fixed box, which do not move).
        rows = {i: r for r, i in enumerate(self.free)}
        self.support_rows = [[rows.get(j, -1) for j in state.supporters(state.placed[i])] for i in self.free]
        self.support_rows.append([rows.get(j, -1) for j in state.supporters(placed)])

    def run(self, release: np.ndarray) -> Verdict:
        """Release the new box at `release` (an 8-vector pose) and simulate until the verdict is known."""
        model, data, settle = self.model, self.data, self.settle
        mujoco.mj_resetData(model, data)
        reference = np.vstack([self.state.poses[self.free], release[None, :]])
        reference[-1, 2] -= GAP_M  # the new box is judged against where it lands, not where it is let go
        for r, adr in enumerate(self.qpos_adr):
            data.qpos[adr:adr + 7] = reference[r, :7]
            data.qpos[self.crush_adr[r]] = reference[r, 7]
        measure = PileMeasure(self.body_ids, self.crush_adr, self.heights, self.support_rows,
                              self.state.scenario, reference)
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
        for r, adr in enumerate(self.qpos_adr):
            settled[r, :7] = data.qpos[adr:adr + 7]
            settled[r, 7] = data.qpos[self.crush_adr[r]]
        return Verdict(reason is None, reason, drift, tilt, sink, step * TIMESTEP, settled,
                       tuple(self.free) + (NEW,))

    def _calm(self) -> bool:
        qvel = self.data.qvel
        lin = np.abs(qvel[self.dof_adr[:, None] + np.arange(3)]).max()
        ang = np.abs(qvel[self.dof_adr[:, None] + np.arange(3, 6)]).max()
        lid = np.abs(qvel[self.crush_dof]).max()
        return lin < self.settle.linear_tol and ang < self.settle.angular_tol and lid < self.settle.linear_tol


def up_axis(quat: np.ndarray) -> np.ndarray:
    """The body's z axis in world coordinates for a (w, x, y, z) quaternion."""
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, np.asarray(quat, dtype=np.float64))
    return mat[6:9]


class StabilityOracle:
    """Judges teleported placements on a PileWorld and keeps settled poses as the next reference."""

    def __init__(self, scenario: Scenario, settle: SettleConfig = SettleConfig(), simulate_all: bool = False) -> None:
        self.scenario, self.settle, self.simulate_all = scenario, settle, simulate_all

    def scene(self, state: PalletState, placed: PlacedBox) -> CheckScene:
        free, fixed = affected_sets(state, placed, everything=self.simulate_all)
        return CheckScene(state, placed, free, fixed, self.settle)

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
