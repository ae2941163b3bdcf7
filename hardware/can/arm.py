"""The arm driver: one CiA 402 drive per joint on CANopen, driven through canopen's BaseNode402.

Start-up, portable to any drive with the CiA 402 mandatory objects and its own EDS/DCF: NMT reset
communication and wait for each boot-up; check the device type (profile 402); heartbeat producer
(0x1017) and, where the drive has one, consumer of the controller's heartbeat (0x1016); RPDO1
(controlword, target position) and TPDO1 (statusword, actual position, sent every 10 ms)
configured through 0x1400/0x1600/0x1800/0x1A00, or read back when the mapping is fixed; profile
speed and acceleration; deceleration, position window and software limits only where the EDS has
them (the notes say which limits only the controller enforces); NMT start, profile-position
mode, OPERATION ENABLED. Every failure is one BusError line naming the drive, the object and the
drive's answer, and leaves every drive disabled.

A move sends every joint's target on RPDO1 (target first, then the new-set-point edge), waits for
the set-point acknowledge and then for target reached, watching EMCY, FAULT, the internal-limit
flag, heartbeat and feedback age and the plausibility of the feedback (`FeedbackPlausibility`) all
the while; an EMCY "error reset" (0x00xx) is no fault. Any violation quick-stops every drive, runs
the `on_halt` hooks (the suction valve), and the driver refuses to send anything else: the
`SafetyStop` it raises names the joint and the reason. Whether the drives obeyed is read back
afterwards (`pallet_suite.hardware.can.verify`).
"""
from __future__ import annotations

import math
import time
from typing import Callable

import can
import canopen
import numpy as np
from canopen.profiles.p402 import BaseNode402
from canopen.sdo.exceptions import SdoError

from pallet_suite.hardware.can import cia402 as c
from pallet_suite.hardware.can import sdo
from pallet_suite.hardware.can.bus import send_persistently
from pallet_suite.hardware.errors import BusError, SafetyStop
from pallet_suite.hardware.motion.calibration import CanLayout
from pallet_suite.hardware.safety import FeedbackPlausibility, TargetGuard, Watchdog

START_TIMEOUT_S = 1.0
POLL_S = 0.002
POSITION_WINDOW_RAD = 2e-4  # target reached within this (0x6067 where the drive has it, and the driver's check)
TPDO_PERIOD_MS = 10
DEVICE_PROFILE_402 = 0x0192
# The objects a CiA 402 drive in profile position mode must have (CiA 301 + CiA 402), with the name errors use.
MANDATORY = {0x1000: "device type", 0x1001: "error register", 0x1017: "producer heartbeat time",
             0x1400: "RPDO1 communication",
             0x1600: "RPDO1 mapping", 0x1800: "TPDO1 communication", 0x1A00: "TPDO1 mapping",
             0x6040: "controlword", 0x6041: "statusword", 0x6060: "modes of operation",
             0x6061: "modes of operation display", 0x6064: "position actual value", 0x607A: "target position",
             0x6081: "profile velocity", 0x6083: "profile acceleration"}
RPDO_OBJECTS = (0x6040, 0x607A)
TPDO_OBJECTS = (0x6041, 0x6064)


class ArmDriver:
    """Controls the drives of `layout` (in joint order, named `joint_names`) on `network`."""

    def __init__(self, network: canopen.Network, joint_names: list[str], layout: CanLayout, guard: TargetGuard,
                 max_speed: float, max_acceleration: float) -> None:
        self.network = network
        self.joint_names = joint_names
        self.layout = layout
        self.guard = guard
        self.watchdog = Watchdog(layout.heartbeat_timeout, layout.feedback_timeout)
        self.max_speed = max_speed
        self.max_acceleration = max_acceleration
        self.move_timeout_margin = layout.move_timeout_margin
        self.nodes: list[BaseNode402] = []
        self.counts_per_rad = [d.counts_per_rad for d in layout.drives]
        self.window = [max(1, math.ceil(POSITION_WINDOW_RAD * abs(cpr))) for cpr in self.counts_per_rad]
        self.emcy: list[tuple[str, int]] = []
        self.notes: list[str] = []
        self.on_halt: list[Callable[[], None]] = []
        self.monitors: list[Callable[[], None]] = []
        self.stopped: SafetyStop | None = None
        self.halted_at: float | None = None  # time.time() of the quick stop burst (or the shutdown command)
        self.peers: list[canopen.RemoteNode] = []  # other watched nodes whose frames `_resync` waits for too
        self.plausibility: list[FeedbackPlausibility] = []
        self._heartbeat: canopen.network.PeriodicMessageTask | None = None
        self._last_check: float | None = None
        for name, drive in zip(joint_names, layout.drives):
            od = sdo.load_object_dictionary(drive.eds, drive.node_id, f"drive '{name}'", MANDATORY)
            node = BaseNode402(drive.node_id, od)
            network.add_node(node)
            node.emcy.add_callback(lambda error, joint=name: None if c.is_error_reset(error.code)
                                   else self.emcy.append((joint, error.code)))
            self.nodes.append(node)

    def _device(self, index: int) -> str:
        return f"drive '{self.joint_names[index]}'"

    # ---- start-up ------------------------------------------------------------------------
    def start(self) -> None:
        """Bring every drive to OPERATION ENABLED in profile-position mode; one-line BusError, drives disabled, if not."""
        try:
            self._boot()
            self._heartbeat = self.network.send_periodic(0x700 + self.layout.controller_node_id, [0x05],
                                                         self.layout.heartbeat_period)
            for i, node in enumerate(self.nodes):
                self._configure(i, node)
            for i, node in enumerate(self.nodes):
                node.nmt.state = "OPERATIONAL"
            for i, node in enumerate(self.nodes):
                self._enable(i, node)
            self._resync(time.time())  # every drive must still beat and report after being enabled
            try:
                self.check()
            except SafetyStop as stop:
                node_id = self.nodes[self.joint_names.index(stop.joint)].id if stop.joint in self.joint_names else "?"
                raise BusError(f"drive '{stop.joint}' (node {node_id}): {stop.reason} during start-up") from None
        except BusError:
            self.disable()
            raise

    def _boot(self) -> None:
        """NMT reset communication to every drive and wait for all boot-up messages."""
        booted: set[int] = set()
        for node in self.nodes:
            node.nmt.add_heartbeat_callback(lambda state, node_id=node.id: state == 0 and booted.add(node_id))
        for node in self.nodes:
            node.nmt.state = "RESET COMMUNICATION"
        deadline = time.monotonic() + START_TIMEOUT_S
        while len(booted) < len(self.nodes) and time.monotonic() < deadline:
            time.sleep(POLL_S)
        for i, node in enumerate(self.nodes):
            if node.id not in booted:
                raise BusError(f"{sdo.where(self._device(i), node.id)}: no boot-up message within "
                               f"{START_TIMEOUT_S:.1f} s of NMT reset communication (check power, wiring, "
                               f"node id and bitrate)")

    def _configure(self, i: int, node: BaseNode402) -> None:
        """Device type, heartbeats, PDOs, motion profile and the optional objects the drive has."""
        device, od, cpr = self._device(i), node.object_dictionary, self.counts_per_rad[i]
        device_type = sdo.read(node, device, 0x1000)
        if device_type & 0xFFFF != DEVICE_PROFILE_402:
            raise BusError(f"{sdo.where(device, node.id)}: device type 0x1000:00 is 0x{device_type:08X}, "
                           f"profile {device_type & 0xFFFF} instead of 402: not a CiA 402 drive")
        if sdo.has(od, 0x1017):
            sdo.write(node, device, 0x1017, int(round(self.layout.heartbeat_period * 1000)))
        if sdo.has(od, 0x1016, 1):
            consumer_ms = int(round(self.layout.controller_heartbeat_timeout * 1000))
            sdo.write(node, device, 0x1016, (self.layout.controller_node_id << 16) | consumer_ms, 1)
        else:
            self.notes.append(f"{device}: no heartbeat consumer (0x1016): it does not stop by itself if the "
                              f"controller dies")
        self._map_pdos(i, node)
        sdo.write(node, device, 0x6081, int(round(self.max_speed * abs(cpr))))
        sdo.write(node, device, 0x6083, int(round(self.max_acceleration * abs(cpr))))
        if sdo.has(od, 0x6084):
            sdo.write(node, device, 0x6084, int(round(self.max_acceleration * abs(cpr))))
        if sdo.has(od, 0x6067):
            sdo.write(node, device, 0x6067, self.window[i])
        if sdo.has(od, 0x607D, 1) and sdo.has(od, 0x607D, 2):
            low, high = sorted(limit * cpr for limit in self.guard.limits[i])
            sdo.write(node, device, 0x607D, int(math.floor(low)), 1)
            sdo.write(node, device, 0x607D, int(math.ceil(high)), 2)
        else:
            self.notes.append(f"{device}: no software position limits (0x607D): the controller alone enforces "
                              f"the soft limits")

    def _map_pdos(self, i: int, node: BaseNode402) -> None:
        """RPDO1 <- controlword, target position; TPDO1 -> statusword, actual position (or the fixed maps, checked)."""
        device, od = self._device(i), node.object_dictionary
        rpdo, tpdo = node.rpdo[1], node.tpdo[1]
        with sdo.answering(device, node.id, "read of the PDO configuration 0x1400/0x1600/0x1800/0x1A00"):
            rpdo.read()
            tpdo.read()
        if od[0x1600][1].writable and od[0x1A00][1].writable:
            for pdo_map, objects in ((rpdo, RPDO_OBJECTS), (tpdo, TPDO_OBJECTS)):
                pdo_map.clear()
                for index in objects:
                    pdo_map.add_variable(index)
                pdo_map.trans_type = 255
                pdo_map.enabled = True
            if sdo.has(od, 0x1800, 5):
                tpdo.event_timer = TPDO_PERIOD_MS
            with sdo.answering(device, node.id, "write of RPDO1 (0x1400/0x1600)"):
                rpdo.save()
            with sdo.answering(device, node.id, "write of TPDO1 (0x1800/0x1A00)"):
                tpdo.save()
        else:
            self.notes.append(f"{device}: fixed PDO mapping, read back from the drive")
        for pdo_map, objects, what in ((rpdo, RPDO_OBJECTS, "RPDO1"), (tpdo, TPDO_OBJECTS, "TPDO1")):
            mapped = {var.index for var in pdo_map} if pdo_map.enabled else set()
            if not set(objects) <= mapped:
                raise BusError(f"{sdo.where(device, node.id)}: {what} maps "
                               f"{sorted(f'0x{m:04X}' for m in mapped) or 'nothing'} but must carry "
                               f"{', '.join(f'0x{o:04X}' for o in objects)}")
        node.setup_pdos(upload=False)
        watch = FeedbackPlausibility(self.joint_names[i], self.max_speed * abs(self.counts_per_rad[i]),
                                     TPDO_PERIOD_MS / 1000.0, 2.0 * self.window[i])
        node.tpdo[1].add_callback(lambda pdo_map: watch.on_feedback(pdo_map[0x6064].raw, pdo_map.timestamp))
        self.plausibility.append(watch)

    def _enable(self, i: int, node: BaseNode402) -> None:
        """Wait for feedback, hold the current position, profile-position mode, OPERATION ENABLED."""
        device = self._device(i)
        if node.tpdo[1].wait_for_reception(START_TIMEOUT_S) is None:
            raise BusError(f"{sdo.where(device, node.id)}: no TPDO1 (statusword, position) within "
                           f"{START_TIMEOUT_S:.1f} s of NMT start")
        node.rpdo[1][0x607A].raw = node.tpdo_values[0x6064]
        sdo.write(node, device, 0x6060, c.PROFILE_POSITION_MODE)
        deadline = time.monotonic() + START_TIMEOUT_S
        while (mode := sdo.read(node, device, 0x6061)) != c.PROFILE_POSITION_MODE:
            if time.monotonic() > deadline:
                raise BusError(f"{sdo.where(device, node.id)}: modes of operation display 0x6061:00 stays {mode}, "
                               f"not profile position ({c.PROFILE_POSITION_MODE})")
            time.sleep(POLL_S)
        try:
            node.state = "OPERATION ENABLED"
        except (RuntimeError, ValueError) as exc:
            raise BusError(f"{sdo.where(device, node.id)}: does not reach OPERATION ENABLED (statusword "
                           f"0x{node.statusword:04X}): {exc}") from None

    def disable(self) -> None:
        """After a failed start-up: disable voltage (controlword 0) on every drive that answers, then stop beating."""
        for node in self.nodes:
            if node.nmt.timestamp is None:
                continue  # never heard from: it cannot have been enabled
            try:
                node.sdo[0x6040].raw = 0
            except (SdoError, can.CanError):
                pass  # a drive that does not answer was never enabled
        self.stop_heartbeat()

    def shut_down(self) -> list[SafetyStop]:
        """Orderly end of a run: controlword shutdown (power stage off) to every drive, then each heartbeat
        consumer switched off; what failed, one SafetyStop per drive, after every other drive got both."""
        failures: list[SafetyStop] = []
        self.halted_at = time.time()
        for name, node in zip(self.joint_names, self.nodes):
            node.rpdo[1][0x6040].raw = c.CW_SHUTDOWN
            if not send_persistently(node.rpdo[1].transmit):
                failures.append(SafetyStop(name, "shutdown: the controller cannot send the controlword"))
        for i, node in enumerate(self.nodes):
            if sdo.has(node.object_dictionary, 0x1016, 1):
                try:
                    sdo.write(node, self._device(i), 0x1016, 0, 1)
                except BusError as exc:
                    failures.append(SafetyStop(self.joint_names[i], f"shutdown: {exc}"))
        return failures

    def stop_heartbeat(self) -> None:
        """Stop the controller's own heartbeat (the drives' consumers then stop them)."""
        if self._heartbeat is not None:
            self._heartbeat.stop()
            self._heartbeat = None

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
                   for node in [*self.nodes, *self.peers]):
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
            for watch in self.plausibility:
                watch.check()
            for monitor in self.monitors:
                monitor()
        except SafetyStop as stop:
            self.halt(stop)
            raise

    def halt(self, stop: SafetyStop) -> None:
        """Quick-stop every drive once (each retried through a bus-off), run `on_halt`, then refuse all commands."""
        if self.stopped is not None:
            return
        self.stopped = stop
        self.halted_at = time.time()
        for node in self.nodes:
            node.rpdo[1][0x6040].raw = c.CW_QUICK_STOP
            send_persistently(node.rpdo[1].transmit)
        for hook in self.on_halt:
            hook()

    def emergency_stop(self, reason: str = "e-stop pressed") -> SafetyStop:
        """Quick-stop every drive now; the driver sends nothing afterwards."""
        stop = SafetyStop(None, reason)
        self.halt(stop)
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
                self.halt(stop)
                raise stop
            time.sleep(POLL_S)

    def move(self, q: np.ndarray) -> np.ndarray:
        """Move all joints to `q` (rad) and wait until every drive reports target reached; the actual angles.

        A frame the controller cannot send (bus-off, a dead interface) is a safety stop too.
        """
        try:
            return self._move(q)
        except can.CanError as exc:
            stop = SafetyStop("CAN bus", f"the controller cannot send ({exc})")
            self.halt(stop)
            raise stop from None

    def _move(self, q: np.ndarray) -> np.ndarray:
        self.check()
        target = self.guard.check(q)
        for name, node in zip(self.joint_names, self.nodes):
            if node.state != "OPERATION ENABLED":
                stop = SafetyStop(name, f"drive not enabled (state {node.state}): no motion")
                self.halt(stop)
                raise stop
        seen = {id(node): node.tpdo[1].timestamp for node in self.nodes}
        for node, value, cpr in zip(self.nodes, target, self.counts_per_rad):
            node.rpdo[1][0x607A].raw = int(round(value * cpr))
            node.rpdo[1][0x6040].raw = c.CW_ENABLE_OPERATION | c.CW_NEW_SETPOINT | c.CW_CHANGE_IMMEDIATELY
            node.rpdo[1].transmit()
        # The ack comes with each drive's next TPDO; one that is later than both watchdog timeouts is a fault.
        ack_deadline = time.monotonic() + self.watchdog.heartbeat_timeout + self.watchdog.feedback_timeout
        self._wait(lambda node: node.statusword & c.SW_SETPOINT_ACK, ack_deadline, "set-point acknowledge")
        for node in self.nodes:
            node.rpdo[1][0x6040].raw = c.CW_ENABLE_OPERATION
            node.rpdo[1].transmit()
        duration = self._move_time(float(np.abs(target - self.positions).max()))
        deadline = time.monotonic() + duration + self.move_timeout_margin

        def reached(node: BaseNode402) -> bool:
            index = self.nodes.index(node)
            fresh = node.tpdo[1].timestamp != seen[id(node)]
            close = abs(node.tpdo_values[0x6064] - round(target[index] * self.counts_per_rad[index])) <= \
                self.window[index]
            return fresh and close and bool(node.statusword & c.SW_TARGET_REACHED) and \
                not node.statusword & c.SW_SETPOINT_ACK

        self._wait(reached, deadline, "target position")
        return self.positions
