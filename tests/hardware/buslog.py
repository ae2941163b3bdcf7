"""Reading a CAN log back: what the controller sent, and what it sent after its quick stop."""
from __future__ import annotations

from pathlib import Path

import can

QUICK_STOP = bytes([0x02, 0x00])


def sent_frames(path: Path) -> list[can.Message]:
    """Frames the controller transmitted (Tx), in log order."""
    return [msg for msg in can.LogReader(str(path)) if not msg.is_rx]


def is_quick_stop(msg: can.Message) -> bool:
    """RPDO1 (0x201..0x27F) whose controlword is QUICK STOP."""
    return 0x200 < msg.arbitration_id < 0x280 and bytes(msg.data[:2]) == QUICK_STOP


def split_at_quick_stop(path: Path) -> tuple[list[can.Message], list[can.Message], list[can.Message]]:
    """(sent before the first quick stop, the quick-stop burst, anything sent after the burst)."""
    sent = sent_frames(path)
    first = next((i for i, msg in enumerate(sent) if is_quick_stop(msg)), len(sent))
    end = first
    while end < len(sent) and is_quick_stop(sent[end]):
        end += 1
    return sent[:first], sent[first:end], sent[end:]
