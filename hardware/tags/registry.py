"""The tag registry: which box (size, density, rigidity) each AprilTag id names (`assets/tags/registry.yaml`)."""
from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from pathlib import Path

from pallet_suite.hardware.errors import TagError
from pallet_suite.boxes import Box
from pallet_suite.errors import PalletError
from pallet_suite.scenario import ASSETS_DIR, Scenario
from pallet_suite.yaml_files import read_yaml

DEFAULT_REGISTRY = ASSETS_DIR / "tags" / "registry.yaml"


@dataclass(frozen=True)
class TagRegistry:
    """Tag id -> Box (in the registry's unit), the tag side in metres, and the file it came from."""

    boxes: dict[int, Box]
    tag_size: float
    unit: str
    source: str = ""

    def box(self, tag_id: int) -> Box:
        """The box tag `tag_id` names; TagError (never a guess) if the id is not registered."""
        if tag_id not in self.boxes:
            raise TagError(f"tag {tag_id} is not in the registry {self.source} (known ids "
                           f"{sorted(self.boxes)}): refusing to guess its box")
        return self.boxes[tag_id]

    def check_scenario(self, scenario: Scenario) -> None:
        """The registry must name exactly the scenario's boxes (types and counts, same unit)."""
        if self.unit != scenario.unit:
            raise TagError(f"tag registry unit '{self.unit}' differs from the scenario's '{scenario.unit}'")
        registered = Counter(self.boxes.values())
        expected = Counter(scenario.boxes)
        if registered != expected:
            missing = sorted(str(b.to_dict()) for b in (expected - registered))
            extra = sorted(str(b.to_dict()) for b in (registered - expected))
            raise TagError(f"tag registry {self.source} does not match scenario '{scenario.name}': "
                           f"missing {missing or 'none'}, not in the scenario {extra or 'none'}")


def load_registry(path: str | Path | None = None) -> TagRegistry:
    """Read and validate a tag registry file (the bundled one by default)."""
    file = Path(path) if path is not None else DEFAULT_REGISTRY
    data = read_yaml(file, TagError, "tag registry")
    if not isinstance(data, dict) or not isinstance(data.get("tags"), dict) or not data["tags"]:
        raise TagError(f"{file}: needs a non-empty 'tags' mapping of id -> box")
    size = data.get("tag_size_m")
    if isinstance(size, bool) or not isinstance(size, (int, float)) or not size > 0:
        raise TagError(f"{file}: 'tag_size_m' must be a positive number, got {size!r}")
    boxes = {}
    for tag_id, entry in data["tags"].items():
        if isinstance(tag_id, bool) or not isinstance(tag_id, int) or tag_id < 0:
            raise TagError(f"{file}: tag id {tag_id!r} must be a non-negative integer")
        try:
            boxes[tag_id] = Box.from_dict(entry)
        except PalletError as exc:
            raise TagError(f"{file}: tag {tag_id}: {exc}") from None
    return TagRegistry(boxes, float(size), str(data.get("unit", "inch")), str(file))
