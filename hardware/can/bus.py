"""Opening the cell's CAN bus from configuration, with optional frame logging and bus-fault rehearsal.

Interface, channel and bitrate come from python-can's own configuration (config file, CAN_*
environment variables) with `--can-interface/--can-channel/--bitrate` overriding it and the
calibration's bitrate as the last word. The bus's `source` names where its interface came from
(the option, `can.rc`, CAN_INTERFACE or CAN_CONFIG, or the config file), for messages and the report. One python-can writer (candump .log, .asc or .blf, by
the file suffix) records every frame the controller receives (as a bus listener) and every frame
it sends (from `send_message`), in order. The bus is not opened with `receive_own_messages`:
canopen would then see its own RPDOs, take them as periodic and stop transmitting them.
"""
from __future__ import annotations

import os
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import can
import canopen

from pallet_suite.hardware.can.controller import CAN_ERR_BUSOFF, CAN_ERR_RESTARTED, ControllerWatch
from pallet_suite.hardware.errors import BusError
from pallet_suite.json_files import parse_json

LOG_SUFFIXES = (".log", ".asc", ".blf")
DRY_RUN_INTERFACE, DRY_RUN_CHANNEL = "virtual", "pallet0"
BUS_OFF_RECOVERY_S = 0.5  # a CAN controller leaves bus-off by itself after 128 x 11 recessive bits; allow for restart-ms


@dataclass(frozen=True)
class BusConfig:
    """Where the controller's CAN bus is and where each setting came from (for messages and the report)."""

    interface: str
    channel: str
    bitrate: int
    source: str

    def __str__(self) -> str:
        return f"{self.interface}:{self.channel}"


def can_config() -> dict:
    """The CAN_CONFIG environment variable's settings (python-can reads it as a JSON object); BusError in one
    line if it is not JSON within the bounds every JSON read has, or not an object ({} when unset)."""
    text = os.environ.get("CAN_CONFIG") or "{}"
    settings = parse_json(text, BusError, "CAN_CONFIG environment variable")
    if not isinstance(settings, dict):
        raise BusError(f"CAN_CONFIG environment variable: must be a JSON object of python-can settings "
                       f"(e.g. {{\"interface\": \"socketcan\"}}), got {type(settings).__name__}")
    return settings


def interface_source(interface: str | None) -> str:
    """Which of python-can's configuration sources gave the interface, in python-can's own order of precedence.

    On Linux the config files are ~/can.conf, /etc/can.conf, ~/.can and ~/.canrc, a later one overriding
    an earlier one (python-can reads can.ini only on Windows); `bustype` is the legacy spelling of `interface`.
    """
    if interface is not None:
        return "--can-interface option"
    if can.rc.get("interface") or can.rc.get("bustype"):
        return "can.rc"
    if os.environ.get("CAN_INTERFACE"):
        return "CAN_INTERFACE environment variable"
    settings = can_config()
    if settings.get("interface") or settings.get("bustype"):
        return "CAN_CONFIG environment variable"
    for path in reversed(can.util.CONFIG_FILES):
        section = can.util.load_file_config(os.path.expanduser(path))
        if section.get("interface") or section.get("bustype"):
            return f"python-can config file {path}"
    return "python-can configuration"


def resolve_bus(interface: str | None, channel: str | None, bitrate: int | None, calibration_bitrate: int,
                dry_run: bool) -> BusConfig:
    """The bus to open: options over python-can's configuration over defaults; BusError in one line if unusable.

    A dry run simulates the drives in this process on python-can's virtual bus, so it refuses any
    other interface (naming where that interface came from) instead of silently ignoring it.
    """
    given = {key: value for key, value in (("interface", interface), ("channel", channel)) if value is not None}
    can_config()  # python-can's own reading fails with a traceback on a CAN_CONFIG that is not an object
    try:
        config = can.util.load_config(config=given)
        source = interface_source(interface)
    except (can.CanInterfaceNotImplementedError, ValueError) as exc:
        if interface is not None or not dry_run:
            hint = "" if interface is not None else (": give --can-interface or set it in python-can's "
                                                    "configuration (~/.canrc, CAN_INTERFACE)")
            raise BusError(f"no usable CAN interface ({exc}){hint}") from None
        config, source = {"interface": DRY_RUN_INTERFACE, **given}, "dry-run default"
    chosen = config["interface"]
    if dry_run and chosen != DRY_RUN_INTERFACE:
        raise BusError(f"--dry-run simulates the drives on python-can's '{DRY_RUN_INTERFACE}' bus, but the {source} "
                       f"chose interface '{chosen}': drop --dry-run to use real drives, or pass --can-interface "
                       f"{DRY_RUN_INTERFACE}")
    if not dry_run and chosen == DRY_RUN_INTERFACE:
        raise BusError(f"interface '{DRY_RUN_INTERFACE}' (from the {source}) has no real drives on it: add --dry-run")
    rate = bitrate if bitrate is not None else int(config.get("bitrate") or calibration_bitrate)
    if rate <= 0:
        raise BusError(f"CAN bitrate must be positive, got {rate}")
    return BusConfig(chosen, str(config.get("channel") or DRY_RUN_CHANNEL), rate, source)


def check_log_path(path: str) -> None:
    """BusError unless `path` has a suffix python-can can write frames to here, and is not a folder, and the
    nearest existing folder above it is one this process may write in (the missing ones are created)."""
    log = Path(path)
    if log.suffix.lower() not in LOG_SUFFIXES:
        raise BusError(f"CAN log must be .log (candump), .asc or .blf, got {path}")
    if log.is_dir():
        raise BusError(f"CAN log {path} is a folder, not a file")
    ancestor = log.parent
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise BusError(f"CAN log {path}: {ancestor} is not a folder")
    if not os.access(ancestor, os.W_OK | os.X_OK) or (log.exists() and not os.access(log, os.W_OK)):
        raise BusError(f"CAN log {path}: cannot write it (permission denied)")


def send_persistently(send: Callable[[], None], within: float = BUS_OFF_RECOVERY_S) -> bool:
    """Call `send` until the frame goes out (a bus-off controller recovers) or `within` s pass; whether it went."""
    deadline = time.monotonic() + within
    while True:
        try:
            send()
            return True
        except can.CanError:
            if time.monotonic() > deadline:
                return False
            time.sleep(0.005)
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
    """A canopen Network that also hands each frame it sends to `frame_logger`.

    Two controller faults can be rehearsed on it: `bus_off(seconds)` (a bus-off CAN controller until
    it recovers: every send fails, its state reads ERROR, and it reports the bus-off and the restart
    with error frames to the listeners, as SocketCAN does) and `silence()` (a dead controller:
    nothing goes out).
    """

    frame_logger: FrameLog | None = None
    log_channel: str | None = None
    _bus_off_until = 0.0
    _silent = False

    def bus_off(self, seconds: float) -> None:
        self._bus_off_until = time.monotonic() + seconds
        self._report_error(CAN_ERR_BUSOFF)
        restart = threading.Timer(seconds, self._report_error, [CAN_ERR_RESTARTED])
        restart.daemon = True
        restart.start()

    def _report_error(self, flag: int) -> None:
        """Hand the listeners the error frame a SocketCAN controller delivers for `flag` (rehearsal only)."""
        frame = can.Message(timestamp=time.time(), arbitration_id=flag, is_extended_id=False, is_error_frame=True,
                            dlc=8, data=bytes(8), channel=self.log_channel)
        for listener in list(self.listeners):
            if isinstance(listener, can.Listener):
                listener.on_message_received(frame)

    def controller_state(self) -> can.BusState:
        """The CAN controller's state: ERROR while a rehearsed bus-off lasts, else what the interface reports
        (ACTIVE where it reports nothing)."""
        if time.monotonic() < self._bus_off_until:
            return can.BusState.ERROR
        try:
            return self.bus.state if self.bus is not None else can.BusState.ACTIVE
        except NotImplementedError:
            return can.BusState.ACTIVE

    def silence(self) -> None:
        self._silent = True

    def send_message(self, can_id: int, data: bytes, remote: bool = False) -> None:
        if self._silent:
            return
        if time.monotonic() < self._bus_off_until:
            raise can.CanOperationError("CAN controller is bus-off (transmit error counter > 255)")
        super().send_message(can_id, data, remote)
        if self.frame_logger is not None:
            self.frame_logger(can.Message(timestamp=time.time(), arbitration_id=can_id, data=bytes(data),
                                          is_extended_id=can_id > 0x7FF, is_remote_frame=remote, is_rx=False,
                                          channel=self.log_channel))


class CanLink:
    """A canopen Network on a configured python-can bus, with the frame logger attached."""

    def __init__(self, bus: BusConfig, log_path: str | None = None) -> None:
        self.bus = bus
        self.network = LoggedNetwork()
        self.network.NOTIFIER_CYCLE = NOTIFIER_CYCLE_S
        self.controller = ControllerWatch(self.network.controller_state)  # the driver polls `controller.check`
        self.network.listeners.append(self.controller)
        self.logger: FrameLog | None = None
        if log_path is not None:
            check_log_path(log_path)
            Path(log_path).parent.mkdir(parents=True, exist_ok=True)
            try:
                self.logger = FrameLog(log_path)
            except OSError as exc:
                raise BusError(f"CAN log {log_path}: cannot write it ({exc.strerror or exc})") from None
            self.network.listeners.append(self.logger)
            self.network.frame_logger = self.logger
            self.network.log_channel = bus.channel
        options = {"bitrate": bus.bitrate} if bus.interface != DRY_RUN_INTERFACE else {}
        try:
            self.network.connect(interface=bus.interface, channel=bus.channel, **options)
        except (can.CanError, OSError, ValueError, ImportError, NotImplementedError) as exc:
            if self.logger is not None:
                self.logger.stop()
            raise BusError(f"cannot open CAN interface '{bus.interface}' channel '{bus.channel}' "
                           f"({bus.source}): {exc}") from None

    def close(self) -> None:
        """Disconnect (sends nothing) and flush the log file."""
        self.network.disconnect()
        if self.logger is not None:
            self.logger.stop()
