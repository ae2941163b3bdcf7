"""`Palletize`: a single arm with a suction cup moves boxes from a buffer table onto a pallet.

Built from the shared physics: every box is `pallet_suite.physics.scene.box_body_xml` (the same
crush lid, densities and friction as the teleport oracle) and robosuite's global options equal
`OPTION_ATTRS`, so a box carried and released by the arm settles as a teleported one does.

Layout (world frame, metres): the cell geometry of the scenario's arm (`scenario.arm`, a calibration
of `pallet_suite.motion.geometry`; a scenario without an arm gets the bundled `cell`) places the
pallet and the buffer slots relative to the robot base, and the world pose of each is the robot
base pose plus that offset, so the arm meets them exactly where the reach model
(`pallet_suite.motion.reach`) plans for. The pallet's (0, 0) corner on its top face is
`pallet_origin` (the teleport oracle's frame, axes along the world's); each buffer slot stands on a
table of its height. A scenario with more buffer entries than the cell has slots gets the extra
slots on the arc of the cell's last slot around the base, turning away from the pallet (the reach
model refuses such a scenario, so only the OSC executor serves them). The cell's robot (a UR5e for
`cell`) starts at the cell's home pose. Boxes not yet delivered wait off-scene and are put on their
slot when it frees up (the infeed conveyor).

Action: the arm controller's action (OSC pose by default) plus one grip channel: > 0 turns the
vacuum on. Vacuum is a weld equality between the eef body and a box, switched on when the cup face
is within `SEAL_GAP` of a box top inside its footprint, off when the channel goes <= 0. While a box
is held its weight and inertia are carried through the arm's joints (payload compensation, as a UR
controller does with its payload setting), since robosuite's controllers model the arm alone.

Targets: every placement has a target, the planned pose of one buffer box (`set_target`, which the
arm executor calls for each planner decision; otherwise `target_planner` picks one at reset and
after each committed placement). Reward, success and the `target` observables refer to it.
"""
from __future__ import annotations

from collections import OrderedDict
from pathlib import Path
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
from numpy.typing import ArrayLike
from robosuite.controllers import load_composite_controller_config
from robosuite.environments.manipulation.manipulation_env import ManipulationEnv
from robosuite.models.tasks import ManipulationTask
from robosuite.utils.mjcf_utils import string_to_array
from robosuite.utils.observables import Observable, sensor

import pallet_suite.arm.models  # noqa: F401  (registers SuctionGripper with robosuite)
from pallet_suite.arm.models import CrushableBox, PalletArena
from pallet_suite.arm.targets import TargetPlanner, make_target_planner, planned_pose
from pallet_suite.errors import PalletError
from pallet_suite.motion.geometry import CellGeometry, load_cell_geometry
from pallet_suite.pallet import PalletState, PlacedBox
from pallet_suite.render import box_colour
from pallet_suite.physics.oracle import up_axis
from pallet_suite.physics.scene import GRAVITY, OPTION_ATTRS, box_physics
from pallet_suite.planners.base import Placement, PlanningState
from pallet_suite.scenario import ARM_PRESET, Scenario, resolve_scenario

SEAL_GAP = 0.01          # m: cup face to box top distance at which the vacuum seals
DEFAULT_CELL = "cell"    # the cell geometry of a scenario that names no arm
SLOT_MARGIN = 0.05       # m: between two buffer slots' widest boxes, and around a box on its table
PARK = np.array([-3.0, 3.0, 0.0])   # head of the infeed queue (off-scene)
PARK_PITCH = 0.5
CALM_SPEED = 0.02        # m/s: a released box slower than this has come to rest


def rectangles_overlap(centre_a: ArrayLike, half_a: ArrayLike, yaw_a: float, centre_b: ArrayLike, half_b: ArrayLike,
                       yaw_b: float) -> bool:
    """Whether two rectangles in the plane (centre, half sizes along their own axes, yaw in rad) share area:
    no separating axis among the four edge normals (touching edges do not count)."""
    def axes(yaw: float) -> np.ndarray:
        return np.array([[np.cos(yaw), np.sin(yaw)], [-np.sin(yaw), np.cos(yaw)]])

    frames = ((np.asarray(centre_a, float), np.asarray(half_a, float), axes(yaw_a)),
              (np.asarray(centre_b, float), np.asarray(half_b, float), axes(yaw_b)))
    gap = frames[1][0] - frames[0][0]
    for normal in np.vstack([frames[0][2], frames[1][2]]):
        reach = sum(float(np.abs(own @ normal) @ half) for _, half, own in frames)
        if abs(float(gap @ normal)) >= reach - 1e-12:
            return False
    return True


def _motor_limits(model: mujoco.MjModel, dofs: np.ndarray) -> np.ndarray:
    """The torque limit (N m) of the motor driving each of the arm's `dofs`; PalletError for a joint that no
    torque-limited joint motor drives (the torque report would have no limit to judge by)."""
    limits = []
    for dof in dofs:
        joint = model.dof_jntid[dof]
        drives = np.flatnonzero((model.actuator_trntype == mujoco.mjtTrn.mjTRN_JOINT)
                                & (model.actuator_trnid[:, 0] == joint))
        if len(drives) != 1 or not model.actuator_ctrllimited[drives[0]]:
            raise PalletError(f"arm joint {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, joint)} has no single "
                              "torque-limited motor")
        limits.append(abs(model.actuator_gear[drives[0], 0]) * np.abs(model.actuator_ctrlrange[drives[0]]).max())
    return np.array(limits)


def _checked_order(order: list[int] | None, count: int) -> list[int] | None:
    """`arrival_order` as given (None: a seeded random order at each reset); PalletError unless it
    names each of the `count` boxes once."""
    if order is not None and sorted(order) != list(range(count)):
        raise PalletError(f"arrival_order must name each of the {count} boxes once, got {list(order)}")
    return None if order is None else [int(i) for i in order]


def as_scenario(scenario: str | Path | dict | Scenario | None = None, preset: str | None = None) -> Scenario:
    """The task's Scenario by `pallet_suite.scenario.resolve_scenario`'s rule (a bundled name or file, a
    mapping or a Scenario; both given is an error), defaulting to the arm's preset, `real`."""
    return resolve_scenario(preset, scenario, default=ARM_PRESET)


class Palletize(ManipulationEnv):
    """
    This class corresponds to the palletizing task for a single robot arm with a suction cup: carry
    the scenario's boxes one at a time from the buffer table to their planned poses on the pallet
    without toppling the pile. See the module docstring for the layout, the action and the targets.

    Args:
        robots (str): one single-arm robot ("UR5e", "Panda", ...). A list of several, or a two-arm
            robot, is refused with a PalletError.
        preset (str): scenario preset name ("real", "paper", "quick"), as the gym env takes it.
        scenario (str, Path, dict or Scenario): the scenario itself, a mapping, a YAML file or a
            preset name. Give one of `preset`/`scenario`; neither means the `real` preset.
        reward_scale (None or float): scales the normalized reward (max 1 per step) by this amount;
            None leaves it unnormalized (same values here, since every stage is already <= 1).
        reward_shaping (bool): True for the staged dense reward below, False for the sparse one.
        target_planner (str or Planner): who picks the target when `set_target` has not: a
            planner name ("dbl", "heightmap-min", "greedy", ...) or a Planner. Default "dbl".
        chain_placements (bool): when True, a finished placement (success) is committed to the
            pallet and the next target is picked, so one episode stacks many boxes (done when all
            are on the pallet, unless `ignore_done`). When False, the caller commits
            (`commit_placement`), as the deployment check does after judging the pile.
        arrival_order (None or list of int): the order in which the infeed delivers the scenario's
            boxes (indices into `scenario.boxes`), as `pallet deploy --plan` needs; None: a seeded
            random order at each reset.
        controller_configs (None, str or dict): robosuite composite controller config, or a name
            for `load_composite_controller_config` ("BASIC", default) or a path to its JSON file.
        Other arguments are robosuite's; the defaults are headless, no cameras, OSC pose control.

    Reward (per step, in [0, 1] before `reward_scale`):

        Sparse (`reward_shaping=False`): 1.0 when `_check_success()`, else 0.

        Dense (`reward_shaping=True`): the largest of the staged rewards, times the pile factor:

            - Reaching: in [0, 0.1], 0.1 * (1 - tanh(10 d)), d the distance (m) from the cup to
              the top centre of the target box, while it is not held
            - Grasping: 0.25 while the vacuum holds the target box
            - Carrying: in [0.25, 0.5], 0.25 + 0.25 * (1 - tanh(5 d)) while held, d the distance (m)
              from the box to its planned pose
            - Placing: 0.75 once released at its planned pose (within the scenario's drift, sink and
              tilt thresholds), still moving
            - Done: 1.0 when `_check_success()`

            Pile factor: the fraction of the boxes already on the pallet that still stand within
            the scenario's drift and tilt thresholds of their committed poses (1 on an empty
            pallet), so knocking the pile over costs reward at every stage.

        The staged terms can be read one by one from `staged_rewards()`.
    """

    def __init__(self, robots="UR5e", preset: str | None = None, scenario: str | Path | dict | Scenario | None = None,
                 reward_scale: float | None = 1.0, reward_shaping: bool = True,
                 target_planner: str | TargetPlanner = "dbl", chain_placements: bool = False,
                 arrival_order: list[int] | None = None, env_configuration="default",
                 controller_configs=None, gripper_types="SuctionGripper", base_types="default",
                 initialization_noise=None, use_camera_obs=False, has_renderer=False,
                 has_offscreen_renderer=False, render_camera="frontview", render_collision_mesh=False,
                 render_visual_mesh=True, render_gpu_device_id=-1, control_freq=20, lite_physics=True,
                 horizon=100000, ignore_done=True, hard_reset=False, camera_names="frontview",
                 camera_heights=240, camera_widths=320, camera_depths=False, camera_segmentations=None,
                 renderer="mjviewer", renderer_config=None, seed=None):
        names = [robots] if isinstance(robots, str) else list(robots)
        if len(names) != 1:
            raise PalletError(f"Palletize takes one single-arm robot, got {len(names)}: {names}")
        self.scenario = as_scenario(scenario, preset)
        if self.scenario.catalog_draw is not None:
            raise PalletError(f"scenario '{self.scenario.name}' draws a new catalog every episode (catalog_draw), "
                              "a training distribution; the arm builds a fixed catalog: give a scenario without it")
        self.box_types = self.scenario.boxes
        self.arrival_order = _checked_order(arrival_order, len(self.box_types))
        self.reward_scale, self.reward_shaping = reward_scale, reward_shaping
        self.chain_placements = chain_placements
        self.target_planner = make_target_planner(target_planner, self.scenario)
        self.geometry = self._cell_geometry()
        if controller_configs is None or isinstance(controller_configs, str):
            controller_configs = load_composite_controller_config(controller=controller_configs or "BASIC",
                                                                  robot=names[0])
        self.held: int | None = None
        self.target: PlacedBox | None = None
        self.target_body: int | None = None
        self.target_pose = np.zeros(8)
        super().__init__(robots=robots, env_configuration=env_configuration, controller_configs=controller_configs,
                         base_types=base_types, gripper_types=gripper_types,
                         initialization_noise=initialization_noise, use_camera_obs=use_camera_obs,
                         has_renderer=has_renderer, has_offscreen_renderer=has_offscreen_renderer,
                         render_camera=render_camera, render_collision_mesh=render_collision_mesh,
                         render_visual_mesh=render_visual_mesh, render_gpu_device_id=render_gpu_device_id,
                         control_freq=control_freq, lite_physics=lite_physics, horizon=horizon,
                         ignore_done=ignore_done, hard_reset=hard_reset, camera_names=camera_names,
                         camera_heights=camera_heights, camera_widths=camera_widths, camera_depths=camera_depths,
                         camera_segmentations=camera_segmentations, renderer=renderer,
                         renderer_config=renderer_config, seed=seed)

    # ---- layout --------------------------------------------------------------------------
    def _cell_geometry(self) -> CellGeometry:
        """The cell geometry of the scenario's arm (the bundled `cell` without one); PalletError when its
        grid or its pallet's axes do not fit the scenario or the task."""
        scenario = self.scenario
        geometry = load_cell_geometry(scenario.arm or DEFAULT_CELL)
        cell = scenario.resolution * scenario.metres_per_unit
        if not np.isclose(geometry.metres_per_cell, cell, rtol=1e-6):
            raise PalletError(f"cell geometry '{scenario.arm or DEFAULT_CELL}' has {geometry.metres_per_cell} m per "
                              f"grid cell, scenario '{scenario.name}' {cell:g} m ({scenario.resolution} "
                              f"{scenario.unit}): the pallet would not be where the planner's grid is")
        if not np.isclose(geometry.pallet.yaw, 0.0, atol=1e-9):
            raise PalletError(f"cell geometry '{scenario.arm or DEFAULT_CELL}' turns its pallet by "
                              f"{np.degrees(geometry.pallet.yaw):g} deg; the robosuite task lays the pallet's "
                              "axes along the robot base's")
        return geometry

    def _layout(self, base_pos: np.ndarray, base_rot: np.ndarray) -> None:
        """World positions of the pallet corner, the buffer slots and their tables, from the robot base pose
        (`base_pos`, rotation `base_rot`) and the cell geometry."""
        scenario, geometry = self.scenario, self.geometry
        if not np.allclose(base_rot[:2, :2] @ [1.0, 0.0], [1.0, 0.0], atol=1e-9) or \
                not np.allclose(base_rot[:, 2], [0.0, 0.0, 1.0], atol=1e-9):
            raise PalletError("the robosuite task keeps the robot base upright and facing +x")
        self.pallet_size_m = np.array(scenario.pallet_size) * scenario.metres_per_unit
        self.pallet_origin = base_pos + geometry.pallet.origin
        frames = [(slot.origin, slot.yaw) for slot in geometry.buffer_slots[:scenario.buffer_size]]
        phys = [box_physics(scenario, box, 0) for box in self.box_types]
        half = max(max(p.half_size[:2]) for p in phys) * np.sqrt(2)  # a box's reach from its centre, any yaw
        last, yaw = geometry.buffer_slots[-1].origin, geometry.buffer_slots[-1].yaw
        radius, angle = np.hypot(*last[:2]), np.arctan2(last[1], last[0])
        centre = geometry.pallet.to_base([*self.pallet_size_m / 2, 0.0])
        away = np.sign((angle - np.arctan2(centre[1], centre[0]) + np.pi) % (2 * np.pi) - np.pi) or 1.0
        for k in range(1, scenario.buffer_size - len(frames) + 1):
            turn = angle + away * k * (2 * half + SLOT_MARGIN) / max(radius, 1e-9)
            frames.append((np.array([radius * np.cos(turn), radius * np.sin(turn), last[2]]), yaw))
        self.slot_positions = np.array([base_pos + origin for origin, _ in frames])
        self.slot_yaws = np.array([slot_yaw for _, slot_yaw in frames])
        # Boxes arrive square to their slot, so a table need only hold the largest footprint that way round.
        self.table_half_size = np.max([p.half_size[:2] for p in phys], axis=0) + SLOT_MARGIN / 2
        self._check_tables_clear_the_pallet()

    def _check_tables_clear_the_pallet(self) -> None:
        """PalletError when a buffer table rising above the pallet top reaches over the pallet: a box placed
        under the table's top there would be stopped by the table (the planner's pallet is free space)."""
        pallet_half = self.pallet_size_m / 2
        pallet_centre = self.pallet_origin[:2] + pallet_half
        for k, (slot, yaw) in enumerate(zip(self.slot_positions, self.slot_yaws)):
            if slot[2] <= self.pallet_origin[2]:
                continue
            if rectangles_overlap(pallet_centre, pallet_half, 0.0, slot[:2], self.table_half_size, float(yaw)):
                size = 2 * self.table_half_size * 100
                raise PalletError(
                    f"buffer slot {k}'s table ({size[0]:.0f} x {size[1]:.0f} cm, for the scenario's largest boxes "
                    f"plus {SLOT_MARGIN * 100:.0f} cm) reaches over the pallet in cell geometry "
                    f"'{self.scenario.arm or DEFAULT_CELL}': its boxes are too large for that slot")

    def pallet_to_world(self, pos) -> np.ndarray:
        """World position of a point given in the pallet (teleport oracle) frame."""
        return np.asarray(pos, dtype=float) + self.pallet_origin

    # ---- model ---------------------------------------------------------------------------
    def _load_model(self) -> None:
        super()._load_model()
        if len(self.robots[0].arms) != 1:  # e.g. Baxter, GR1: the suction cell has a single tool
            raise PalletError(f"Palletize takes a single-arm robot; {self.robot_names[0]} has "
                              f"{len(self.robots[0].arms)} arms")
        robot = self.robots[0]
        robot.robot_model.set_base_xpos([0.0, 0.0, 0.0])
        root = robot.robot_model.worldbody.find(f"./body[@name='{robot.robot_model.root_body}']")
        quat = string_to_array(root.get("quat", "1 0 0 0"))
        base_rot = np.zeros(9)
        mujoco.mju_quat2Mat(base_rot, quat / np.linalg.norm(quat))
        self._layout(string_to_array(root.get("pos", "0 0 0")), base_rot.reshape(3, 3))
        if self.robot_names[0].lower() == self.geometry.robot:
            robot.init_qpos = self.geometry.home.copy()  # every planned placement starts and ends there
        arena = PalletArena(self.pallet_origin, self.pallet_size_m, self.slot_positions, self.table_half_size,
                            self.slot_yaws, self.scenario.pallet_friction)
        arena.set_origin([0, 0, 0])
        self.boxes = []
        for i, box in enumerate(self.box_types):
            rgba = box_colour(box, self.scenario.box_types)
            self.boxes.append(CrushableBox(f"b{i}", box_physics(self.scenario, box, 0), rgba))
        self.model = ManipulationTask(mujoco_arena=arena, mujoco_robots=[r.robot_model for r in self.robots],
                                      mujoco_objects=self.boxes)
        eef = self.robots[0].gripper["right"].important_sites["grip_site"]
        self._eef_site_name = eef
        eef_body = self.robots[0].gripper["right"].naming_prefix + "eef"
        for obj in self.boxes:
            self.model.equality.append(ET.Element("weld", name=f"{obj.name}_vacuum", body1=eef_body,
                                                  body2=obj.body_name, active="false",
                                                  solref="0.01 1"))
        self._eef_body_name = eef_body

    def _setup_references(self) -> None:
        super()._setup_references()
        model = self.sim.model._model
        self.box_body_ids = np.array([model.body(b.body_name).id for b in self.boxes])
        self.box_qpos_adr = np.array([model.jnt_qposadr[model.joint(b.free_joint).id] for b in self.boxes])
        self.box_dof_adr = np.array([model.jnt_dofadr[model.joint(b.free_joint).id] for b in self.boxes])
        self.box_crush_adr = np.array([model.jnt_qposadr[model.joint(b.crush_joint).id] for b in self.boxes])
        self.box_crush_dof = np.array([model.jnt_dofadr[model.joint(b.crush_joint).id] for b in self.boxes])
        self.weld_ids = np.array([model.equality(f"{b.name}_vacuum").id for b in self.boxes])
        self.eef_body_id = model.body(self._eef_body_name).id
        self.eef_site_id = model.site(self._eef_site_name).id
        self.arm_dofs = np.array(self.robots[0]._ref_joint_vel_indexes)
        self.box_masses = np.array([model.body_subtreemass[i] for i in self.box_body_ids])
        self.arm_torque_limits = _motor_limits(model, self.arm_dofs)
        self.arm_joint_names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, model.dof_jntid[d])
                                for d in self.arm_dofs]
        self.torque_peak = np.zeros(len(self.arm_dofs))
        self.holding_torque = np.zeros(len(self.arm_dofs))
        self.check_options()

    def check_options(self) -> None:
        """Raise if robosuite's global physics options differ from the shared OPTION_ATTRS."""
        opt = self.sim.model._model.opt
        expected = {"timestep": opt.timestep, "impratio": opt.impratio, "density": opt.density,
                    "viscosity": opt.viscosity}
        for key, value in expected.items():
            if abs(float(OPTION_ATTRS[key]) - value) > 1e-12:
                raise PalletError(f"robosuite option {key}={value} differs from the shared physics "
                                  f"({OPTION_ATTRS[key]}); arm and teleport verdicts would disagree")
        if opt.cone != mujoco.mjtCone.mjCONE_ELLIPTIC or opt.integrator != mujoco.mjtIntegrator.mjINT_EULER:
            raise PalletError("robosuite cone/integrator differ from the shared physics options")

    # ---- episode -------------------------------------------------------------------------
    def _reset_internal(self) -> None:
        super()._reset_internal()
        data = self.sim.data._data
        data.eq_active[self.weld_ids] = 0
        data.qfrc_applied[:] = 0.0
        self.held = None
        self.pallet = PalletState(self.scenario)
        self.pallet_bodies: list[int] = []
        # The infeed queue is physical: waiting boxes stand in a row at PARK in arrival order, and
        # the buffer is what stands on the table slots. Everything the buffer does follows from
        # the simulation state, so replaying a demo's actions reproduces every delivery.
        order = self.arrival_order if self.arrival_order is not None else self.rng.permutation(len(self.boxes))
        for rank, i in enumerate(order):
            self.set_box_pose(i, PARK + np.array([-PARK_PITCH * rank, 0.0, 0.0]))
        self.sim.forward()
        self._infeed()
        self.sim.forward()
        self.target_planner.reset(self.rng.integers(2**31))
        self._pick_target()

    def set_box_pose(self, index: int, pos, quat=(1.0, 0.0, 0.0, 0.0), crush: float = 0.0) -> None:
        """Teleport box `index` (bottom-centre position, world frame) and zero its velocity."""
        data = self.sim.data._data
        adr, dof = self.box_qpos_adr[index], self.box_dof_adr[index]
        data.qpos[adr:adr + 3] = pos
        data.qpos[adr + 3:adr + 7] = quat
        data.qpos[self.box_crush_adr[index]] = crush
        data.qvel[dof:dof + 6] = 0.0
        data.qvel[self.box_crush_dof[index]] = 0.0

    def _queue(self) -> list[int]:
        """Waiting boxes, next first."""
        data = self.sim.data._data
        xs = data.qpos[self.box_qpos_adr]
        waiting = [i for i in range(len(self.boxes)) if xs[i] < PARK[0] + PARK_PITCH / 2]
        return sorted(waiting, key=lambda i: -xs[i])

    def _slot_box(self, slot: int) -> int | None:
        data = self.sim.data._data
        for i in range(len(self.boxes)):
            pos = data.qpos[self.box_qpos_adr[i]:self.box_qpos_adr[i] + 3]
            if np.linalg.norm(pos[:2] - self.slot_positions[slot][:2]) < 0.03 and \
                    abs(pos[2] - self.slot_positions[slot][2]) < 0.02:
                return i
        return None

    def _infeed(self) -> None:
        """The conveyor: while nothing is held, put the next waiting box on every empty slot."""
        if self.held is not None:
            return
        queue = self._queue()
        delivered = False
        for slot in range(self.scenario.buffer_size):
            if queue and self._slot_box(slot) is None:
                yaw = self.slot_yaws[slot]
                self.set_box_pose(queue.pop(0), self.slot_positions[slot] + np.array([0.0, 0.0, 0.0005]),
                                  (np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)))
                delivered = True
        if delivered:  # body poses follow at once, so a pick planned before the next step sees the new box
            mujoco.mj_kinematics(self.sim.model._model, self.sim.data._data)

    def _post_action(self, action):
        reward, done, info = super()._post_action(action)
        self._infeed()
        if self.chain_placements and self.target is not None and self._check_success():
            self.commit_placement(self.target, self.target_body)
            done = done or (self.remaining == 0 and not self.ignore_done)
        info["placed"] = len(self.pallet.placed)
        return reward, done, info

    # ---- targets -------------------------------------------------------------------------
    def set_target(self, placement: Placement) -> PlacedBox:
        """Aim at `placement` (buffer slot, orientation, cell); PalletError for an empty slot,
        PlacementError if the box does not fit there."""
        buffer = self.buffer
        box = buffer[placement.slot] if 0 <= placement.slot < len(buffer) else None
        if box is None:
            raise PalletError(f"buffer slot {placement.slot} is empty")
        placed = self.pallet.candidate(box, placement.orientation, *placement.cell)
        self.target, self.target_body = placed, self.buffer_bodies[placement.slot]
        self.target_pose = planned_pose(self.pallet, placed)
        return placed

    def _pick_target(self) -> None:
        """Let `target_planner` choose the next target (none when the buffer is empty or it does not fit)."""
        self.target, self.target_body = None, None
        if all(b is None for b in self.buffer):
            return
        try:
            self.set_target(self.target_planner.plan(PlanningState(self.pallet, self.buffer)))
        except PalletError:
            self.target, self.target_body = None, None

    @property
    def buffer_bodies(self) -> tuple[int | None, ...]:
        """Box index on each buffer slot (None for an empty slot)."""
        return tuple(self._slot_box(k) for k in range(self.scenario.buffer_size))

    @property
    def buffer(self) -> tuple:
        """The buffer as Box types (None for an empty slot), what a planner sees."""
        return tuple(None if i is None else self.box_types[i] for i in self.buffer_bodies)

    @property
    def remaining(self) -> int:
        """Boxes not yet on the pallet: waiting, on the buffer table, or held."""
        return len(self.boxes) - len(self.pallet_bodies)

    # ---- box state -----------------------------------------------------------------------
    def box_pose(self, index: int) -> np.ndarray:
        """World pose of box `index`: bottom-centre position, quaternion (w, x, y, z), lid crush (m)."""
        data = self.sim.data._data
        adr = self.box_qpos_adr[index]
        return np.concatenate([data.qpos[adr:adr + 7], [data.qpos[self.box_crush_adr[index]]]])

    def box_top_center(self, index: int) -> np.ndarray:
        data = self.sim.data._data
        body = self.box_body_ids[index]
        height = 2 * self.boxes[index].phys.half_size[2] + data.qpos[self.box_crush_adr[index]]
        return data.xpos[body] + data.xmat[body].reshape(3, 3)[:, 2] * height

    @property
    def eef_pos(self) -> np.ndarray:
        return np.array(self.sim.data._data.site_xpos[self.eef_site_id])

    @property
    def eef_mat(self) -> np.ndarray:
        return np.array(self.sim.data._data.site_xmat[self.eef_site_id]).reshape(3, 3)

    def oracle_pose(self, index: int, orientation: int) -> np.ndarray:
        """Pose of box `index` in the teleport oracle's convention: pallet frame, and the yaw of
        orientation 1 taken out (the oracle builds that box with swapped x/y sizes instead)."""
        pose = self.box_pose(index)
        pose[:3] -= self.pallet_origin
        if orientation == 1:
            quat = np.zeros(4)
            mujoco.mju_mulQuat(quat, pose[3:7], np.array([np.cos(-np.pi / 4), 0.0, 0.0, np.sin(-np.pi / 4)]))
            pose[3:7] = quat
        return pose

    def commit_placement(self, placed: PlacedBox, body: int) -> None:
        """Adopt the arm's settled poses as the pallet state, add `placed` (bookkeeping only) and
        let `target_planner` pick the next target."""
        for row, index in enumerate(self.pallet_bodies):
            self.pallet.poses[row] = self.oracle_pose(index, self.pallet.placed[row].orientation)
        self.pallet.add(placed, self.oracle_pose(body, placed.orientation))
        self.pallet_bodies.append(body)
        self._pick_target()

    # ---- action: arm controller + vacuum ---------------------------------------------------
    @property
    def action_spec(self):
        low, high = super().action_spec
        return np.concatenate([low, [-1.0]]), np.concatenate([high, [1.0]])

    @property
    def action_dim(self) -> int:
        return self._action_dim + 1

    def _pre_action(self, action, policy_step=False) -> None:
        """Arm part to the robot's controller; grip bit to the vacuum (once per control step)."""
        if policy_step:
            action = np.asarray(action, dtype=float)
            if len(action) != self.action_dim:
                raise PalletError(f"Palletize expects {self.action_dim} action entries (arm + grip), got {len(action)}")
        self.robots[0].control(action[:-1], policy_step=policy_step)
        if policy_step:
            self._update_vacuum(action[-1] > 0)
        self._compensate_payload()
        np.maximum(self.torque_peak, np.abs(self.holding_torque), out=self.torque_peak)

    def take_torque_peak(self) -> np.ndarray:
        """Each arm joint's largest holding torque since the last call, as a share of its motor's limit; resets
        the peak. The holding torque (`_compensate_payload`) is what the motors must give to hold the arm and
        the held box on the path at its speed: all a real arm needs where it stands still (at the pick, the
        place, the waypoints, where the peak usually is); its accelerations add to it or take from it on the
        way. robosuite applies the held box's share beside the motors, so a simulated arm carries a box whose
        holding torque is over 1 (past a motor's limit) where a real one could not."""
        peak, self.torque_peak = self.torque_peak / self.arm_torque_limits, np.zeros(len(self.arm_dofs))
        return peak

    def _update_vacuum(self, on: bool) -> None:
        data = self.sim.data._data
        if not on:
            if self.held is not None:
                data.eq_active[self.weld_ids[self.held]] = 0
                self.held = None
            return
        if self.held is not None:
            return
        index = self.box_under_cup()
        if index is None:
            return
        model = self.sim.model._model
        eq = self.weld_ids[index]
        # relpose = pose of the box frame in the eef frame at the moment the seal forms.
        eef_pos, eef_quat = data.xpos[self.eef_body_id], data.xquat[self.eef_body_id]
        box_body = self.box_body_ids[index]
        inv = np.zeros(4)
        mujoco.mju_negQuat(inv, eef_quat)
        rel_pos = np.zeros(3)
        mujoco.mju_rotVecQuat(rel_pos, data.xpos[box_body] - eef_pos, inv)
        rel_quat = np.zeros(4)
        mujoco.mju_mulQuat(rel_quat, inv, data.xquat[box_body])
        model.eq_data[eq, 0:3] = 0.0
        model.eq_data[eq, 3:6] = rel_pos
        model.eq_data[eq, 6:10] = rel_quat
        model.eq_data[eq, 10] = 1.0
        data.eq_active[eq] = 1
        self.held = index

    def box_under_cup(self) -> int | None:
        """The box whose top face the cup is on (within SEAL_GAP, inside the footprint), if any."""
        cup = self.eef_pos
        data = self.sim.data._data
        for index, obj in enumerate(self.boxes):
            body = self.box_body_ids[index]
            mat = data.xmat[body].reshape(3, 3)
            local = mat.T @ (cup - self.box_top_center(index))
            hx, hy, _ = obj.phys.half_size
            if abs(local[2]) <= SEAL_GAP and abs(local[0]) < hx and abs(local[1]) < hy:
                return index
        return None

    def _compensate_payload(self) -> None:
        """The held box's dynamics through the arm's joints, as a UR controller with its payload set models them.

        The box hangs on the cup by a weld, outside the arm's kinematic tree, so robosuite's
        controllers (which scale their command by the arm's own mass matrix and add the arm's own
        bias forces) know nothing of it: a heavy carton would sag, lag and overshoot every move. The
        joint torques added here are those that give the box, rigidly on the tool, the acceleration
        the controller asks of the arm (its command less its bias compensation, through the arm's
        mass matrix), plus the box's weight and its velocity-dependent (centripetal, gyroscopic)
        forces, so arm and box respond to the controller as the arm alone does. Beside them it keeps
        `holding_torque`: the arm's own bias torques plus the box's weight and velocity terms, what the
        motors must give before any acceleration (`take_torque_peak`)."""
        data, model = self.sim.data._data, self.sim.model._model
        dofs = self.arm_dofs
        arm = self.robots[0].part_controllers["right"]
        data.qfrc_applied[dofs] = 0.0
        self.holding_torque = np.array(arm.torque_compensation, dtype=float)
        if self.held is None:
            return
        body = self.box_body_ids[self.held]
        point = data.xipos[body]
        jac, jac_dot = np.zeros((6, model.nv)), np.zeros((6, model.nv))
        mujoco.mj_jac(model, data, jac[:3], jac[3:], point, self.eef_body_id)
        mujoco.mj_jacDot(model, data, jac_dot[:3], jac_dot[3:], point, self.eef_body_id)
        jac, jac_dot = jac[:, dofs], jac_dot[:, dofs]
        qdd = np.linalg.solve(arm.mass_matrix, arm.torques - arm.torque_compensation)
        mass = self.box_masses[self.held]
        rot = data.ximat[body].reshape(3, 3)
        inertia = rot @ np.diag(model.body_inertia[body]) @ rot.T
        moving = jac_dot @ data.qvel[dofs]
        acc = jac @ qdd + moving
        omega = jac[3:] @ data.qvel[dofs]
        gyroscopic = np.cross(omega, inertia @ omega)
        force = mass * (acc[:3] + [0.0, 0.0, GRAVITY])
        torque = inertia @ acc[3:] + gyroscopic
        data.qfrc_applied[dofs] = jac.T @ np.concatenate([force, torque])
        # what of it the box asks for without the commanded acceleration: its weight and its speed's forces
        self.holding_torque += jac.T @ np.concatenate([mass * (moving[:3] + [0.0, 0.0, GRAVITY]),
                                                       inertia @ moving[3:] + gyroscopic])

    # ---- reward and success ----------------------------------------------------------------
    def pile_factor(self) -> float:
        """Fraction of the committed pallet boxes within the drift and tilt thresholds of their poses."""
        if not self.pallet_bodies:
            return 1.0
        th, unit = self.scenario.thresholds, self.scenario.metres_per_unit
        held = 0
        for row, index in enumerate(self.pallet_bodies):
            now = self.oracle_pose(index, self.pallet.placed[row].orientation)
            drift = np.linalg.norm(now[:2] - self.pallet.poses[row, :2]) / unit
            held += drift <= th.drift and self._tilt_deg(index) <= th.tilt_deg
        return held / len(self.pallet_bodies)

    def _tilt_deg(self, index: int) -> float:
        up = up_axis(self.box_pose(index)[3:7])
        return float(np.degrees(np.arccos(np.clip(up[2], -1.0, 1.0))))

    def target_error(self) -> dict | None:
        """Target box against its planned pose: x-y drift, z offset (scenario units), yaw and tilt (deg)."""
        if self.target is None:
            return None
        unit = self.scenario.metres_per_unit
        now = self.oracle_pose(self.target_body, self.target.orientation)
        w, z = now[3], now[6]
        yaw = (np.degrees(2 * np.arctan2(z, w)) + 90.0) % 180.0 - 90.0
        return {"drift": float(np.linalg.norm(now[:2] - self.target_pose[:2]) / unit),
                "dz": float((now[2] - self.target_pose[2]) / unit), "yaw_deg": float(abs(yaw)),
                "tilt_deg": self._tilt_deg(self.target_body)}

    def _at_target(self) -> bool:
        """The target box is released and stands at its planned pose within the scenario thresholds."""
        error = self.target_error()
        if error is None or self.held == self.target_body:
            return False
        th = self.scenario.thresholds
        return (error["drift"] <= th.drift and abs(error["dz"]) <= th.sink and error["yaw_deg"] <= th.tilt_deg
                and error["tilt_deg"] <= th.tilt_deg)

    def staged_rewards(self) -> tuple[float, float, float, float]:
        """(reach, grasp, carry, place) as documented in the class docstring."""
        if self.target is None:
            return 0.0, 0.0, 0.0, 0.0
        body = self.target_body
        if self.held == body:
            box = self.box_pose(body)[:3]
            distance = np.linalg.norm(box - self.pallet_to_world(self.target_pose[:3]))
            return 0.0, 0.25, 0.25 + 0.25 * (1 - np.tanh(5.0 * distance)), 0.0
        if self._at_target():
            return 0.0, 0.0, 0.0, 0.75
        reach = 0.1 * (1 - np.tanh(10.0 * np.linalg.norm(self.eef_pos - self.box_top_center(body))))
        return float(reach), 0.0, 0.0, 0.0

    def reward(self, action=None) -> float:
        """Sparse or staged dense reward (see the class docstring), times `reward_scale`."""
        if self._check_success():
            reward = 1.0
        elif self.reward_shaping:
            reward = max(self.staged_rewards()) * self.pile_factor()
        else:
            reward = 0.0
        return reward * self.reward_scale if self.reward_scale is not None else reward

    def _check_success(self) -> bool:
        """The current placement is done: the target box stands released at its planned pose
        (within the scenario's drift, sink and tilt thresholds, yaw within the tilt threshold), has
        come to rest (< CALM_SPEED), and every box already on the pallet still stands within the
        drift and tilt thresholds of its committed pose. With no target left because every box is
        on the pallet, the episode's work is done and this stays True."""
        if self.target is None:
            return self.remaining == 0
        if not self._at_target():
            return False
        dof = self.box_dof_adr[self.target_body]
        speed = np.linalg.norm(self.sim.data._data.qvel[dof:dof + 3])
        return bool(speed < CALM_SPEED and self.pile_factor() == 1.0)

    def _setup_observables(self) -> OrderedDict:
        observables = super()._setup_observables()
        # One modality each: robosuite concatenates a modality's observables into "<modality>-state".
        @sensor(modality="object")
        def box_poses(obs_cache):
            return np.stack([self.box_pose(i)[:7] for i in range(len(self.boxes))])

        @sensor(modality="pallet")
        def pallet_voxels(obs_cache):
            return self.pallet.voxels.copy()

        @sensor(modality="buffer")
        def buffer(obs_cache):
            return np.stack([np.zeros(5, np.float32) if b is None else b.features() for b in self.buffer])

        @sensor(modality="target")
        def target_pose(obs_cache):
            """World pose (position, quaternion) the target box should stand at (zeros: no target)."""
            if self.target is None:
                return np.zeros(7)
            return np.concatenate([self.pallet_to_world(self.target_pose[:3]), self.target_pose[3:7]])

        @sensor(modality="target")
        def target_box_to_goal(obs_cache):
            """Target box position minus its planned position (world, m)."""
            if self.target is None:
                return np.zeros(3)
            return self.pallet_to_world(self.target_pose[:3]) - self.box_pose(self.target_body)[:3]

        @sensor(modality="target")
        def eef_to_target_box(obs_cache):
            """Target box top centre minus the cup position (world, m), and whether it is held."""
            if self.target is None:
                return np.zeros(4)
            return np.concatenate([self.box_top_center(self.target_body) - self.eef_pos,
                                   [float(self.held == self.target_body)]])

        for s in (box_poses, pallet_voxels, buffer, target_pose, target_box_to_goal, eef_to_target_box):
            observables[s.__name__] = Observable(name=s.__name__, sensor=s, sampling_rate=self.control_freq)
        return observables
