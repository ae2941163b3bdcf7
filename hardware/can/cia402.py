"""CiA 402 constants shared by the driver and the simulated drive: statusword bits, controlword commands, EMCY codes."""
from __future__ import annotations

from pallet_suite.scenario import ASSETS_DIR

DRIVE_EDS = ASSETS_DIR / "can" / "cia402_drive.eds"
STANDARD_DRIVE_EDS = ASSETS_DIR / "can" / "nd402_standard.eds"
GRIPPER_EDS = ASSETS_DIR / "can" / "gripper_io.eds"

# Statusword (0x6041) bits beyond the state-machine pattern.
SW_VOLTAGE_ENABLED = 1 << 4
SW_QUICK_STOP_OFF = 1 << 5  # set while quick stop is NOT active
SW_REMOTE = 1 << 9
SW_TARGET_REACHED = 1 << 10
SW_INTERNAL_LIMIT = 1 << 11
SW_SETPOINT_ACK = 1 << 12

# Controlword (0x6040) bits and commands for profile position mode.
CW_ENABLE_OPERATION = 0x000F
CW_SHUTDOWN = 0x0006
CW_QUICK_STOP = 0x0002
CW_NEW_SETPOINT = 1 << 4
CW_CHANGE_IMMEDIATELY = 1 << 5
CW_HALT = 1 << 8
CW_FAULT_RESET = 1 << 7

PROFILE_POSITION_MODE = 1

EMCY_HEARTBEAT = 0x8130  # heartbeat consumer timed out

# EMCY error codes (CiA 301 / 402) used by the simulated drive and named in reports.
EMCY_TEXT = {
    0x2310: "continuous over-current",
    0x3210: "DC link over-voltage",
    0x4310: "drive over-temperature",
    0x7121: "motor blocked",
    0x8611: "following error",
    0x8130: "heartbeat or life guard error",
}


def emcy_text(code: int) -> str:
    """Human-readable meaning of an EMCY error code."""
    return f"EMCY 0x{code:04X} ({EMCY_TEXT.get(code, 'device-specific error')})"
