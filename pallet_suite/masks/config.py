"""Checks shared by the mask networks' configs, which arrive from files a user may hand us (mask.json).

A config that names an unknown field, or gives a size that is not a positive integer (a bool, a
float, NaN, a string) or past a limit that keeps the network buildable, is a NetworkConfigError
naming the field; so is a threshold outside (0, 1). A bad file is refused before any network is built.
"""
from __future__ import annotations

import math
from typing import Any, Mapping

from pallet_suite.errors import PalletError

MAX_SIZE = 1024  # channels, depth levels or grid cells: far past any useful mask network, well short of memory


class NetworkConfigError(PalletError):
    """A mask network's config has an unknown field or a value no network can have."""


def fields(data: Any, known: tuple[str, ...], required: tuple[str, ...], what: str) -> Mapping[str, Any]:
    """`data` once it is a mapping with every `required` field and no field outside `known`."""
    if not isinstance(data, Mapping):
        raise NetworkConfigError(f"{what} config must be a mapping, got {type(data).__name__}")
    unknown = sorted(set(map(str, data)) - set(known))
    if unknown:
        raise NetworkConfigError(f"{what} config has unknown fields {unknown} (known: {', '.join(known)})")
    missing = [key for key in required if key not in data]
    if missing:
        raise NetworkConfigError(f"{what} config lacks {', '.join(missing)}")
    return data


def size(value: Any, name: str, limit: int = MAX_SIZE) -> int:
    """`value` if it is an integer in 1..limit (not a bool, not a float); NetworkConfigError naming `name`."""
    if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= limit:
        raise NetworkConfigError(f"mask network '{name}' must be an integer from 1 to {limit}, got {value!r}")
    return value


def probability(value: Any, name: str) -> float:
    """`value` as a float if it is a real number strictly between 0 and 1; NetworkConfigError naming `name`."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (math.isfinite(value) and 0 < value < 1):
        raise NetworkConfigError(f"mask '{name}' must be a number strictly between 0 and 1, got {value!r}")
    return float(value)
