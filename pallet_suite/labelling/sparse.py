"""Sparse label requests: simulate only the cells a query's policy would choose, plus a few random ones.

A full map simulates every cell where the box fits and no shortcut decides (tens per map, late in
an episode hundreds of seconds of physics). Online learning needs labels where the policy acts:
the window around the cell it chose (a `window` x `window` square, clipped to the pallet) and
`random_cells` cells drawn from the rest of those needing physics, so the mask still sees the
whole pallet. Shortcut cells (not fitting, on the floor, under-supported) cost nothing and are
always labelled. The choice depends only on the query (its noise seed seeds the draw), so a
request is the same in every process and after a resume.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pallet_suite.errors import PalletError
from pallet_suite.labelling.labeller import shortcuts
from pallet_suite.labelling.states import Query

SPARSE_STREAM = 5  # second key of the draw's generator, apart from the noise streams (seed, x, y)


@dataclass(frozen=True)
class SparseConfig:
    """How many cells a sparse request asks physics for: the chosen cell's window and random extras."""

    window: int = 5
    random_cells: int = 6

    def __post_init__(self) -> None:
        if self.window < 1 or self.window % 2 == 0:
            raise PalletError(f"the sparse window must be a positive odd number of cells, got {self.window}")
        if self.random_cells < 0:
            raise PalletError(f"random_cells must not be negative, got {self.random_cells}")


def sparse_request(query: Query, config: SparseConfig = SparseConfig()) -> np.ndarray:
    """bool[L, W]: the cells whose label a sparse record carries (shortcut cells included)."""
    cuts = shortcuts(query.state, query.box, query.orientation)
    physics = cuts.to_simulate
    chosen = np.zeros_like(physics)
    if query.cell is not None:
        x, y = query.cell
        half = config.window // 2
        chosen[max(x - half, 0):x + half + 1, max(y - half, 0):y + half + 1] = True
    rest = np.argwhere(physics & ~chosen)
    if len(rest) and config.random_cells:
        rng = np.random.default_rng([query.seed, SPARSE_STREAM])
        picked = rest[rng.choice(len(rest), size=min(config.random_cells, len(rest)), replace=False)]
        chosen[picked[:, 0], picked[:, 1]] = True
    return ~physics | chosen
