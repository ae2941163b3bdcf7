"""Mask providers by name: none, heuristic, physics (the labeller), learned (the U-Net)."""
from __future__ import annotations

import importlib
from pathlib import Path

from pallet_suite.errors import PalletError
from pallet_suite.masks.base import MaskProvider
from pallet_suite.scenario import Scenario

# name -> "module:factory"; factory(scenario, checkpoint=None, seed=0) -> MaskProvider
PROVIDERS: dict[str, str] = {
    "none": "pallet_suite.masks.geometric:NoMask",
    "heuristic": "pallet_suite.masks.geometric:HeuristicMask",
    "physics": "pallet_suite.masks.physics:make_physics_mask",
    "learned": "pallet_suite.masks.learned:make_learned_mask",
}


def make_mask(name: str, scenario: Scenario, checkpoint: str | Path | None = None, seed: int = 0) -> MaskProvider:
    """Build the named provider; PalletError for an unknown name."""
    if name not in PROVIDERS:
        raise PalletError(f"unknown mask '{name}' (known: {', '.join(PROVIDERS)})")
    module, attribute = PROVIDERS[name].split(":")
    factory = getattr(importlib.import_module(module), attribute)
    if name in ("none", "heuristic"):
        return factory()
    return factory(scenario, checkpoint=checkpoint, seed=seed)
