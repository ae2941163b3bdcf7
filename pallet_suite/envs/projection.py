"""Moving a chosen cell to the nearest feasible one, as the paper does with its mask."""
from __future__ import annotations

import numpy as np


def nearest_feasible(mask: np.ndarray, cell: tuple[int, int], rng: np.random.Generator) -> tuple[int, int] | None:
    """The feasible cell of `mask` (bool[L, W]) closest to `cell` in Euclidean distance.

    Ties are broken uniformly with `rng` (drawn only when there is a tie, so a seeded env stays
    reproducible). None when no cell is feasible.
    """
    cells = np.argwhere(mask)
    if len(cells) == 0:
        return None
    distance = (cells[:, 0] - cell[0]) ** 2 + (cells[:, 1] - cell[1]) ** 2
    nearest = cells[distance == distance.min()]
    pick = nearest[0] if len(nearest) == 1 else nearest[rng.integers(len(nearest))]
    return int(pick[0]), int(pick[1])
