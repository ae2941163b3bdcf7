"""A simulated CiA 401 digital I/O node driving the suction cup: output bit 0 opens the vacuum valve,
input bit 0 reports vacuum established one tick later."""
from __future__ import annotations

import threading

import canopen

from pallet_suite.hardware.can import cia402 as c

VACUUM_BIT = 0x01


class SimulatedSuctionIO:
    """The suction gripper's I/O node on `network` at `node_id`."""

    def __init__(self, network: canopen.Network, node_id: int, eds: str = str(c.GRIPPER_EDS)) -> None:
        self.node = canopen.LocalNode(node_id, eds)
        network.add_node(self.node)
        self.outputs = 0
        self.inputs = 0
        self.leaking = False
        self._lock = threading.Lock()
        self.node.add_write_callback(self._on_write)
        self.node.add_read_callback(self._on_read)
        self.node.rpdo.read(from_od=True)
        self.node.tpdo.read(from_od=True)
        self.node.rpdo[1].add_callback(self._on_rpdo)
        self.node.rpdo.subscribe()
        self._tpdo = self.node.tpdo[1]

    def power_on(self) -> None:
        self.node.nmt.state = "PRE-OPERATIONAL"

    def _on_write(self, index: int, subindex: int, od, data: bytes) -> None:
        if index == 0x6200 and subindex == 1:
            with self._lock:
                self.outputs = od.decode_raw(data)

    def _on_read(self, index: int, subindex: int, od) -> int | None:
        if index == 0x6000 and subindex == 1:
            return self.inputs
        return None

    def _on_rpdo(self, pdo_map) -> None:
        for var in pdo_map:
            self.node.set_data(var.index, var.subindex, var.get_data())

    @property
    def suction(self) -> bool:
        return bool(self.outputs & VACUUM_BIT)

    def step(self, dt: float) -> None:
        """Vacuum follows the valve output (one tick of delay), unless the cup leaks."""
        with self._lock:
            self.inputs = VACUUM_BIT if self.outputs & VACUUM_BIT and not self.leaking else 0

    def lose_vacuum(self) -> None:
        """The cup leaks (torn box skin, worn lip): the vacuum sensor drops although the valve is open."""
        with self._lock:
            self.leaking = True

    def publish(self) -> None:
        if self.node.nmt.state != "OPERATIONAL":
            return
        self._tpdo[0].raw = self.inputs
        self._tpdo.transmit()
