"""The `physics` mask: the labeller itself (`Labeller.for_scenario`), every cell judged by physics, the stability
oracle or the statics shortcuts the labeller takes where they decide (the ground truth the learned mask learns;
`pallet label-audit` measures the shortcuts against simulation)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from pallet_suite.boxes import Box
from pallet_suite.labelling.labeller import LabelConfig, Labeller
from pallet_suite.masks.base import MaskProvider
from pallet_suite.pallet import PalletState
from pallet_suite.scenario import Scenario


class PhysicsMask(MaskProvider):
    """Feasible cells by simulation with the scenario's placement noise, reproducible from `seed`."""

    name = "physics"

    def __init__(self, labeller: Labeller, seed: int = 0) -> None:
        self.labeller, self.seed = labeller, seed

    def feasible(self, state: PalletState, box: Box, orientation: int) -> np.ndarray:
        return self.labeller.label(state, box, orientation, self.seed).feasible


def make_physics_mask(scenario: Scenario, checkpoint: str | Path | None = None, seed: int = 0,
                      config: LabelConfig = LabelConfig()) -> MaskProvider:
    """The registry's factory; `checkpoint` is accepted for a uniform signature and not used."""
    return PhysicsMask(Labeller.for_scenario(scenario, config), seed)
