"""Opening the cell's CAN bus from configuration (`--can-interface`, `--can-channel`) with optional frame logging.

One python-can logger (ASC or BLF, picked by the file suffix) records every frame the controller
receives (as a bus listener) and every frame it sends (from `send_message`), in order. The bus is
not opened with `receive_own_messages`: canopen would then see its own RPDOs, take them as periodic
and stop transmitting them.
"""
from __future__ import annotations

import threading
import time
from pathlib import Path

import can
import canopen

from hardware.errors import BusError

LOG_SUFFIXES = (".asc", ".blf")
# How long the receive thread blocks per read: it bounds how long a disconnect waits (canopen's default is 1 s).
NOTIFIER_CYCLE_S = 0.05


class FrameLog(can.Listener):
    """A python-can log writer fed from two threads (receive and send), one frame at a time."""

    def __init__(self, path: str) -> None:
        self.writer = can.Logger(path)
        self._lock = threading.Lock()
        self._open = True

    def on_message_received(self, msg: can.Message) -> None:
        with self._lock:
            if self._open:
                self.writer.on_message_received(msg)

    def stop(self) -> None:
        with self._lock:
            if self._open:
                self._open = False
                self.writer.stop()


class LoggedNetwork(canopen.Network):
    """A canopen Network that also hands each frame it sends to `frame_logger`."""

    frame_logger: FrameLog | None = None

    def send_message(self, can_id: int, data: bytes, remote: bool = False) -> None:
        super().send_message(can_id, data, remote)
        if self.frame_logger is not None:
            self.frame_logger(can.Message(timestamp=time.time(), arbitration_id=can_id, data=bytes(data),
                                          is_extended_id=can_id > 0x7FF, is_remote_frame=remote, is_rx=False,
                                          channel=self.bus.channel_info if self.bus else None))


class CanLink:
    """A canopen Network on a configured python-can bus, with the frame logger attached."""

    def __init__(self, interface: str, channel: str, bitrate: int | None = None, log_path: str | None = None) -> None:
        self.interface, self.channel = interface, channel
        self.network = LoggedNetwork()
        self.network.NOTIFIER_CYCLE = NOTIFIER_CYCLE_S
        self.logger: FrameLog | None = None
        if log_path is not None:
            if Path(log_path).suffix.lower() not in LOG_SUFFIXES:
                raise BusError(f"CAN log must be .asc or .blf, got {log_path}")
            self.logger = FrameLog(log_path)
            self.network.listeners.append(self.logger)
            self.network.frame_logger = self.logger
        options = {"bitrate": bitrate} if bitrate and interface != "virtual" else {}
        try:
            self.network.connect(interface=interface, channel=channel, **options)
        except (can.CanError, OSError, ValueError, ImportError, NotImplementedError) as exc:
            if self.logger is not None:
                self.logger.stop()
            raise BusError(f"cannot open CAN interface '{interface}' channel '{channel}': {exc}") from None

    def close(self) -> None:
        """Disconnect (sends nothing) and flush the log file."""
        self.network.disconnect()
        if self.logger is not None:
            self.logger.stop()
