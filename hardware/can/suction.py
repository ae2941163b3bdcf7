"""The suction gripper as a CiA 401 digital output on the arm's bus: valve on RPDO1, vacuum sensor on TPDO1."""
from __future__ import annotations

import time

import canopen

from hardware.can import cia402 as c
from hardware.errors import BusError, SafetyStop

VACUUM_BIT = 0x01


class SuctionGripper:
    """Controller side of the suction I/O node at `node_id`."""

    def __init__(self, network: canopen.Network, node_id: int, timeout: float = 0.5) -> None:
        self.node = canopen.RemoteNode(node_id, str(c.GRIPPER_EDS))
        network.add_node(self.node)
        self.timeout = timeout
        self.node.tpdo.read(from_od=True)
        self.node.rpdo.read(from_od=True)
        self.node.tpdo.subscribe()

    def start(self) -> None:
        """Wait for the node's heartbeat and put it into OPERATIONAL."""
        try:
            self.node.nmt.wait_for_heartbeat(self.timeout)
        except canopen.nmt.NmtError:
            raise BusError(f"suction I/O node {self.node.id} sends no heartbeat") from None
        self.node.nmt.state = "OPERATIONAL"

    @property
    def vacuum(self) -> bool:
        return bool(self.node.tpdo[1][0].raw & VACUUM_BIT)

    def set(self, on: bool) -> None:
        """Switch the valve and wait until the vacuum sensor agrees; SafetyStop if it does not in time."""
        self.node.rpdo[1][0].raw = VACUUM_BIT if on else 0
        self.node.rpdo[1].transmit()
        deadline = time.monotonic() + self.timeout
        while self.vacuum != on:
            if time.monotonic() > deadline:
                raise SafetyStop("gripper", f"vacuum sensor did not report {'on' if on else 'off'} "
                                            f"within {self.timeout:.2f} s")
            self.node.tpdo[1].wait_for_reception(self.timeout)
