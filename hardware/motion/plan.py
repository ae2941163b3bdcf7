"""From a planner's placement to the arm's joint waypoints: pick pose from the tag, place pose from the grid.

The tool holds a box by the centre of its top face (where its tag is), so a tool pose is the box's
top-centre position and yaw. Every waypoint is checked against the workspace and solved with IK on
the arm model; the list of joint targets then goes to the drives unchanged.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pallet_suite.hardware.errors import MotionError
from pallet_suite.hardware.motion.arm_model import ArmModel
from pallet_suite.hardware.motion.calibration import Calibration
from pallet_suite.hardware.motion.ik import InverseKinematics, tool_down_rotation
from pallet_suite.pallet import PlacedBox

# Orientation index -> box yaw on the pallet relative to the pallet x axis (z-only orientations).
ORIENTATION_YAW = {0: 0.0, 1: math.pi / 2}


@dataclass(frozen=True)
class ToolPose:
    """Tool position (m, base frame) and yaw (rad) of a tool pointing down."""

    position: np.ndarray
    yaw: float


@dataclass(frozen=True)
class Waypoint:
    """One arm move: a name, the tool pose it reaches, the joint target, and the suction state after it."""

    name: str
    pose: ToolPose
    q: np.ndarray
    suction: bool


def _wrap_half_turn(yaw: float, near: float) -> float:
    """The yaw equal to `yaw` modulo 180 degrees (a box top is symmetric) nearest `near`."""
    return yaw + math.pi * round((near - yaw) / math.pi)


class MotionPlanner:
    """Turns (tag pose, placement) into pick-and-place joint waypoints for the calibrated cell."""

    def __init__(self, calibration: Calibration, arm: ArmModel | None = None) -> None:
        self.calibration = calibration
        self.arm = arm or ArmModel(calibration.robot, calibration.tool_offset)
        self.ik = InverseKinematics(self.arm, calibration.joint_limits)
        self.home = calibration.home.copy()
        self.home_pose = ToolPose(*self._pose_of(self.home))

    def _pose_of(self, q: np.ndarray) -> tuple[np.ndarray, float]:
        position, rotation = self.arm.tool_pose(q)
        return position, math.atan2(rotation[1, 0], rotation[0, 0])

    def place_pose(self, placed: PlacedBox) -> ToolPose:
        """Tool pose holding `placed` at its resting place (top-centre of the box, its yaw on the pallet)."""
        cal = self.calibration
        x, y, z = placed.cell
        lx, ly, lz = placed.extent
        local = np.array([(x + lx / 2) * cal.metres_per_cell, (y + ly / 2) * cal.metres_per_cell,
                          (z + lz) * cal.metres_per_cell])
        if placed.orientation not in ORIENTATION_YAW:
            raise MotionError(f"the cell's suction tool turns boxes about z only; orientation {placed.orientation} "
                              "would tip the box over")
        return ToolPose(cal.pallet.to_base(local), cal.pallet.yaw + ORIENTATION_YAW[placed.orientation])

    def check_workspace(self, pose: ToolPose, name: str) -> None:
        low, high = self.calibration.workspace
        if np.any(pose.position < low) or np.any(pose.position > high):
            raise MotionError(f"waypoint '{name}' at {np.round(pose.position, 3).tolist()} m is outside the "
                              f"workspace {low.tolist()}..{high.tolist()}")

    def solve(self, pose: ToolPose, name: str, seed: np.ndarray) -> np.ndarray:
        """Joint target for a tool pose: workspace check, then IK seeded from the last target and home."""
        self.check_workspace(pose, name)
        try:
            return self.ik.solve(pose.position, tool_down_rotation(pose.yaw), [seed, self.home]).q
        except MotionError as exc:
            raise MotionError(f"waypoint '{name}': {exc}") from None

    def pick_and_place(self, pick: ToolPose, placed: PlacedBox, stack_top: float, start: np.ndarray) -> list[Waypoint]:
        """Six waypoints: above pick, pick (suction on), lift, above place, place (suction off), retreat.

        `stack_top` is the highest box top on the pallet (m above the pallet surface) before this
        box; the held box passes `clearance` above it.
        """
        cal = self.calibration
        place = self.place_pose(placed)
        box_height = placed.extent[2] * cal.metres_per_cell
        transit_z = cal.pallet.origin[2] + stack_top + box_height + cal.clearance
        grip_yaw = _wrap_half_turn(pick.yaw, self._pose_of(start)[1])
        pick = ToolPose(pick.position, grip_yaw)
        place = ToolPose(place.position, _wrap_half_turn(place.yaw, grip_yaw))
        above_pick = ToolPose(pick.position + [0, 0, max(cal.approach_height, transit_z - pick.position[2])], grip_yaw)
        above_place = ToolPose(np.array([*place.position[:2], max(place.position[2] + cal.approach_height,
                                                                    transit_z)]), place.yaw)
        plan = [("above_pick", above_pick, False), ("pick", pick, True), ("lift", above_pick, True),
                ("above_place", above_place, True), ("place", place, False), ("retreat", above_place, False)]
        waypoints, q = [], np.asarray(start, dtype=float)
        for name, pose, suction in plan:
            q = self.solve(pose, name, q)
            waypoints.append(Waypoint(name, pose, q, suction))
        return waypoints

    def achieved(self, q: np.ndarray) -> ToolPose:
        """Tool pose the arm model reaches at joint angles `q`."""
        return ToolPose(*self._pose_of(q))
