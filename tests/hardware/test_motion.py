"""Motion from plans: calibration, IK on robosuite's UR5e MJCF, pick/place waypoints within limits and workspace."""
from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from pallet_suite.hardware.errors import CalibrationError, MotionError
from pallet_suite.hardware.motion.calibration import DEFAULT_CALIBRATION, load_calibration
from pallet_suite.hardware.motion.ik import tool_down_rotation
from pallet_suite.hardware.motion.plan import MotionPlanner, ToolPose
from pallet_suite.pallet import PalletState


@pytest.fixture(scope="module")
def motion(calibration, arm):
    return MotionPlanner(calibration, arm)


def test_arm_model_is_robosuites_ur5e(arm):
    assert arm.joint_names == ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint",
                               "wrist_2_joint", "wrist_3_joint"]


@pytest.mark.parametrize("cell,orientation", [((0, 0), 0), ((12, 12), 0), ((0, 12), 1), ((12, 0), 1), ((6, 6), 0)])
def test_waypoints_reach_their_poses_within_limits(motion, calibration, real, cell, orientation):
    pallet = PalletState(real)
    box = real.boxes[0]  # 12 x 12 x 8 in
    placed = pallet.candidate(box, orientation, *cell)
    slot = calibration.buffer_slots[0]
    pick = ToolPose(slot.to_base([0.0, 0.0, 8 * 0.0254]), 0.2)
    waypoints = motion.pick_and_place(pick, placed, stack_top=0.3, start=motion.home)
    assert [w.name for w in waypoints] == ["above_pick", "pick", "lift", "above_place", "place", "retreat"]
    assert [w.suction for w in waypoints] == [False, True, True, True, False, False]
    for w in waypoints:
        position, rotation = motion.arm.tool_pose(w.q)
        assert np.linalg.norm(position - w.pose.position) < 5e-4
        assert np.allclose(rotation, tool_down_rotation(w.pose.yaw), atol=5e-3)
        assert np.all(w.q >= calibration.joint_limits[:, 0]) and np.all(w.q <= calibration.joint_limits[:, 1])
    place = waypoints[4].pose.position
    expected = calibration.pallet.to_base([(cell[0] + 6) * 0.0254, (cell[1] + 6) * 0.0254, 8 * 0.0254])
    assert np.allclose(place, expected)
    # The held box clears the stack: its bottom passes `clearance` above stack_top.
    transit = waypoints[3].pose.position[2] - 8 * 0.0254
    assert transit >= calibration.pallet.origin[2] + 0.3 + calibration.clearance - 1e-9


def test_place_yaw_follows_orientation(motion, real):
    pallet = PalletState(real)
    box = real.boxes[0]
    yaw0 = motion.place_pose(pallet.candidate(box, 0, 0, 0)).yaw
    yaw1 = motion.place_pose(pallet.candidate(box, 1, 0, 0)).yaw
    assert math.isclose(yaw1 - yaw0, math.pi / 2)


def test_tipping_orientation_is_refused(motion, paper):
    pallet = PalletState(paper)
    with pytest.raises(MotionError, match="about z only"):
        motion.place_pose(pallet.candidate(paper.boxes[0], 2, 0, 0))


def test_pose_outside_workspace_is_refused(motion):
    with pytest.raises(MotionError, match="outside the workspace"):
        motion.solve(ToolPose(np.array([2.0, 0.0, 0.0]), 0.0), "far", motion.home)


def test_unreachable_pose_is_refused(motion, calibration):
    with pytest.raises(MotionError, match="no IK solution"):
        motion.solve(ToolPose(np.array([0.84, 0.84, 0.6]), 0.0), "corner", motion.home)


def test_bad_calibration_field_is_named(tmp_path):
    data = yaml.safe_load(DEFAULT_CALIBRATION.read_text())
    data["pallet"]["metres_per_cell"] = -1
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(CalibrationError, match="pallet.metres_per_cell"):
        load_calibration(path)
    del data["camera"]
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(CalibrationError, match="missing"):
        load_calibration(path)
    with pytest.raises(CalibrationError, match="not found"):
        load_calibration(tmp_path / "none.yaml")
