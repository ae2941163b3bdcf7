"""A distribution of box catalogs: what a planner trained across catalogs sees, one new catalog per episode.

A scenario with `catalog_draw:` keeps its pallet, buffer, orientations, physics and thresholds, and at
every episode's start draws its box catalog afresh: a number of box types, each with a size on the
grid, a density (log-uniform: densities span orders of magnitude) and a rigidity within the given
ranges, then boxes of those types (each one a type drawn at random, every type at least once) until the
next would take their volume past the drawn share of the pallet, or the box limit is reached. The
scenario's own `boxes` stay its reference catalog: they set the scales a planner reads box properties
against (`pallet_suite.planners.features.BoxScales`); the arm targets, which build one fixed catalog,
refuse a scenario that draws.

    catalog_draw:
      types: [2, 6]          # box types per catalog
      side: [4, 13]          # length and width of a box (scenario units)
      height: [2, 10]        # height of a box
      density: [100, 5000]   # kg/m^3
      rigidity: [0.5, 3]
      fill: [0.5, 0.7]       # the catalog's volume over the pallet's
      max_boxes: 60
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from pallet_suite.boxes import DENSITY, RIGIDITY, Box
from pallet_suite.errors import ScenarioError
from pallet_suite.schema import Bound, integer, mapping

DRAW_KEYS = ("types", "side", "height", "density", "rigidity", "fill", "max_boxes")
MAX_TYPES = 50
MAX_TRIES = 20  # draws per type before a narrow range is allowed fewer distinct types
FILL = Bound(0.0, 1.0, low_open=True)


@dataclass(frozen=True)
class CatalogDraw:
    """Ranges (inclusive) of a drawn catalog; sizes in scenario units, on the grid of `resolution`."""

    types: tuple[int, int]
    side: tuple[float, float]
    height: tuple[float, float]
    density: tuple[float, float]
    rigidity: tuple[float, float]
    fill: tuple[float, float]
    max_boxes: int
    resolution: float      # the scenario's grid: drawn sizes are multiples of it
    pallet_volume: float   # the volume `fill` is a share of

    def draw(self, rng: np.random.Generator) -> tuple[tuple[Box, int], ...]:
        """One catalog: (box type, count) pairs, every type with at least one box (those first boxes may pass the
        drawn fill), no type twice."""
        kinds = int(rng.integers(self.types[0], self.types[1] + 1))
        counts: dict[Box, int] = {}
        for _ in range(MAX_TRIES * kinds):  # a type drawn twice is drawn again (ranges too narrow end the tries)
            if len(counts) == kinds:
                break
            length, width = (self._on_grid(self.side, rng) for _ in range(2))
            density = math.exp(rng.uniform(math.log(self.density[0]), math.log(self.density[1])))
            box = Box((length, width, self._on_grid(self.height, rng)), round(density, 1),
                      round(float(rng.uniform(*self.rigidity)), 2))
            counts.setdefault(box, 0)
        types = list(counts)
        target = float(rng.uniform(*self.fill)) * self.pallet_volume
        volume = 0.0
        for box in types:  # each type at least once
            counts[box] += 1
            volume += box.volume
        while sum(counts.values()) < self.max_boxes:
            box = types[int(rng.integers(len(types)))]
            if volume + box.volume > target:
                break
            counts[box] += 1
            volume += box.volume
        return tuple(counts.items())

    def _on_grid(self, bounds: tuple[float, float], rng: np.random.Generator) -> float:
        low, high = (round(b / self.resolution) for b in bounds)
        return float(rng.integers(low, high + 1)) * self.resolution

    def to_dict(self) -> dict[str, Any]:
        return {"types": list(self.types), "side": list(self.side), "height": list(self.height),
                "density": list(self.density), "rigidity": list(self.rigidity), "fill": list(self.fill),
                "max_boxes": self.max_boxes}


def parse_catalog_draw(data: Any, pallet: tuple[float, float, float], resolution: float) -> CatalogDraw:
    """The `catalog_draw` block, checked against the pallet (length, width, max height) it draws for:
    every key known, every range [low, high] with low <= high inside its field's bounds, sizes on the grid
    and small enough that every drawn box fits the pallet."""
    block = mapping(data, "catalog_draw", ScenarioError, DRAW_KEYS)
    for key in DRAW_KEYS[:-1]:
        if key not in block:
            raise ScenarioError(f"field 'catalog_draw.{key}' is missing")
    length, width, height = pallet
    types = _range(block, "types", None)
    if not all(isinstance(v, int) and not isinstance(v, bool) for v in types) or not 1 <= types[0] <= types[1] <= MAX_TYPES:
        raise ScenarioError(f"field 'catalog_draw.types' must be whole numbers 1 <= low <= high <= {MAX_TYPES}, "
                            f"got {list(types)}")
    side = _range(block, "side", Bound(0.0, min(length, width), low_open=True))
    box_height = _range(block, "height", Bound(0.0, height, low_open=True))
    for key, bounds in (("side", side), ("height", box_height)):
        for value in bounds:
            cells = value / resolution
            if abs(cells - round(cells)) > 1e-6:
                raise ScenarioError(f"field 'catalog_draw.{key}' = {value} is not a multiple of the resolution "
                                    f"{resolution}")
    max_boxes = integer(block.get("max_boxes", 60), "catalog_draw.max_boxes", ScenarioError, 1, 10_000)
    if max_boxes < types[1]:
        raise ScenarioError(f"field 'catalog_draw.max_boxes' = {max_boxes} is below the most types drawn "
                            f"({types[1]}): every type gets at least one box")
    return CatalogDraw(types=(int(types[0]), int(types[1])), side=side, height=box_height,
                       density=_range(block, "density", DENSITY), rigidity=_range(block, "rigidity", RIGIDITY),
                       fill=_range(block, "fill", FILL), max_boxes=max_boxes, resolution=resolution,
                       pallet_volume=length * width * height)


def _range(block: dict, key: str, bound: Bound | None) -> tuple[float, float]:
    value = block[key]
    if not isinstance(value, list) or len(value) != 2:
        raise ScenarioError(f"field 'catalog_draw.{key}' must be a list [low, high], got {value!r:.60}")
    if bound is None:
        return value[0], value[1]
    low, high = (bound.check(v, f"catalog_draw.{key}", ScenarioError) for v in value)
    if low > high:
        raise ScenarioError(f"field 'catalog_draw.{key}' must have low <= high, got {list(value)}")
    return low, high
