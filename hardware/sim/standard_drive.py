"""A second simulated drive flavour: a plain CiA 402 servo with only the mandatory objects, written apart from
`pallet_suite.hardware.sim.drive` so the controller is not only tested against the assumptions of its own simulator.

Its EDS (`assets/can/nd402_standard.eds`, another vendor's style) has one PDO each way, default
mappings of controlword / statusword only, heartbeat producer off, and none of the optional
objects (no software limits 0x607D, no deceleration 0x6084, no position window 0x6067, no
supported-modes 0x6502, no error code 0x603F, no heartbeat consumer 0x1016). Every value lives
in the node's object dictionary store, so SDO, RPDO and TPDO all see the same data. The state
machine is table-driven from the controlword commands of CiA 402 (IEC 61800-7-201, 6.3); the
motion is a speed-limited approach that brakes at the profile acceleration (there is no separate
deceleration object), and target reached means standing exactly on the target.
"""
from __future__ import annotations

import math
import struct
import threading

import canopen

from pallet_suite.hardware.can.cia402 import STANDARD_DRIVE_EDS
from pallet_suite.hardware.sim.node import SimulatedNode

HEARTBEAT_EMCY = 0x8130

# Statusword pattern per state: bits 0-3, 5 and 6 (CiA 402 table 30).
PATTERN = {"NOT READY TO SWITCH ON": 0x00, "SWITCH ON DISABLED": 0x40, "READY TO SWITCH ON": 0x21,
           "SWITCHED ON": 0x23, "OPERATION ENABLED": 0x27, "QUICK STOP ACTIVE": 0x07, "FAULT": 0x08}
# Controlword commands: (mask, value) on bits 0-3 and 7 (CiA 402 table 28).
COMMANDS = (("disable voltage", 0x82, 0x00), ("quick stop", 0x86, 0x02), ("shutdown", 0x87, 0x06),
            ("switch on", 0x8F, 0x07), ("enable operation", 0x8F, 0x0F))
# (state, command) -> next state; anything else leaves the state alone.
TRANSITIONS = {
    ("SWITCH ON DISABLED", "shutdown"): "READY TO SWITCH ON",
    ("READY TO SWITCH ON", "switch on"): "SWITCHED ON",
    ("READY TO SWITCH ON", "disable voltage"): "SWITCH ON DISABLED",
    ("READY TO SWITCH ON", "quick stop"): "SWITCH ON DISABLED",
    ("SWITCHED ON", "enable operation"): "OPERATION ENABLED",
    ("SWITCHED ON", "shutdown"): "READY TO SWITCH ON",
    ("SWITCHED ON", "disable voltage"): "SWITCH ON DISABLED",
    ("SWITCHED ON", "quick stop"): "SWITCH ON DISABLED",
    ("OPERATION ENABLED", "switch on"): "SWITCHED ON",
    ("OPERATION ENABLED", "shutdown"): "READY TO SWITCH ON",
    ("OPERATION ENABLED", "disable voltage"): "SWITCH ON DISABLED",
    ("OPERATION ENABLED", "quick stop"): "QUICK STOP ACTIVE",
    ("QUICK STOP ACTIVE", "disable voltage"): "SWITCH ON DISABLED",
    ("QUICK STOP ACTIVE", "enable operation"): "OPERATION ENABLED",
}
VOLTAGE_ENABLED, REMOTE, TARGET_REACHED, SETPOINT_ACK = 0x0010, 0x0200, 0x0400, 0x1000
NEW_SETPOINT, HALT, FAULT_RESET = 0x0010, 0x0100, 0x0080
PROFILE_POSITION = 1
QUICK_STOP_FACTOR = 4.0  # quick stop brakes at four times the profile acceleration


def _command(word: int) -> str | None:
    return next((name for name, mask, value in COMMANDS if word & mask == value), None)


class StandardDrive:
    """A mandatory-objects-only CiA 402 drive on `network` at `node_id`, at `position` rad, `counts_per_rad` counts/rad."""

    def __init__(self, network: canopen.Network, node_id: int, counts_per_rad: float, position: float = 0.0,
                 eds: str | None = None) -> None:
        self.cia301 = SimulatedNode(network, node_id, eds or str(STANDARD_DRIVE_EDS), self._on_rpdo)
        self.node = self.cia301.node
        self.counts_per_rad = counts_per_rad
        self.state = "SWITCH ON DISABLED"
        self.counts = float(round(position * counts_per_rad))
        self.speed = 0.0
        self.goal = self.counts
        self.acknowledged = False
        self.fault_pending = False
        self.feedback_stalled = False
        self._last_word = 0
        self._lock = threading.RLock()
        self.node.add_write_callback(self._on_write)
        self.node.add_read_callback(self._on_read)

    def power_on(self) -> None:
        """Boot to PRE-OPERATIONAL (its heartbeat stays off until 0x1017 is written)."""
        self.cia301.power_on()

    # ---- object dictionary ---------------------------------------------------------------
    def _stored(self, index: int) -> int:
        return self.node.object_dictionary[index].decode_raw(self.node.get_data(index, 0))

    @property
    def mode(self) -> int:
        return self._stored(0x6060)

    @property
    def statusword(self) -> int:
        word = PATTERN[self.state] | REMOTE
        if self.state in ("SWITCHED ON", "OPERATION ENABLED", "QUICK STOP ACTIVE"):
            word |= VOLTAGE_ENABLED
        if self.state == "OPERATION ENABLED" and self.speed == 0.0 and self.counts == self.goal:
            word |= TARGET_REACHED
        if self.acknowledged:
            word |= SETPOINT_ACK
        return word

    def _on_read(self, index: int, subindex: int, od) -> int | None:
        with self._lock:
            if index == 0x6041:
                return self.statusword
            if index == 0x6064:
                return int(self.counts)
            if index == 0x6061:
                return self.mode
            if index == 0x1001:
                return 0x01 if self.state == "FAULT" else 0x00
        return None

    def _on_write(self, index: int, subindex: int, od, data: bytes) -> None:
        if index == 0x6040:
            with self._lock:
                self._controlword(struct.unpack("<H", data)[0])

    def _on_rpdo(self, pdo_map: canopen.pdo.PdoMap) -> None:
        # The controlword last, so a new-set-point edge sees this frame's target position.
        for var in sorted(pdo_map, key=lambda v: v.index == 0x6040):
            self.node.set_data(var.index, var.subindex, var.get_data())

    def _controlword(self, word: int) -> None:
        rising = word & ~self._last_word
        self._last_word = word
        if self.state == "FAULT":
            if rising & FAULT_RESET and not self.fault_pending:
                self.state = "SWITCH ON DISABLED"
            return
        self.state = TRANSITIONS.get((self.state, _command(word)), self.state)
        if self.state != "OPERATION ENABLED":
            self.acknowledged = False
            return
        if self.mode == PROFILE_POSITION and rising & NEW_SETPOINT:
            self.goal = float(self._stored(0x607A))
            self.acknowledged = True
        elif not word & NEW_SETPOINT:
            self.acknowledged = False

    # ---- motion --------------------------------------------------------------------------
    def step(self, dt: float) -> None:
        """Advance the motor by `dt` s: approach the goal at profile speed, braking in time, or stop."""
        self.cia301.service()
        silent = self.cia301.expired_producer() is not None
        if silent and self.state != "FAULT":
            self.inject_fault(HEARTBEAT_EMCY)
        with self._lock:
            self.fault_pending = silent
            accel = float(self._stored(0x6083))
            if self.state == "QUICK STOP ACTIVE" or (self.state == "OPERATION ENABLED" and self._last_word & HALT):
                factor = QUICK_STOP_FACTOR if self.state == "QUICK STOP ACTIVE" else 1.0
                self.speed = math.copysign(max(0.0, abs(self.speed) - factor * accel * dt), self.speed)
                self.counts += self.speed * dt
                self.goal = self.counts
            elif self.state == "OPERATION ENABLED":
                self._approach(dt, accel, float(self._stored(0x6081)))
            else:
                self.speed = 0.0

    def _approach(self, dt: float, accel: float, top_speed: float) -> None:
        gap = self.goal - self.counts
        if abs(gap) <= max(abs(self.speed) * dt, 0.5) and abs(self.speed) <= accel * dt:
            self.counts, self.speed = self.goal, 0.0
            return
        # The fastest speed from which the drive can still stop on the goal.
        wanted = math.copysign(min(top_speed, math.sqrt(2.0 * accel * abs(gap))), gap)
        self.speed += max(-accel * dt, min(accel * dt, wanted - self.speed))
        moved = self.speed * dt
        if abs(moved) >= abs(gap) and moved * gap > 0:
            self.counts, self.speed = self.goal, 0.0
        else:
            self.counts += moved

    def publish(self) -> None:
        """Send each enabled TPDO with what it maps now, while OPERATIONAL."""
        if self.node.nmt.state != "OPERATIONAL" or self.feedback_stalled:
            return
        for tpdo in self.node.tpdo.values():
            if tpdo.enabled:
                for var in tpdo:
                    var.set_data(self.node.get_data(var.index, var.subindex))
                tpdo.transmit()

    @property
    def angle(self) -> float:
        """Joint angle (rad) of the motor."""
        return self.counts / self.counts_per_rad

    def inject_fault(self, code: int = 0x2310) -> None:
        """Drive fault: the motor stops, FAULT, EMCY `code`."""
        with self._lock:
            self.state, self.speed, self.goal, self.acknowledged = "FAULT", 0.0, self.counts, False
        self.node.emcy.send(code, register=0x01)
