"""The arm driver: one CiA 402 drive per joint on CANopen, driven through canopen's BaseNode402.

Start-up: wait for each drive's heartbeat, upload its PDO configuration by SDO, write its software
limits and motion profile, NMT start, profile-position mode, state machine to OPERATION ENABLED.
A move sends every joint's target on RPDO1 (target first, then the new-set-point edge), waits for
the set-point acknowledge and then for target reached, watching EMCY, FAULT, the internal-limit
flag, heartbeat and feedback age all the while. Any violation quick-stops every drive and the
driver refuses to send anything else: the `SafetyStop` it raises names the joint and the reason.
"""
from __future__ import annotations

import math
import time

import canopen
import numpy as np
from canopen.profiles.p402 import BaseNode402

from hardware.can import cia402 as c
from hardware.errors import BusError, SafetyStop
from hardware.safety import TargetGuard, Watchdog

START_TIMEOUT_S = 1.0
POLL_S = 0.002
POSITION_WINDOW = 20  # counts (0x6067); 2e-4 rad at 1e5 counts/rad


class ArmDriver:
    """Controls the drives `node_ids` (in joint order, named `joint_names`) on `network`."""

    def __init__(self, network: canopen.Network, joint_names: list[str], node_ids: tuple[int, ...],
                 guard: TargetGuard, watchdog: Watchdog, max_speed: float, max_acceleration: float,
                 move_timeout_margin: float) -> None:
        self.joint_names = joint_names
        self.guard = guard
        self.watchdog = watchdog
        self.max_speed = max_speed
        self.max_acceleration = max_acceleration
        self.move_timeout_margin = move_timeout_margin
        self.nodes: list[BaseNode402] = []
        self.counts_per_rad: list[int] = []
        self.emcy: list[tuple[str, int]] = []
        self.stopped: SafetyStop | None = None
        self._last_check: float | None = None
        for name, node_id in zip(joint_names, node_ids):
            node = BaseNode402(node_id, str(c.DRIVE_EDS))
            network.add_node(node)
            node.emcy.add_callback(lambda error, joint=name: self.emcy.append((joint, error.code)))
            self.nodes.append(node)

    # ---- start-up ------------------------------------------------------------------------
    def start(self) -> None:
        """Bring every drive to OPERATION ENABLED in profile-position mode; BusError names a drive that fails."""
        for name, node in zip(self.joint_names, self.nodes):
            try:
                node.nmt.wait_for_heartbeat(START_TIMEOUT_S)
            except canopen.nmt.NmtError:
                raise BusError(f"drive '{name}' (node {node.id}) sends no heartbeat") from None
            try:
                node.setup_402_state_machine(read_pdos=True)
                cpr = node.sdo[0x2000].raw
                low, high = self.guard.limits[self.joint_names.index(name)]
                node.sdo[0x607D][1].raw = int(math.floor(low * cpr))
                node.sdo[0x607D][2].raw = int(math.ceil(high * cpr))
                node.sdo[0x6081].raw = int(self.max_speed * cpr)
                node.sdo[0x6083].raw = int(self.max_acceleration * cpr)
                node.sdo[0x6084].raw = int(self.max_acceleration * cpr)
                node.sdo[0x6067].raw = POSITION_WINDOW
            except canopen.SdoError as exc:
                raise BusError(f"drive '{name}' (node {node.id}): SDO failed during set-up: {exc}") from None
            self.counts_per_rad.append(cpr)
            node.nmt.state = "OPERATIONAL"
        for name, node in zip(self.joint_names, self.nodes):
            node.tpdo[1].wait_for_reception(START_TIMEOUT_S)
            node.rpdo[1]["Target position"].raw = node.tpdo_values[0x6064]
            node.op_mode = "PROFILED POSITION"
            try:
                node.state = "OPERATION ENABLED"
            except RuntimeError as exc:
                raise BusError(f"drive '{name}' (node {node.id}) does not reach OPERATION ENABLED: {exc}") from None

    # ---- monitoring ----------------------------------------------------------------------
    @property
    def positions(self) -> np.ndarray:
        """Last reported actual joint angles (rad)."""
        return np.array([node.tpdo_values[0x6064] / cpr for node, cpr in zip(self.nodes, self.counts_per_rad)])

    def _resync(self, resumed: float) -> None:
        """After the controller itself was away (planning, reading the camera), wait for fresh messages.

        Ages only count while the controller listens: frames its busy process could not take in
        are not the drives' fault. Each drive gets one timeout to send a heartbeat and a TPDO newer
        than `resumed`; the regular check then judges whatever arrived.
        """
        deadline = time.monotonic() + max(self.watchdog.heartbeat_timeout, self.watchdog.feedback_timeout)
        while time.monotonic() < deadline:
            if all((node.nmt.timestamp or 0) > resumed and (node.tpdo[1].timestamp or 0) > resumed
                   for node in self.nodes):
                return
            time.sleep(POLL_S)

    def check(self) -> None:
        """Raise SafetyStop (after quick-stopping) on EMCY, FAULT, internal limit, heartbeat or feedback age."""
        if self.stopped is not None:
            raise self.stopped
        now = time.time()
        if self._last_check is not None and now - self._last_check > self.watchdog.feedback_timeout / 2:
            self._resync(now)
        self._last_check = time.time()
        try:
            if self.emcy:
                joint, code = self.emcy[0]
                raise SafetyStop(joint, f"drive fault: {c.emcy_text(code)}")
            now = time.time()
            for name, node in zip(self.joint_names, self.nodes):
                self.watchdog.check(name, node.nmt.timestamp, node.tpdo[1].timestamp, now)
                if node.is_faulted():
                    raise SafetyStop(name, f"drive in FAULT (statusword 0x{node.statusword:04X})")
                if node.statusword & c.SW_INTERNAL_LIMIT:
                    raise SafetyStop(name, f"drive position limit active at {math.degrees(self.positions[self.nodes.index(node)]):.1f} deg")
        except SafetyStop as stop:
            self._halt(stop)
            raise

    def _halt(self, stop: SafetyStop) -> None:
        """Quick-stop every drive once, then refuse all further commands."""
        if self.stopped is not None:
            return
        self.stopped = stop
        for node in self.nodes:
            node.rpdo[1]["Controlword"].raw = c.CW_QUICK_STOP
            node.rpdo[1].transmit()

    def emergency_stop(self, reason: str = "e-stop pressed") -> SafetyStop:
        """Quick-stop every drive now; the driver sends nothing afterwards."""
        stop = SafetyStop(None, reason)
        self._halt(stop)
        return self.stopped

    # ---- motion --------------------------------------------------------------------------
    def _move_time(self, distance: float) -> float:
        """Duration of a trapezoidal profile over `distance` rad at the configured speed and acceleration."""
        ramp = self.max_speed ** 2 / self.max_acceleration
        if distance <= ramp:
            return 2.0 * math.sqrt(distance / self.max_acceleration)
        return distance / self.max_speed + self.max_speed / self.max_acceleration

    def _wait(self, condition, deadline: float, what: str) -> None:
        while True:
            self.check()
            pending = [name for name, node in zip(self.joint_names, self.nodes) if not condition(node)]
            if not pending:
                return
            if time.monotonic() > deadline:
                stop = SafetyStop(pending[0], f"{what} not reached in time")
                self._halt(stop)
                raise stop
            time.sleep(POLL_S)

    def move(self, q: np.ndarray) -> np.ndarray:
        """Move all joints to `q` (rad) and wait until every drive reports target reached; the actual angles."""
        self.check()
        target = self.guard.check(q)
        for name, node in zip(self.joint_names, self.nodes):
            if node.state != "OPERATION ENABLED":
                stop = SafetyStop(name, f"drive not enabled (state {node.state}): no motion")
                self._halt(stop)
                raise stop
        seen = {id(node): node.tpdo[1].timestamp for node in self.nodes}
        for node, value, cpr in zip(self.nodes, target, self.counts_per_rad):
            node.rpdo[1]["Target position"].raw = int(round(value * cpr))
            node.rpdo[1]["Controlword"].raw = c.CW_ENABLE_OPERATION | c.CW_NEW_SETPOINT | c.CW_CHANGE_IMMEDIATELY
            node.rpdo[1].transmit()
        # The ack comes with each drive's next TPDO; one that is later than both watchdog timeouts is a fault.
        ack_deadline = time.monotonic() + self.watchdog.heartbeat_timeout + self.watchdog.feedback_timeout
        self._wait(lambda node: node.statusword & c.SW_SETPOINT_ACK, ack_deadline, "set-point acknowledge")
        for node in self.nodes:
            node.rpdo[1]["Controlword"].raw = c.CW_ENABLE_OPERATION
            node.rpdo[1].transmit()
        duration = self._move_time(float(np.abs(target - self.positions).max()))
        deadline = time.monotonic() + duration + self.move_timeout_margin

        def reached(node: BaseNode402) -> bool:
            index = self.nodes.index(node)
            fresh = node.tpdo[1].timestamp != seen[id(node)]
            close = abs(node.tpdo_values[0x6064] - round(target[index] * self.counts_per_rad[index])) <= POSITION_WINDOW
            return fresh and close and bool(node.statusword & c.SW_TARGET_REACHED) and \
                not node.statusword & c.SW_SETPOINT_ACK

        self._wait(reached, deadline, "target position")
        return self.positions
