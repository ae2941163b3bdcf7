"""Reading the project's YAML files (scenarios, calibration, tag registry) with one error style."""
from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from pallet_suite.errors import PalletError


def read_yaml(file: Path, error: type[PalletError], what: str) -> Any:
    """Parsed YAML of `file`; `error` naming the file if it is missing or not valid YAML."""
    if not file.is_file():
        raise error(f"{what} not found: {file}")
    try:
        return yaml.safe_load(file.read_text())
    except yaml.YAMLError as exc:
        raise error(f"{file}: not valid YAML ({str(exc).splitlines()[0]})") from None
