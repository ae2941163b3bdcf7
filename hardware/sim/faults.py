"""Faults to rehearse on a dry run (`--inject-fault KIND[@BOX]`), each at a chosen box.

Drive faults hit the simulated drive of joint `joint` `delay` s after the move to `waypoint`
starts; bus faults hit the controller's own CAN link; camera faults hit the synthetic camera when
it is read for box `box`; `interrupt` is Ctrl-C in the middle of a move. Every one of them must
end the run in a safe stop; `controller_death` is the exception that proves the drives' own
heartbeat consumers: the controller falls silent and the drives stop by themselves.
"""
from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass

from pallet_suite.hardware.camera.synthetic import SyntheticCamera
from pallet_suite.hardware.errors import CameraError, HardwareError, SafetyStop

DRIVE_KINDS = ("drive_fault", "heartbeat_loss", "stalled_feedback", "position_limit")
MOVE_KINDS = (*DRIVE_KINDS, "vacuum_loss", "bus_off", "controller_death", "interrupt")
CAMERA_KINDS = ("camera_error", "camera_dropout")
KINDS = (*MOVE_KINDS, *CAMERA_KINDS)
BUS_OFF_S = 0.2
DEATH_WAIT_S = 3.0


@dataclass(frozen=True)
class FaultPlan:
    """Inject `kind` on joint index `joint` `delay` s after the move to waypoint `waypoint` of box `box` starts."""

    kind: str
    joint: int = 0
    box: int = 0
    waypoint: str = "above_place"
    delay: float = 0.05
    code: int = 0x2310

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise HardwareError(f"fault kind must be one of {', '.join(KINDS)}, got {self.kind!r}")
        if self.box < 0:
            raise HardwareError(f"fault box must be 0 or more, got {self.box}")

    @classmethod
    def parse(cls, text: str) -> "FaultPlan":
        """`KIND` or `KIND@BOX` (box counted from 0), as `--inject-fault` takes it."""
        kind, _, box = text.partition("@")
        if box and not box.isdigit():
            raise HardwareError(f"--inject-fault takes KIND or KIND@BOX with BOX a number from 0, got {text!r}")
        return cls(kind, box=int(box or 0))

    def due(self, box: int, waypoint: str) -> bool:
        """Whether a move fault is armed at this move."""
        return self.kind in MOVE_KINDS and box == self.box and waypoint == self.waypoint

    def apply(self, cell) -> None:
        """Arm a move fault on `cell` (a dry-run Cell): now, or after `delay` on a timer."""
        if self.kind == "interrupt":
            raise KeyboardInterrupt
        if self.kind == "controller_death":
            _die(cell)
        if self.kind == "position_limit":
            drive = cell.sim.drives[self.joint]
            here = drive.angle
            drive.narrow_limits(here - math.radians(2.0), here + math.radians(2.0))
            return
        drive = cell.sim.drives[self.joint]
        action = {"drive_fault": lambda: drive.inject_fault(self.code), "heartbeat_loss": drive.lose_heartbeat,
                  "stalled_feedback": drive.stall_feedback, "vacuum_loss": cell.sim.gripper.lose_vacuum,
                  "bus_off": lambda: cell.link.network.bus_off(BUS_OFF_S)}[self.kind]
        timer = threading.Timer(self.delay, action)
        timer.daemon = True
        timer.start()

    def arm_camera(self, camera: SyntheticCamera, box: int) -> None:
        """Make the camera fail from its next read when box `box` is due (camera kinds only)."""
        if self.kind not in CAMERA_KINDS or box != self.box:
            return
        if self.kind == "camera_error":
            camera.fail_with(RuntimeError("camera driver: frame transfer failed (injected)"))
        else:
            camera.fail_with(CameraError("no frame from the camera for 1.0 s (injected dropout)"))


def _die(cell) -> None:
    """The controller falls silent (heartbeat and every frame); wait as a dead controller would, then report
    what the drives did on their own."""
    cell.driver.stop_heartbeat()
    cell.link.network.silence()
    deadline = time.monotonic() + DEATH_WAIT_S
    while time.monotonic() < deadline and any(d.state == "OPERATION ENABLED" for d in cell.sim.drives):
        time.sleep(0.01)
    states = sorted({d.state for d in cell.sim.drives})
    raise SafetyStop("controller", f"controller died (injected): the drives' heartbeat consumers left them "
                                   f"in {', '.join(states)}")
