"""Wiring of the cell's bus side: the CAN link, the arm driver, the suction gripper and (dry run) the simulated arm.

Used by the deploy pipeline, the benchmark and the tests, so all of them drive the same stack. The
cell owns the end of motion: after a fault the safe stop (quick stop to every drive, the valve off),
after a normal end the shutdown; either way every drive's statusword and the valve's output are
then read back, a device that did not obey gets the next measure, and the `StopReport` says
whether the read-back confirmed the stop and which device did not obey. Apart from the read-back
and those measures nothing more is sent.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import can
import numpy as np

from pallet_suite.hardware.can import sdo
from pallet_suite.hardware.can.arm import MANDATORY, ArmDriver
from pallet_suite.hardware.can.bus import BusConfig, CanLink
from pallet_suite.hardware.can.suction import GRIPPER_OBJECTS, SuctionGripper
from pallet_suite.hardware.can.verify import StopReport, verify_drives
from pallet_suite.hardware.errors import BusError, SafetyStop
from pallet_suite.motion.arm_model import ArmModel
from pallet_suite.hardware.motion.calibration import Calibration, CanLayout
from pallet_suite.hardware.safety import TargetGuard, Watchdog
from pallet_suite.hardware.sim.arm import SimulatedArm


@dataclass
class Cell:
    """A started cell; `sim` is the in-process simulated arm of a dry run (None on real drives)."""

    link: CanLink
    driver: ArmDriver
    gripper: SuctionGripper
    sim: SimulatedArm | None
    closed: bool = field(default=False)
    ending: StopReport | None = field(default=None)  # how motion ended, read back (set by safe_stop or close)

    def suction(self, on: bool) -> None:
        """Switch the valve, refused after a safety stop, watching the drives while the vacuum builds."""
        self.gripper.set(on, self.driver.check)

    def safe_stop(self, stop: SafetyStop) -> StopReport:
        """Quick stop to every drive and the valve off (once), then the read-back of every device: the report
        of the stop that holds (the first one)."""
        self.driver.halt(stop)
        if self.ending is None:
            self.ending = self._read_back(self.driver.stopped)
        return self.ending

    def _read_back(self, cause: SafetyStop | None) -> StopReport:
        """Every drive's statusword and the valve's output read back after the last stop command (escalating)."""
        drives = verify_drives(self.driver.nodes, self.driver.joint_names, self.driver.halted_at)
        return StopReport(cause, [*drives, self.gripper.verify_off()])

    def _shut_down(self) -> StopReport:
        """Shut every drive down; a drive that refuses is the cause of a stop, after every other drive was
        shut down, and the read-back judges them all."""
        try:
            failures = self.driver.shut_down()
        except can.CanError as exc:
            failures = [SafetyStop("CAN bus", f"shutdown: the controller cannot send ({exc})")]
        cause = None
        if failures:
            cause = SafetyStop(failures[0].joint, "; ".join(f"{f.joint}: {f.reason}" if f.joint != failures[0].joint
                                                            else f.reason for f in failures))
        return self._read_back(cause)

    def close(self) -> None:
        """End the run: after a normal end the drives are shut down and stop consuming the controller's heartbeat;
        after a safe stop nothing more is sent. The read-back of either is `ending`. Then disconnect and stop
        the simulated arm."""
        if self.closed:
            return
        try:
            if self.ending is None:
                self.ending = self._shut_down() if self.driver.stopped is None else self._read_back(self.driver.stopped)
        finally:
            self.abandon()

    def abandon(self) -> None:
        """Stop the controller's heartbeat, disconnect (sending nothing) and stop the simulated arm."""
        self.closed = True
        self.driver.stop_heartbeat()
        self.link.close()
        if self.sim is not None:
            self.sim.close()

    def __enter__(self) -> "Cell":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def check_object_dictionaries(layout: CanLayout) -> None:
    """BusError (one line naming the node and the file) unless every drive's and the suction node's EDS/DCF
    reads and holds the objects the controller uses: checked with the other inputs, before a run starts."""
    for index, drive in enumerate(layout.drives):
        sdo.load_object_dictionary(drive.eds, drive.node_id, f"drive {index + 1}", MANDATORY)
    sdo.load_object_dictionary(layout.gripper_eds, layout.gripper_node_id, "suction I/O node", GRIPPER_OBJECTS)


def open_cell(calibration: Calibration, arm: ArmModel, bus: BusConfig, dry_run: bool,
              can_log: str | None = None, start: np.ndarray | None = None) -> Cell:
    """Open the bus, read every node's object dictionary, (dry run) power the simulated arm at `start`
    (default home), and enable every drive.

    The dictionaries are read (and checked for the objects the controller uses) before the simulated
    nodes, which speak the same files, are made: a damaged EDS is one BusError line naming it.
    """
    layout = calibration.can
    link = CanLink(bus, can_log)
    guard = TargetGuard(arm.joint_names, calibration.joint_limits, layout.clamp_margin, arm, calibration.workspace)
    try:
        driver = ArmDriver(link.network, arm.joint_names, layout, guard, calibration.max_joint_speed,
                           calibration.max_joint_acceleration)
        gripper = SuctionGripper(link.network, layout.gripper_node_id, layout.gripper_eds,
                                 lambda: driver.stopped, Watchdog(layout.heartbeat_timeout, layout.feedback_timeout),
                                 layout.heartbeat_period)
    except BusError:
        link.close()
        raise
    try:
        sim = SimulatedArm(arm, calibration.home if start is None else start, bus.channel, layout) if dry_run else None
    except BaseException:
        link.close()
        raise
    if sim is not None:
        sim.start()
    driver.on_halt.append(gripper.valve_off)
    driver.monitors.append(link.controller.check)  # a bus-off stops the arm even when no send fails in it
    cell = Cell(link, driver, gripper, sim)
    try:
        driver.start()  # on failure it has disabled every drive
        try:
            gripper.start()
        except BusError:
            driver.disable()
            raise
        driver.monitors.append(gripper.check)  # watched from its start on, as each drive
        driver.peers.append(gripper.node)
    except BaseException:
        cell.abandon()
        raise
    return cell
