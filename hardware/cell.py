"""Wiring of the cell's bus side: the CAN link, the arm driver, the suction gripper and (dry run) the simulated arm.

Used by the deploy pipeline, the benchmark and the tests, so all of them drive the same stack.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hardware.can.arm import ArmDriver
from hardware.can.bus import CanLink
from hardware.can.suction import SuctionGripper
from hardware.motion.arm_model import ArmModel
from hardware.motion.calibration import Calibration
from hardware.safety import TargetGuard, Watchdog
from hardware.sim.arm import SimulatedArm


@dataclass
class Cell:
    """A started cell; `sim` is the in-process simulated arm of a dry run (None on real drives)."""

    link: CanLink
    driver: ArmDriver
    gripper: SuctionGripper
    sim: SimulatedArm | None
    closed: bool = field(default=False)

    def close(self) -> None:
        """Disconnect the controller (nothing more is sent), then stop the simulated arm."""
        if self.closed:
            return
        self.closed = True
        self.link.close()
        if self.sim is not None:
            self.sim.close()

    def __enter__(self) -> "Cell":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def open_cell(calibration: Calibration, arm: ArmModel, interface: str, channel: str, dry_run: bool,
              can_log: str | None = None, start: np.ndarray | None = None) -> Cell:
    """Open the bus, (dry run) power the simulated arm at `start` (default home), and enable every drive."""
    layout = calibration.can
    sim = None
    if dry_run:
        sim = SimulatedArm(arm, calibration.home if start is None else start, channel,
                           list(layout.joint_node_ids), layout.gripper_node_id)
    link = CanLink("virtual" if dry_run else interface, channel, layout.bitrate, can_log)
    if sim is not None:
        sim.start()
    guard = TargetGuard(arm.joint_names, calibration.joint_limits, layout.clamp_margin, arm, calibration.workspace)
    driver = ArmDriver(link.network, arm.joint_names, layout.joint_node_ids, guard,
                       Watchdog(layout.heartbeat_timeout, layout.feedback_timeout), calibration.max_joint_speed,
                       calibration.max_joint_acceleration, layout.move_timeout_margin)
    gripper = SuctionGripper(link.network, layout.gripper_node_id)
    cell = Cell(link, driver, gripper, sim)
    try:
        driver.start()
        gripper.start()
    except BaseException:
        cell.close()
        raise
    return cell
