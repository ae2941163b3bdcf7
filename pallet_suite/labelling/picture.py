"""A feasibility map drawn over the pallet seen from above (matplotlib, headless).

Each cell shows the box whose top is visible there, in the shared colours of `pallet_suite.render`
(hue: rigidity, lightness: density), with that top's height written on it; feasible cells (where
the new box's minimum corner may go) are green squares.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from pallet_suite.pallet import PalletState
from pallet_suite.render import PALLET_SLAB_RGBA, add_legend, colours, legend_rows

FEASIBLE_RGBA = (0.1, 0.75, 0.2, 0.75)


def top_owner(state: PalletState) -> np.ndarray:
    """int[L, W]: index of the placed box whose top is the cell's height (-1: bare pallet)."""
    owner = np.full(state.shape[:2], -1)
    for i, placed in enumerate(state.placed):
        x, y, _ = placed.cell
        dx, dy, _ = placed.extent
        region = owner[x:x + dx, y:y + dy]
        visible = state.heightmap[x:x + dx, y:y + dy] == placed.top
        region[visible] = i
    return owner


def _borders(owner: np.ndarray) -> np.ndarray:
    """Cell-edge segments ((x0, y0), (x1, y1)) between cells of different top boxes, in cells."""
    padded = np.pad(owner, 1, constant_values=-2)
    segments = []
    for x, y in zip(*np.nonzero(padded[1:, 1:-1] != padded[:-1, 1:-1])):  # edge at x between x-1 and x
        segments.append(((x, y), (x, y + 1)))
    for x, y in zip(*np.nonzero(padded[1:-1, 1:] != padded[1:-1, :-1])):
        segments.append(((x, y), (x + 1, y)))
    return np.array(segments, dtype=float).reshape(-1, 2, 2)


def render_mask(state: PalletState, feasible: np.ndarray, path: str | Path, title: str = "") -> Path:
    """Write a PNG: the pile from above (box colours, top heights) with feasible cells in green."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection
    from matplotlib.patches import Rectangle

    scenario = state.scenario
    res, unit = scenario.resolution, scenario.unit
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    owner = top_owner(state)
    fills = colours(state)
    image = np.array([PALLET_SLAB_RGBA if k < 0 else fills[k] for k in owner.ravel()]).reshape(*owner.shape, 4)
    rows = legend_rows(scenario, ncol=1) + 1
    fig = plt.figure(figsize=(6, 5.6 + 0.22 * rows))
    bottom = (0.22 * rows + 0.5) / (5.6 + 0.22 * rows)
    ax = fig.add_axes((0.12, bottom, 0.8, 0.88 - bottom))
    length, width = state.shape[0] * res, state.shape[1] * res
    # Grid x runs down the rows of the arrays; draw x to the right and y up.
    ax.imshow(np.swapaxes(image, 0, 1), origin="lower", extent=(0, length, 0, width), interpolation="nearest")
    ax.add_collection(LineCollection(_borders(owner) * res, colors="0.2", linewidths=0.6))
    for k in np.unique(owner[owner >= 0]):
        cx, cy = np.argwhere(owner == k).mean(0) + 0.5
        ax.text(cx * res, cy * res, f"{state.placed[k].top * res:g}", ha="center", va="center", fontsize=7)
    for x, y in np.argwhere(feasible):
        ax.add_patch(Rectangle((x * res + 0.15 * res, y * res + 0.15 * res), 0.7 * res, 0.7 * res,
                               facecolor=FEASIBLE_RGBA, edgecolor="none"))
    ax.set_xlim(0, length)
    ax.set_ylim(0, width)
    ax.set_xlabel(f"x ({unit})")
    ax.set_ylabel(f"y ({unit})")
    ax.set_title(title or f"{int(feasible.sum())} feasible cells (green)", fontsize=10)
    add_legend(fig, scenario, ncol=1, extra=[(FEASIBLE_RGBA, "feasible cell for the new box's minimum corner"),
                                             (PALLET_SLAB_RGBA, f"bare pallet; numbers: top height ({unit})")])
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
