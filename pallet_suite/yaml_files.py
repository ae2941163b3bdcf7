"""Reading the project's YAML files (scenarios, calibration, tag registry) with one error style."""
from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from pallet_suite.errors import PalletError


def read_yaml(file: Path, error: type[PalletError], what: str) -> Any:
    """Parsed YAML of `file`; `error` naming the file if it is missing, unreadable, not UTF-8 or not valid YAML."""
    if not file.is_file():
        raise error(f"{what} not found: {file}")
    try:
        return yaml.safe_load(file.read_text(encoding="utf-8"))
    except UnicodeDecodeError as exc:
        raise error(f"{file}: not UTF-8 text (byte {exc.start})") from None
    except OSError as exc:
        raise error(f"{file}: unreadable ({exc.strerror or exc})") from None
    except yaml.YAMLError as exc:
        raise error(f"{file}: not valid YAML ({str(exc).splitlines()[0]})") from None
