"""A feasibility map drawn over the pallet's heightmap (matplotlib, headless)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from pallet_suite.pallet import PalletState


def render_mask(state: PalletState, feasible: np.ndarray, path: str | Path, title: str = "") -> Path:
    """Write a PNG: heightmap in grey, feasible cells (box minimum corners) in green."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(5.5, 5))
    # Grid x runs down the rows of the arrays; draw x to the right and y up.
    image = ax.imshow(state.heightmap.T, origin="lower", cmap="Greys", vmin=0, vmax=state.shape[2],
                      extent=(0, state.shape[0], 0, state.shape[1]))
    overlay = np.ma.masked_where(~feasible.T, np.ones_like(feasible.T, dtype=float))
    ax.imshow(overlay, origin="lower", cmap="summer", alpha=0.6, vmin=0, vmax=2,
              extent=(0, state.shape[0], 0, state.shape[1]))
    fig.colorbar(image, ax=ax, label="height (cells)")
    ax.set_xlabel("x (cell)")
    ax.set_ylabel("y (cell)")
    ax.set_title(title or f"{int(feasible.sum())} feasible cells (green)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
