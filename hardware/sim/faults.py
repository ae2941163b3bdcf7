"""Faults to inject into the simulated arm during a dry run, at a chosen box and waypoint."""
from __future__ import annotations

import math
import threading
from dataclasses import dataclass

from hardware.errors import HardwareError
from hardware.sim.arm import SimulatedArm

KINDS = ("drive_fault", "heartbeat_loss", "stalled_feedback", "position_limit")


@dataclass(frozen=True)
class FaultPlan:
    """Inject `kind` on joint index `joint` `delay` s after the move to waypoint `waypoint` of box `box` starts."""

    kind: str
    joint: int
    box: int = 0
    waypoint: str = "above_place"
    delay: float = 0.05
    code: int = 0x2310

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise HardwareError(f"fault kind must be one of {', '.join(KINDS)}, got {self.kind!r}")

    def due(self, box: int, waypoint: str) -> bool:
        return box == self.box and waypoint == self.waypoint

    def apply(self, sim: SimulatedArm) -> None:
        """Arm the fault: a position limit at once (the drive clamps the next target), the others after `delay`."""
        drive = sim.drives[self.joint]
        if self.kind == "position_limit":
            here = drive.angle
            drive.narrow_limits(here - math.radians(2.0), here + math.radians(2.0))
            return
        action = {"drive_fault": lambda: drive.inject_fault(self.code), "heartbeat_loss": drive.lose_heartbeat,
                  "stalled_feedback": drive.stall_feedback}[self.kind]
        timer = threading.Timer(self.delay, action)
        timer.daemon = True
        timer.start()
