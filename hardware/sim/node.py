"""CiA 301 behaviour every simulated node shares, whatever its profile, on a canopen LocalNode with its own EDS:

- an NMT reset (node or communication) restores the communication objects (0x1000-0x1FFF) to their
  EDS defaults, sends the boot-up message and enters PRE-OPERATIONAL, heartbeat from 0x1017;
- the PDO configuration the controller wrote to 0x1400/0x1600/0x1800/0x1A00 takes effect when
  the node enters OPERATIONAL;
- heartbeat consumer (0x1016, where the EDS has it): each producer named there is watched from
  its first heartbeat on, and `expired_producer()` names one that fell silent (CiA 301 7.2.8.3.2.2).
"""
from __future__ import annotations

import time
from typing import Callable

import canopen

HEARTBEAT_CONSUMER = 0x1016


class SimulatedNode:
    """The CiA 301 side of one simulated node on `network` at `node_id`; `on_rpdo` gets every received RPDO."""

    def __init__(self, network: canopen.Network, node_id: int, eds: str,
                 on_rpdo: Callable[[canopen.pdo.PdoMap], None]) -> None:
        self.node = canopen.LocalNode(node_id, eds)
        network.add_node(self.node)
        self.network = network
        self._operational = False
        self._consumer: dict[int, float] = {}  # producer id -> consumer time (s)
        self._beats: dict[int, float] = {}     # producer id -> last heartbeat (monotonic s)
        self.node.add_write_callback(self._on_write)
        self.node.rpdo.read(from_od=True)
        self.node.tpdo.read(from_od=True)
        for rpdo in self.node.rpdo.values():
            rpdo.add_callback(on_rpdo)

    def power_on(self) -> None:
        """Boot: INITIALISING -> PRE-OPERATIONAL, which starts the heartbeat from 0x1017."""
        self.node.nmt.state = "PRE-OPERATIONAL"

    def service(self) -> None:
        """One tick of housekeeping: reboot after an NMT reset, apply the PDO configuration on entering OPERATIONAL."""
        state = self.node.nmt.state
        if state == "INITIALISING":
            for index in [i for i in self.node.data_store if 0x1000 <= i < 0x2000]:
                del self.node.data_store[index]
            self._consumer.clear()
            self._beats.clear()
            self.node.nmt.state = "RESET COMMUNICATION"  # canopen's NMT slave sends the boot-up message
            self.power_on()
        operational = state == "OPERATIONAL"
        if operational and not self._operational:
            self.node.rpdo.read(from_od=False)
            self.node.tpdo.read(from_od=False)
        self._operational = operational

    def _on_write(self, index: int, subindex: int, od, data: bytes) -> None:
        if index != HEARTBEAT_CONSUMER or subindex == 0:
            return
        value = od.decode_raw(data)
        producer, milliseconds = (value >> 16) & 0x7F, value & 0xFFFF
        if producer and milliseconds:
            self._consumer[producer] = milliseconds / 1000.0
            self.network.subscribe(0x700 + producer, self._on_heartbeat)

    def _on_heartbeat(self, can_id: int, data: bytearray, timestamp: float) -> None:
        self._beats[can_id - 0x700] = time.monotonic()

    def expired_producer(self) -> int | None:
        """A consumed producer whose last heartbeat is older than its consumer time (None: all alive or unwatched)."""
        now = time.monotonic()
        for producer, limit in self._consumer.items():
            seen = self._beats.get(producer)
            if seen is not None and now - seen > limit:
                return producer
        return None
