"""Reading a CAN log back: what the controller sent, and what it sent after its safe stop."""
from __future__ import annotations

from pathlib import Path

import can

QUICK_STOP = bytes([0x02, 0x00])
GRIPPER_NODE = 16


def sent_frames(path: Path) -> list[can.Message]:
    """Frames the controller transmitted (Tx), in log order."""
    return [msg for msg in can.LogReader(str(path)) if not msg.is_rx]


def is_quick_stop(msg: can.Message) -> bool:
    """RPDO1 (0x201..0x27F) whose controlword is QUICK STOP."""
    return 0x200 < msg.arbitration_id < 0x280 and bytes(msg.data[:2]) == QUICK_STOP


def is_valve_off(msg: can.Message) -> bool:
    """RPDO1 of the suction I/O node with the valve output cleared."""
    return msg.arbitration_id == 0x200 + GRIPPER_NODE and msg.data[0] & 0x01 == 0


def split_at_quick_stop(path: Path) -> tuple[list[can.Message], list[can.Message], list[can.Message]]:
    """(sent before the first quick stop, the safe-stop burst: quick stops then the valve off, anything after)."""
    sent = sent_frames(path)
    first = next((i for i, msg in enumerate(sent) if is_quick_stop(msg)), len(sent))
    end = first
    while end < len(sent) and is_quick_stop(sent[end]):
        end += 1
    if end < len(sent) and is_valve_off(sent[end]):
        end += 1
    return sent[:first], sent[first:end], sent[end:]


def assert_safe_stop(path: Path, drives: int = 6, commanded: bool = True) -> None:
    """(`commanded`: commands went out, then) a quick stop to every drive and the valve off, then nothing at all."""
    before, burst, after = split_at_quick_stop(path)
    assert before or not commanded, "the run sent commands before the stop"
    assert sum(is_quick_stop(m) for m in burst) == drives, f"not every drive got a quick stop: {burst}"
    assert {m.arbitration_id for m in burst if is_quick_stop(m)} == {0x200 + n for n in range(1, drives + 1)}
    assert is_valve_off(burst[-1]), f"the valve was not turned off: {burst}"
    assert after == [], f"frames sent after the safe stop: {after}"
