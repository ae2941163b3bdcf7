"""Turns one planner placement into arm motion: what every executor shares, and the OSC pose executor.

`PlacementExecutor` is the part both executors share: a placement's `Execution` report, the checks
made after every control step (an arm link touching anything, a carried box touching anything while
travelling, the box leaving the cup) and the settling at the end. `ArmExecutor` servoes robosuite's
OSC pose controller in Cartesian space, recomputed every step; `JointPathExecutor`
(`pallet_suite.arm.joint_executor`) follows the reach model's checked joint path instead, and is the
default of `pallet deploy --target robosuite`. `executor_for(env)` picks the one the env's arm
controller serves.

OSC sequence: approach over the buffer box, descend, seal the vacuum, lift, rotate about z, move over
the target, lower, release, retreat, wait for the pile to settle. Every phase has a step budget;
a phase that runs out reports "unreachable", a box that leaves the cup reports "grasp lost", an
arm link that touches anything, in any phase, or a carried box that hits something while travelling
reports "collision", naming what touched what (lowering and retreating allow the box's own contacts,
never the arm's: a forearm resting on the pile would push a real stack).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import robosuite.utils.transform_utils as T

from pallet_suite.arm.environments.palletize import Palletize
from pallet_suite.errors import PalletError
from pallet_suite.pallet import PlacedBox
from pallet_suite.physics.scene import GAP_M
from pallet_suite.planners.base import Placement

# Downward-pointing cup with yaw 0: eef x along world y, y along world x, z down.
DOWN = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
SUPPORT_NORMAL_Z = np.cos(np.pi / 4)   # a contact normal at least this vertical bears the box


@dataclass(frozen=True)
class MotionConfig:
    """Speeds (per control step at robosuite's output scale), tolerances and step budgets."""

    max_pos_action: float = 0.6     # x 0.05 m per step at 20 Hz: 0.6 m/s commanded
    slow_pos_action: float = 0.15   # descending onto a box, lowering onto the pile
    max_rot_action: float = 0.4
    gain: float = 2.0
    integral_gain: float = 0.3      # removes the OSC's steady-state sag
    pos_tol: float = 0.004          # m
    waypoint_tol: float = 0.03      # m, intermediate points of a move
    waypoint_spacing: float = 0.08  # m between move waypoints
    yaw_tol: float = np.deg2rad(1.0)
    clearance: float = 0.06         # m above everything while travelling
    lower_gap: float = 0.04         # m above the slot where lowering slows down
    lower_tol: float = 0.01         # m, reaching that point
    phase_steps: int = 200          # control steps per phase before "unreachable"
    grasp_steps: int = 6
    release_steps: int = 6
    settle_steps: int = 20          # 1 s at 20 Hz, the teleport oracle's max settle time
    calm_speed: float = 0.004       # m/s


@dataclass
class Execution:
    """What happened to one placement: success or the failing phase and why."""

    ok: bool
    failure: str | None = None      # "grasp lost" | "unreachable" | "collision" | "grasp failed"
    phase: str | None = None
    detail: str | None = None       # a collision's bodies, "robot0_forearm_link touched b6_box_lid"
    steps: int = 0
    body: int | None = None
    placed: PlacedBox | None = None
    planned: np.ndarray = field(default_factory=lambda: np.zeros(8))   # pallet-frame pose, as the oracle's
    torque: float = 0.0             # the largest holding torque over the placement, as a share of its motor's limit
    torque_joint: str | None = None  # the joint that made it

    def as_dict(self) -> dict:
        return {"ok": self.ok, "failure": self.failure, "phase": self.phase, "detail": self.detail,
                "steps": self.steps, "peak_torque_ratio": round(self.torque, 3), "peak_torque_joint": self.torque_joint}


class ArmFailure(Exception):
    """Internal: a phase failed (caught by `PlacementExecutor.execute` and reported in `Execution`)."""

    def __init__(self, failure: str, phase: str, detail: str | None = None) -> None:
        super().__init__(f"{failure} during {phase}" + (f": {detail}" if detail else ""))
        self.failure, self.phase, self.detail = failure, phase, detail


def _yaw_of(mat: np.ndarray) -> float:
    """Yaw of a box frame (its x axis in the world x-y plane)."""
    return float(np.arctan2(mat[1, 0], mat[0, 0]))


def _wrap_half_turn(angle: float) -> float:
    """Angle modulo pi into [-pi/2, pi/2): a box looks the same turned by half a turn."""
    return float((angle + np.pi / 2) % np.pi - np.pi / 2)


class PlacementExecutor:
    """Drives a `Palletize` env through placements; `on_step(action)` sees every action sent.

    Subclasses carry a box (`_carry`) and hold still (`_hold`) in their controller's actions; the
    report, the step count, the contact checks and the settling are shared.
    """

    def __init__(self, env: Palletize, on_step: Callable[[np.ndarray], None] | None = None,
                 stepper: Callable[[np.ndarray], object] | None = None) -> None:
        """`stepper` replaces `env.step` (e.g. a DataCollectionWrapper's step, to record a demo)."""
        if set(env.scenario.orientations) - {0, 1}:
            raise PalletError("the arm executor turns boxes about z only; use a z_only scenario (e.g. 'real')")
        self.env, self.on_step = env, on_step
        self.stepper = stepper or env.step
        self.steps = 0
        self.phase: str | None = None   # the phase being executed, for progress displays
        self._robot_geoms = self._geom_ids(env.robots[0].robot_model.contact_geoms)

    def _geom_ids(self, names) -> set[int]:
        model = self.env.sim.model._model
        return {model.geom(n).id for n in names}

    # ---- one placement ---------------------------------------------------------------------
    def execute(self, placement: Placement) -> Execution:
        """Carry out `placement` on the env (it becomes the env's target); PalletError for an empty
        slot, PlacementError if it does not fit the pallet. A failed placement lets go of the box,
        unless it failed before the arm moved."""
        env = self.env
        placed = env.set_target(placement)
        body, planned = env.target_body, env.target_pose.copy()
        result = Execution(ok=False, body=body, placed=placed, planned=planned)
        start = self.steps
        env.take_torque_peak()
        try:
            self._carry(body, placed, planned)
            result.ok = True
        except ArmFailure as failure:
            result.failure, result.phase, result.detail = failure.failure, failure.phase, failure.detail
            if self.steps > start:
                try:
                    self._hold(False, 2)
                except ArmFailure:  # the contact that failed the placement may still be there: it is reported
                    pass
        result.steps = self.steps - start
        peak = env.take_torque_peak()
        if peak.max() > 0:  # nothing is measured when the placement failed before the arm moved
            joint = int(np.argmax(peak))
            result.torque, result.torque_joint = float(peak[joint]), env.arm_joint_names[joint]
        return result

    def _carry(self, body: int, placed: PlacedBox, planned: np.ndarray) -> None:
        """Move box `body` from the buffer to `placed` (planned pose `planned`); ArmFailure when a phase fails."""
        raise NotImplementedError

    def _hold(self, grip: bool, steps: int, phase: str | None = None) -> None:
        """Keep the arm still for `steps` control steps with the vacuum `grip`ping or not."""
        raise NotImplementedError

    def _step(self, action: np.ndarray) -> None:
        self.stepper(action)
        self.steps += 1
        if self.on_step is not None:
            self.on_step(action)

    def _settle(self, body: int, steps: int, calm_speed: float) -> None:
        """Hold still until every pile box and `body` move slower than `calm_speed` (m/s), `steps` at most."""
        env = self.env
        bodies = list(env.pallet_bodies) + [body]
        for _ in range(steps):
            self._hold(False, 1, "settle")
            qvel = env.sim.data._data.qvel
            if max(np.abs(qvel[env.box_dof_adr[b]:env.box_dof_adr[b] + 3]).max() for b in bodies) < calm_speed:
                return

    def _touchdown(self, body: int) -> bool:
        """The carried box rests on something: a contact with a body that is not the arm, its normal within
        45 degrees of vertical (a neighbour the box slides down beside does not stop the lowering)."""
        env = self.env
        data, model = env.sim.data._data, env.sim.model._model
        held = env.box_body_ids[body]
        for k in range(data.ncon):
            contact = data.contact[k]
            g1, g2 = contact.geom1, contact.geom2
            b1, b2 = model.body_rootid[model.geom_bodyid[g1]], model.body_rootid[model.geom_bodyid[g2]]
            if held in (b1, b2) and b1 != b2 and g1 not in self._robot_geoms and g2 not in self._robot_geoms \
                    and abs(contact.frame[2]) > SUPPORT_NORMAL_Z:
                return True
        return False

    def _collision(self, carrying: int | None) -> str | None:
        """What an arm link touches that is not the arm, or what the box `carrying` touches, as
        "A touched B"; None when nothing does."""
        env = self.env
        data = env.sim.data._data
        model = env.sim.model._model
        held_body = env.box_body_ids[carrying] if carrying is not None else -1
        for k in range(data.ncon):
            g1, g2 = data.contact[k].geom1, data.contact[k].geom2
            r1, r2 = g1 in self._robot_geoms, g2 in self._robot_geoms
            b1, b2 = model.geom_bodyid[g1], model.geom_bodyid[g2]
            if r1 != r2:
                link, other = (b1, b2) if r1 else (b2, b1)
                return f"{model.body(link).name} touched {model.body(other).name}"
            if held_body >= 0:
                root1, root2 = model.body_rootid[b1], model.body_rootid[b2]
                if held_body in (root1, root2) and root1 != root2:
                    other = b2 if root1 == held_body else b1
                    return f"the carried box touched {model.body(other).name}"
        return None


class ArmExecutor(PlacementExecutor):
    """The OSC pose executor: Cartesian servoing toward each phase's goal, recomputed every step."""

    def __init__(self, env: Palletize, config: MotionConfig = MotionConfig(),
                 on_step: Callable[[np.ndarray], None] | None = None,
                 stepper: Callable[[np.ndarray], object] | None = None) -> None:
        """`stepper` replaces `env.step` (e.g. a DataCollectionWrapper's step, to record a demo)."""
        arm = env.robots[0].part_controllers["right"]
        if getattr(arm, "name", None) != "OSC_POSE" or getattr(arm, "input_type", None) != "delta":
            raise PalletError(f"the arm executor sends OSC_POSE delta actions; the arm controller is "
                              f"{getattr(arm, 'name', type(arm).__name__)} ({getattr(arm, 'input_type', '?')} input)")
        super().__init__(env, on_step, stepper)
        self.config = config

    def _carry(self, body: int, placed: PlacedBox, planned: np.ndarray) -> None:
        env, cfg = self.env, self.config
        height = env.boxes[body].phys.height
        top = env.box_top_center(body)
        # Travel above the pile, the buffer box and the robot's mount (the base sits on it).
        travel_z = max(self._pile_top(), top[2], env.robots[0].base_pos[2]) + height + cfg.clearance
        yaw0 = self._eef_yaw()
        self._move("approach", np.array([*env.eef_pos[:2], travel_z]), yaw0, tol=cfg.waypoint_tol)
        for waypoint in self._arc(np.array([top[0], top[1], travel_z])):
            self._move("approach", waypoint, yaw0, tol=cfg.waypoint_tol)
        self._move("approach", np.array([top[0], top[1], travel_z]), yaw0)
        self._move("descend", top + np.array([0.0, 0.0, 0.03]), yaw0, tol=cfg.waypoint_tol)
        self._move("descend", top + np.array([0.0, 0.0, 0.002]), yaw0, slow=True,
                   until=lambda: env.box_under_cup() == body)
        self._hold(True, cfg.grasp_steps)
        if env.held != body:
            raise ArmFailure("grasp failed", "grasp")
        self._move("lift", np.array([top[0], top[1], travel_z]), yaw0, carrying=body)
        box_yaw = _yaw_of(env.sim.data._data.xmat[env.box_body_ids[body]].reshape(3, 3))
        target_yaw = np.pi / 2 if placed.orientation == 1 else 0.0
        yaw1 = yaw0 + _wrap_half_turn(target_yaw - box_yaw)
        self._move("rotate", np.array([top[0], top[1], travel_z]), yaw1, carrying=body)
        # Aim the box, not the cup: the seal need not be centred exactly.
        offset = env.eef_pos - env.box_pose(body)[:3]
        target = env.pallet_to_world(planned[:3]) + offset
        for waypoint in self._arc(np.array([target[0], target[1], travel_z])):
            self._move("move", waypoint, yaw1, carrying=body, tol=cfg.waypoint_tol)
        self._move("move", np.array([target[0], target[1], travel_z]), yaw1, carrying=body)
        # Full speed down to just above the slot, slowly only for the last `lower_gap` (the whole
        # way down at the slow speed made "lower" the longest phase of a placement).
        touchdown = lambda: self._touchdown(body)  # noqa: E731
        self._move("lower", target + np.array([0.0, 0.0, GAP_M + cfg.lower_gap]), yaw1, carrying=body,
                   contact_ok=True, tol=cfg.lower_tol, until=touchdown)
        self._move("lower", target + np.array([0.0, 0.0, GAP_M]), yaw1, carrying=body, slow=True,
                   contact_ok=True, until=touchdown)
        self._hold(False, cfg.release_steps)
        self._move("retreat", np.array([target[0], target[1], travel_z]), yaw1, contact_ok=True)
        self._settle(body, cfg.settle_steps, cfg.calm_speed)

    # ---- motion primitives -----------------------------------------------------------------
    def _arc(self, goal: np.ndarray) -> list[np.ndarray]:
        """Waypoints from the eef to `goal` around the robot base (polar interpolation), so a carried
        box swings around the arm instead of cutting across it."""
        base = self.env.robots[0].base_pos[:2]
        start = self.env.eef_pos
        r0, r1 = np.linalg.norm(start[:2] - base), np.linalg.norm(goal[:2] - base)
        a0 = np.arctan2(*(start[:2] - base)[::-1])
        a1 = np.arctan2(*(goal[:2] - base)[::-1])
        turn = (a1 - a0 + np.pi) % (2 * np.pi) - np.pi
        count = max(1, int(np.ceil(abs(turn) * max(r0, r1) / self.config.waypoint_spacing)))
        points = []
        for k in range(1, count):
            f = k / count
            r, a = r0 + f * (r1 - r0), a0 + f * turn
            points.append(np.array([base[0] + r * np.cos(a), base[1] + r * np.sin(a), goal[2]]))
        return points

    def _pile_top(self) -> float:
        env = self.env
        tops = [env.box_top_center(i)[2] for i in env.pallet_bodies]
        return max(tops, default=env.pallet_origin[2])

    def _eef_yaw(self) -> float:
        mat = self.env.eef_mat @ DOWN.T
        return _yaw_of(mat)

    def _action(self, target: np.ndarray, yaw: float, slow: bool, grip: bool,
                integral: np.ndarray | None = None) -> tuple[np.ndarray, float, float]:
        """OSC delta action toward (target, yaw): PI on position, P on orientation, plus the grip bit."""
        env, cfg = self.env, self.config
        err = target - env.eef_pos
        limit = cfg.slow_pos_action if slow else cfg.max_pos_action
        if integral is not None:
            if np.linalg.norm(err) < 0.02:  # integrate only near the goal (no wind-up while travelling)
                integral += err
            err_i = cfg.integral_gain * integral
        else:
            err_i = 0.0
        pos = np.clip((cfg.gain * err + err_i) / 0.05, -limit, limit)
        goal = T.euler2mat(np.array([0.0, 0.0, yaw])) @ DOWN
        rot_err = T.quat2axisangle(T.mat2quat(goal @ env.eef_mat.T))
        rot = np.clip(cfg.gain * rot_err / 0.5, -cfg.max_rot_action, cfg.max_rot_action)
        action = np.concatenate([pos, rot, np.zeros(env.action_dim - 7), [1.0 if grip else -1.0]])
        return action, float(np.linalg.norm(err)), float(np.linalg.norm(rot_err))

    def _move(self, phase: str, target: np.ndarray, yaw: float, carrying: int | None = None, slow: bool = False,
              contact_ok: bool = False, tol: float | None = None, until: Callable[[], bool] | None = None) -> None:
        """Servo the eef to (target, yaw) within `tol`, or until `until()` holds; ArmFailure otherwise."""
        cfg = self.config
        self.phase = phase
        tol = cfg.pos_tol if tol is None else tol
        integral = np.zeros(3)
        for _ in range(cfg.phase_steps):
            action, pos_err, rot_err = self._action(target, yaw, slow, carrying is not None, integral)
            if (pos_err < tol and rot_err < max(cfg.yaw_tol, tol)) or (until is not None and until()):
                return
            self._step(action)
            if carrying is not None and self.env.held != carrying:
                raise ArmFailure("grasp lost", phase)
            hit = self._collision(None if contact_ok else carrying)
            if hit is not None:
                raise ArmFailure("collision", phase, hit)
        raise ArmFailure("unreachable", phase)

    def _hold(self, grip: bool, steps: int, phase: str | None = None) -> None:
        env = self.env
        self.phase = phase or ("grasp" if grip else "release")
        for _ in range(steps):
            action, _, _ = self._action(env.eef_pos, self._eef_yaw(), True, grip)
            action[:6] = 0.0
            self._step(action)


def executor_for(env: Palletize, on_step: Callable[[np.ndarray], None] | None = None,
                 stepper: Callable[[np.ndarray], object] | None = None) -> PlacementExecutor:
    """The executor the env's arm controller serves: `JointPathExecutor` for absolute JOINT_POSITION
    control (`pallet_suite.arm.joint_executor.joint_controller_config`), `ArmExecutor` otherwise."""
    from pallet_suite.arm.joint_executor import JointPathExecutor, is_joint_controlled  # imports this module

    if is_joint_controlled(env):
        return JointPathExecutor(env, on_step=on_step, stepper=stepper)
    return ArmExecutor(env, on_step=on_step, stepper=stepper)
