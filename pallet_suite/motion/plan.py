"""From a planner's placement to the arm's joint waypoints: pick pose from the buffer, place pose from the grid.

The tool holds a box by the centre of its top face (where its tag is), so a tool pose is the box's
top-centre position and yaw. Every placement starts and ends at the arm's home pose, so whether it
can be carried out depends on the pile and the placement only, never on the placement before it.
The held box travels `clearance` above the boxes under its path (not above the whole pallet: a
tall stack on the far side does not lift every transit), and every waypoint is checked against the
workspace and solved with IK on the arm model; the list of joint targets then goes to the drives
(or robosuite's joint controller) unchanged.
"""
from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from pallet_suite.errors import MotionError
from pallet_suite.motion.arm_model import ArmModel
from pallet_suite.motion.geometry import CellGeometry
from pallet_suite.motion.ik import InverseKinematics, tool_down_rotation
from pallet_suite.pallet import PlacedBox

# Orientation index -> box yaw on the pallet relative to the pallet x axis (z-only orientations).
ORIENTATION_YAW = {0: 0.0, 1: math.pi / 2}
PATH_SAMPLES = 24    # points on the tool's way from pick to place where the pile below is looked up
STRAIGHT_STEP = 0.05  # m between the IK-solved points of a vertical move (a joint move bows sideways)
STRAIGHT = ("pick", "lift", "place", "retreat")  # waypoints reached by a vertical move
SOLUTIONS_KEPT = 1024  # IK solutions remembered: the pick side of every placement of one box repeats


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

    def __init__(self, calibration: CellGeometry, arm: ArmModel | None = None) -> None:
        self.calibration = calibration
        self.arm = arm or ArmModel(calibration.robot, calibration.tool_offset)
        self.ik = InverseKinematics(self.arm, calibration.joint_limits)
        self.home = calibration.home.copy()
        self.home_pose = ToolPose(*self._pose_of(self.home))
        self._solutions: OrderedDict[tuple, np.ndarray] = OrderedDict()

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
        """Joint target for a tool pose: workspace check, then IK seeded from the last target and home.

        The solver is deterministic, so a pose already solved from the same seed (the pick side of
        every candidate cell of one box, when a labeller or planner checks many) is answered from memory
        with the identical joint target."""
        self.check_workspace(pose, name)
        key = (np.asarray(pose.position, dtype=float).tobytes(), float(pose.yaw), np.asarray(seed, dtype=float).tobytes())
        known = self._solutions.get(key)
        if known is not None:
            self._solutions.move_to_end(key)
            return known.copy()
        try:
            q = self.ik.solve(pose.position, tool_down_rotation(pose.yaw), [seed, self.home]).q
        except MotionError as exc:
            raise MotionError(f"waypoint '{name}': {exc}") from None
        self._solutions[key] = q.copy()
        if len(self._solutions) > SOLUTIONS_KEPT:
            self._solutions.popitem(last=False)
        return q

    def transit_height(self, pick: ToolPose, place: ToolPose, pile: Sequence[PlacedBox], box_height: float,
                       box_radius: float) -> float:
        """Tool height (m, base frame) at which a held box `box_height` tall clears by `clearance` the pile
        under its way from above the pick to above the place.

        The way is the arc around the base that a joint move mostly turns through (polar
        interpolation of the two tool positions); a pile box counts when its footprint comes within
        the held box's half-diagonal `box_radius` (plus the clearance) of a point on it.
        """
        cal = self.calibration
        floor = cal.pallet.origin[2]
        top = floor
        if pile:
            reach = box_radius + cal.clearance
            points = np.array([cal.pallet.to_local(p)[:2] for p in _arc(pick.position, place.position)])
            unit = cal.metres_per_cell
            for box in pile:
                low = np.array(box.cell[:2], dtype=float) * unit
                high = low + np.array(box.extent[:2], dtype=float) * unit
                gap = np.linalg.norm(np.maximum(np.maximum(low - points, points - high), 0.0), axis=1)
                if gap.min() <= reach:
                    top = max(top, floor + (box.cell[2] + box.extent[2]) * unit)
        return top + box_height + cal.clearance

    def pick_and_place(self, pick: ToolPose, placed: PlacedBox, pile: Sequence[PlacedBox],
                       lift: float = 0.0) -> list[Waypoint]:
        """Seven waypoints from home: above pick, pick (suction on), lift, above place, place (suction off),
        retreat, home.

        `pile` is the boxes on the pallet before this one; the held box passes `clearance` above the
        ones under its way, `lift` metres higher still (a caller that found the path blocked tries
        a higher one). MotionError when a waypoint is outside the workspace or has no IK solution.
        """
        cal = self.calibration
        place = self.place_pose(placed)
        unit = cal.metres_per_cell
        box_height = placed.extent[2] * unit
        radius = 0.5 * math.hypot(placed.extent[0] * unit, placed.extent[1] * unit)
        transit_z = self.transit_height(pick, place, pile, box_height, radius) + lift
        grip_yaw = _wrap_half_turn(pick.yaw, self.home_pose.yaw)
        pick = ToolPose(pick.position, grip_yaw)
        place = ToolPose(place.position, _wrap_half_turn(place.yaw, grip_yaw))
        above_pick = ToolPose(pick.position + [0, 0, max(cal.approach_height, transit_z - pick.position[2])], grip_yaw)
        above_place = ToolPose(np.array([*place.position[:2], max(place.position[2] + cal.approach_height,
                                                                    transit_z)]), place.yaw)
        plan = [("above_pick", above_pick, False), ("pick", pick, True), ("lift", above_pick, True),
                ("above_place", above_place, True), ("place", place, False), ("retreat", above_place, False)]
        waypoints, q = [], self.home
        for name, pose, suction in plan:
            if name in STRAIGHT:
                waypoints.extend(self._straight(waypoints[-1], pose, name))
                q = waypoints[-1].q
            q = self.solve(pose, name, q)
            waypoints.append(Waypoint(name, pose, q, suction))
        waypoints.append(Waypoint("home", self.home_pose, self.home, False))
        return waypoints

    def _straight(self, start: Waypoint, goal: ToolPose, name: str) -> list[Waypoint]:
        """Intermediate waypoints "to_<name>" every `STRAIGHT_STEP` on the vertical line from `start` to
        `goal` (not including either), so the joint moves between them keep the tool on the line; the
        suction stays as `start` left it."""
        begin = start.pose.position
        count = math.ceil(abs(goal.position[2] - begin[2]) / STRAIGHT_STEP)
        points, q = [], start.q
        for k in range(1, count):
            pose = ToolPose(begin + (goal.position - begin) * (k / count), goal.yaw)
            q = self.solve(pose, f"to_{name}", q)
            points.append(Waypoint(f"to_{name}", pose, q, start.suction))
        return points

    def achieved(self, q: np.ndarray) -> ToolPose:
        """Tool pose the arm model reaches at joint angles `q`."""
        return ToolPose(*self._pose_of(q))


def _arc(start: np.ndarray, goal: np.ndarray) -> list[np.ndarray]:
    """`PATH_SAMPLES` points from `start` to `goal` (base frame) interpolated in polar coordinates about the base."""
    r0, r1 = math.hypot(*start[:2]), math.hypot(*goal[:2])
    a0, a1 = math.atan2(start[1], start[0]), math.atan2(goal[1], goal[0])
    turn = (a1 - a0 + math.pi) % (2 * math.pi) - math.pi
    points = []
    for k in range(PATH_SAMPLES + 1):
        f = k / PATH_SAMPLES
        r, a = r0 + f * (r1 - r0), a0 + f * turn
        points.append(np.array([r * math.cos(a), r * math.sin(a), 0.0]))
    return points
