"""The mask-provider interface: an L x W feasibility map for a box in an orientation on a pallet state."""
from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Sequence

import numpy as np

from pallet_suite.boxes import Box
from pallet_suite.pallet import PalletState


class MaskProvider(ABC):
    """Feasible cells for placing `box` in `orientation` on `state` (True = may go there)."""

    name: str = "mask"

    @abstractmethod
    def feasible(self, state: PalletState, box: Box, orientation: int) -> np.ndarray:
        """bool[L, W]."""

    def feasible_batch(self, requests: Sequence[tuple[PalletState, Box, int]]) -> np.ndarray:
        """bool[B, L, W] for many requests at once; batched providers override this."""
        return np.stack([self.feasible(s, b, o) for s, b, o in requests])
