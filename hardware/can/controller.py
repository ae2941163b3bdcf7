"""The health of the cell's own CAN controller: a bus-off is a safety stop however it shows itself.

A controller that goes bus-off (transmit error counter over 255) leaves the bus: it sends nothing,
and frames it does not send cannot fail while the arm is only waiting for a move to end. So a
bus-off must be noticed without a send failing inside it, from what the controller reports of
itself: an error frame (SocketCAN delivers CAN_ERR_BUSOFF when it goes off and CAN_ERR_RESTARTED when
it comes back; python-can enables error frames by default) and its state
(`can.BusState.ERROR`, where the interface reports one). Either is latched, so a bus-off that came
and went between two checks still stops the arm at the next one.
"""
from __future__ import annotations

import threading
from typing import Callable

import can

from pallet_suite.hardware.errors import SafetyStop

CAN_ERR_BUSOFF = 0x040     # linux/can/error.h: the controller went bus-off
CAN_ERR_RESTARTED = 0x100  # the controller restarted (it was bus-off)
BUS_OFF_FLAGS = {CAN_ERR_BUSOFF: "bus-off", CAN_ERR_RESTARTED: "restarted after bus-off"}


class ControllerWatch(can.Listener):
    """Latches the first bus-off the controller reports (error frame or state); `check` raises it as a SafetyStop.

    `state` reads the controller's state now (the bus's `state`, or a rehearsed one).
    """

    def __init__(self, state: Callable[[], can.BusState]) -> None:
        self.state = state
        self.fault: str | None = None
        self._lock = threading.Lock()

    def _latch(self, fault: str) -> None:
        with self._lock:
            if self.fault is None:
                self.fault = fault

    def on_message_received(self, msg: can.Message) -> None:
        if not msg.is_error_frame:
            return
        flags = [text for flag, text in BUS_OFF_FLAGS.items() if msg.arbitration_id & flag]
        if flags:
            self._latch(f"error frame 0x{msg.arbitration_id:08X} ({', '.join(flags)})")

    def check(self) -> None:
        """SafetyStop("CAN bus", ...) once the controller has reported a bus-off (now or since the last check)."""
        if self.state() is can.BusState.ERROR:
            self._latch("controller state ERROR")
        if self.fault is not None:
            raise SafetyStop("CAN bus", f"the controller went bus-off ({self.fault})")
