"""Pictures of one episode: the pallet after every step as a GIF, or a contact sheet PNG.

Boxes are drawn as matplotlib 3D bars at their grid cells, coloured by rigidity (soft = light,
hard = dark) so crushes and good stacking orders are visible at a glance.
"""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from pallet_suite.errors import PalletError
from pallet_suite.pallet import PalletState

SOFT, HARD = np.array([0.96, 0.80, 0.55]), np.array([0.45, 0.25, 0.10])


def _figure():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def draw_pallet(ax, state: PalletState, title: str = "") -> None:
    """Draw every placed box of `state` on a 3D axis."""
    length, width, height = state.shape
    rigidities = [b.rigidity for b in state.scenario.box_types]
    low, high = min(rigidities), max(rigidities)
    for placed in state.placed:
        t = 0.0 if high == low else (placed.box.rigidity - low) / (high - low)
        colour = (1 - t) * SOFT + t * HARD
        ax.bar3d(*placed.cell, *placed.extent, color=colour, edgecolor="k", linewidth=0.3, shade=True)
    ax.set_xlim(0, length)
    ax.set_ylim(0, width)
    ax.set_zlim(0, height)
    ax.set_box_aspect((length, width, height))
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_zticks([])
    ax.set_title(title, fontsize=8)


def _frame_title(index: int, state: PalletState) -> str:
    return f"step {index}: {len(state.placed)} boxes, util {state.utilization:.2f}"


def render_frames(frames: Sequence[PalletState], size_px: int = 320) -> list[np.ndarray]:
    """One RGB image (uint8[H, W, 3]) per pallet state."""
    plt = _figure()
    images = []
    fig = plt.figure(figsize=(size_px / 80, size_px / 80), dpi=80)
    for index, state in enumerate(frames):
        fig.clear()
        draw_pallet(fig.add_subplot(projection="3d"), state, _frame_title(index, state))
        fig.canvas.draw()
        images.append(np.asarray(fig.canvas.buffer_rgba())[:, :, :3].copy())
    plt.close(fig)
    return images


def write_episode(frames: Sequence[PalletState], path: str | Path) -> Path:
    """Write `frames` as an animated GIF (`.gif`) or a contact sheet of up to 12 frames (`.png`)."""
    path = Path(path)
    if not frames:
        raise PalletError("no frames to render")
    if path.suffix.lower() == ".gif":
        import imageio.v2 as imageio

        imageio.mimsave(path, render_frames(frames), duration=0.4, loop=0)
        return path
    if path.suffix.lower() != ".png":
        raise PalletError(f"--render needs a .gif or .png file, got {path.name}")
    plt = _figure()
    picks = np.unique(np.linspace(0, len(frames) - 1, min(12, len(frames))).round().astype(int))
    cols = min(4, len(picks))
    rows = int(np.ceil(len(picks) / cols))
    fig = plt.figure(figsize=(3 * cols, 3 * rows), dpi=80)
    for k, index in enumerate(picks):
        draw_pallet(fig.add_subplot(rows, cols, k + 1, projection="3d"), frames[index],
                    _frame_title(index, frames[index]))
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
