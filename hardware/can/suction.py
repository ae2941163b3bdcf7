"""The suction gripper as a CiA 401 digital output on the arm's bus: valve on RPDO1, vacuum sensor on TPDO1.

Commands go out only while `interlock()` names no safety stop (a valve command after an EMCY is
refused); `check()` watches the node as the driver watches a drive (its EMCY, heartbeat and TPDO
age) and the vacuum while a box is held; `valve_off()` is the safe-stop action, and
`verify_off()` reads the valve's output back from the node.
"""
from __future__ import annotations

import time
from pathlib import Path
from typing import Callable

import canopen

from pallet_suite.hardware.can import sdo
from pallet_suite.hardware.can.bus import send_persistently
from pallet_suite.hardware.can.cia402 import emcy_text, is_error_reset
from pallet_suite.hardware.can.verify import DeviceCheck, verify_valve
from pallet_suite.hardware.errors import BusError, SafetyStop
from pallet_suite.hardware.safety import Watchdog

VACUUM_BIT = 0x01
# The objects the controller uses on the I/O node (CiA 301 and CiA 401 digital inputs/outputs).
GRIPPER_OBJECTS = {0x1000: "device type", 0x1001: "error register", 0x1017: "producer heartbeat time",
                   0x1400: "RPDO1 communication", 0x1600: "RPDO1 mapping", 0x1800: "TPDO1 communication",
                   0x1A00: "TPDO1 mapping", 0x6000: "digital inputs", 0x6200: "digital outputs"}


class SuctionGripper:
    """Controller side of the suction I/O node at `node_id` (object dictionary `eds`), its heartbeat
    producer set to `heartbeat_period` s and judged, with its TPDO, by `watchdog`."""

    def __init__(self, network: canopen.Network, node_id: int, eds: Path,
                 interlock: Callable[[], SafetyStop | None], watchdog: Watchdog, heartbeat_period: float,
                 timeout: float = 0.5) -> None:
        self.node = canopen.RemoteNode(node_id, sdo.load_object_dictionary(eds, node_id, "suction I/O node",
                                                                            GRIPPER_OBJECTS))
        network.add_node(self.node)
        self.interlock = interlock
        self.watchdog = watchdog
        self.heartbeat_period = heartbeat_period
        self.timeout = timeout
        self.holding = False
        self.emcy: list[int] = []
        self.valve_off_at: float | None = None
        self.node.emcy.add_callback(lambda error: None if is_error_reset(error.code) else self.emcy.append(error.code))
        self.node.tpdo.read(from_od=True)
        self.node.rpdo.read(from_od=True)
        self.node.tpdo.subscribe()

    def start(self) -> None:
        """Wait for the node's heartbeat and put it into OPERATIONAL."""
        try:
            self.node.nmt.wait_for_heartbeat(self.timeout)
        except canopen.nmt.NmtError:
            raise BusError(f"suction I/O node {self.node.id} sends no heartbeat") from None
        sdo.write(self.node, "suction I/O node", 0x1017, int(round(self.heartbeat_period * 1000)))
        self.node.nmt.state = "OPERATIONAL"
        if self.node.tpdo[1].wait_for_reception(self.timeout) is None:
            raise BusError(f"{sdo.where('suction I/O node', self.node.id)}: no TPDO1 (vacuum sensor) within "
                           f"{self.timeout:.1f} s of NMT start")

    @property
    def vacuum(self) -> bool:
        return bool(self.node.tpdo[1][0].raw & VACUUM_BIT)

    def _send(self, on: bool) -> None:
        self.node.rpdo[1][0].raw = VACUUM_BIT if on else 0
        self.node.rpdo[1].transmit()

    def set(self, on: bool, check: Callable[[], None]) -> None:
        """Switch the valve and wait until the vacuum sensor agrees, running `check` (the arm's monitor) meanwhile.

        Refused (the pending SafetyStop raised) after a safety stop; SafetyStop if the sensor disagrees in time.
        """
        check()
        stopped = self.interlock()
        if stopped is not None:
            raise stopped
        self._send(on)
        deadline = time.monotonic() + self.timeout
        while self.vacuum != on:
            check()
            if time.monotonic() > deadline:
                raise SafetyStop("gripper", f"vacuum sensor did not report {'on' if on else 'off'} "
                                            f"within {self.timeout:.2f} s")
            self.node.tpdo[1].wait_for_reception(self.timeout)
        self.holding = on

    def check(self) -> None:
        """SafetyStop on an EMCY from the node, its heartbeat or vacuum TPDO older than the watchdog allows, or
        the vacuum lost while a box is held (the box may fall)."""
        if self.emcy:
            raise SafetyStop("gripper", f"I/O node {self.node.id} fault: {emcy_text(self.emcy[0])}")
        self.watchdog.check("gripper", self.node.nmt.timestamp, self.node.tpdo[1].timestamp, time.time())
        if self.holding and not self.vacuum:
            self.holding = False
            raise SafetyStop("gripper", "vacuum lost while holding a box")

    def valve_off(self) -> None:
        """Close the valve now, through a bus-off if need be (the safe-stop action; no waiting for the sensor)."""
        self.holding = False
        self.valve_off_at = time.time()
        send_persistently(lambda: self._send(False))

    def verify_off(self) -> DeviceCheck:
        """Read the valve's output back from the node after `valve_off()`, escalating while it reads open."""
        return verify_valve(self.node, self.valve_off_at or time.time(), lambda: send_persistently(
            lambda: self._send(False)))
