"""SDO access that fails in one line a technician can act on: the device, its node id, the object
(index:subindex and name) and what the drive answered (abort code and its CiA 301 meaning), or
that it did not answer at all. Also the object dictionary of a node, read from its EDS/DCF."""
from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

import canopen
from canopen.objectdictionary import ObjectDictionary, ObjectDictionaryError
from canopen.sdo.exceptions import SdoAbortedError, SdoCommunicationError, SdoError

from pallet_suite.hardware.errors import BusError


def where(device: str, node_id: int) -> str:
    """How errors name a node: `drive 'elbow_joint' (node 3)`."""
    return f"{device} (node {node_id})"


def object_name(index: int, subindex: int) -> str:
    return f"0x{index:04X}:{subindex:02X}"


def load_object_dictionary(path: Path, node_id: int, device: str,
                           required: dict[int, str] | None = None) -> ObjectDictionary:
    """The node's object dictionary from its EDS or DCF; BusError naming the file when it cannot be read
    (not text, not an EDS) or lacks one of the `required` objects (index -> what it is)."""
    try:
        od = canopen.import_od(str(path), node_id)
    except (OSError, ObjectDictionaryError, ValueError, KeyError) as exc:  # UnicodeDecodeError is a ValueError
        detail = " ".join(str(exc).split())[:160]
        raise BusError(f"{where(device, node_id)}: cannot read object dictionary {path}: {detail}") from None
    missing = [f"0x{index:04X} ({what})" for index, what in (required or {}).items() if index not in od]
    if missing:
        raise BusError(f"{where(device, node_id)}: its object dictionary {Path(path).name} lacks the mandatory "
                       f"object {', '.join(missing)}")
    return od


def _answer(exc: SdoError) -> str:
    if isinstance(exc, SdoAbortedError):
        return f"aborted with 0x{exc.code:08X} ({SdoAbortedError.CODES.get(exc.code, 'manufacturer-specific code')})"
    if isinstance(exc, SdoCommunicationError):
        return f"got no answer ({exc})"
    return f"failed ({exc})"


@contextmanager
def answering(device: str, node_id: int, what: str) -> Iterator[None]:
    """Turn any SDO failure inside the block into one BusError line: `<device> (node N): SDO <what> <answer>`."""
    try:
        yield
    except SdoError as exc:
        raise BusError(f"{where(device, node_id)}: SDO {what} {_answer(exc)}") from None


def _variable(node: canopen.RemoteNode, index: int, subindex: int | None):
    entry = node.sdo[index]
    return entry if subindex is None else entry[subindex]


def read(node: canopen.RemoteNode, device: str, index: int, subindex: int | None = None) -> int:
    """Upload a number by SDO; BusError on abort or silence."""
    with answering(device, node.id, f"read of {object_name(index, subindex or 0)}"):
        return _variable(node, index, subindex).raw


def write(node: canopen.RemoteNode, device: str, index: int, value: int, subindex: int | None = None) -> None:
    """Download a number by SDO; BusError on abort or silence."""
    with answering(device, node.id, f"write of {value} to {object_name(index, subindex or 0)}"):
        _variable(node, index, subindex).raw = value


def has(od: ObjectDictionary, index: int, subindex: int | None = None) -> bool:
    """Whether the object (and sub-index) is in the node's object dictionary."""
    if index not in od:
        return False
    return subindex is None or subindex in od[index]
