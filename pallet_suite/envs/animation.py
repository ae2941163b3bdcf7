"""Pictures of one episode: the pallet after every step as a GIF, or a contact sheet PNG.

Boxes are drawn as matplotlib 3D bars at their grid cells in the shared visual language of
`pallet_suite.render` (hue: rigidity, lightness: density, legend of the box types); the last
frame of an episode that ended on a placement outlines that box.
"""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from pallet_suite.errors import PalletError
from pallet_suite.pallet import PalletState
from pallet_suite.render import add_legend, draw_pallet, legend_rows

GIF_SIZE_PX = 480     # frame width; watchable on a laptop screen, small enough to attach to an issue
GIF_FPS = 2.0         # one placement per frame: two a second can be followed by eye


def _figure():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _frame_title(index: int, state: PalletState) -> str:
    return f"step {index}: {len(state.placed)} boxes, utilisation {state.utilization:.2f}"


def render_frames(frames: Sequence[PalletState], size_px: int = GIF_SIZE_PX,
                  highlight_last: int | None = None) -> list[np.ndarray]:
    """One RGB image (uint8[H, W, 3]) per pallet state, `size_px` wide, with the box-type legend.

    highlight_last: index of a box to outline in the last frame (the one that ended the episode).
    """
    if size_px < 160:
        raise PalletError(f"frame size must be at least 160 px, got {size_px}")
    plt = _figure()
    scenario = frames[0].scenario
    legend_px = 16 * legend_rows(scenario, ended=highlight_last is not None, ncol=1) + 8
    dpi = 80
    fig = plt.figure(figsize=(size_px / dpi, (size_px + legend_px) / dpi), dpi=dpi)
    fontsize = max(6.0, size_px / 60)
    images = []
    for index, state in enumerate(frames):
        fig.clear()
        bottom = legend_px / (size_px + legend_px)
        ax = fig.add_axes((0.0, bottom, 1.0, 1.0 - bottom), projection="3d")
        highlight = highlight_last if index == len(frames) - 1 else None
        draw_pallet(ax, state, highlight, _frame_title(index, state), ticks=False, fontsize=fontsize)
        add_legend(fig, scenario, ended=highlight is not None, ncol=1, fontsize=fontsize * 0.8)
        fig.canvas.draw()
        images.append(np.asarray(fig.canvas.buffer_rgba())[:, :, :3].copy())
    plt.close(fig)
    return images


def write_episode(frames: Sequence[PalletState], path: str | Path, size_px: int = GIF_SIZE_PX,
                  fps: float = GIF_FPS, highlight_last: int | None = None) -> Path:
    """Write `frames` as an animated GIF (`.gif`, `size_px` wide at `fps`) or a contact sheet of up
    to 12 frames (`.png`)."""
    path = Path(path)
    if not frames:
        raise PalletError("no frames to render")
    if fps <= 0:
        raise PalletError(f"fps must be positive, got {fps}")
    if path.suffix.lower() == ".gif":
        import imageio.v3 as iio

        # Pillow's GIF writer takes milliseconds per frame.
        iio.imwrite(path, np.stack(render_frames(frames, size_px, highlight_last)), duration=1000.0 / fps, loop=0)
        return path
    if path.suffix.lower() != ".png":
        raise PalletError(f"--render needs a .gif or .png file, got {path.name}")
    plt = _figure()
    picks = np.unique(np.linspace(0, len(frames) - 1, min(12, len(frames))).round().astype(int))
    cols = min(4, len(picks))
    rows = int(np.ceil(len(picks) / cols))
    legend_in = 0.3 * legend_rows(frames[0].scenario, ended=highlight_last is not None) + 0.2
    fig = plt.figure(figsize=(3 * cols, 3 * rows + legend_in), dpi=80)
    for k, index in enumerate(picks):
        highlight = highlight_last if index == len(frames) - 1 else None
        draw_pallet(fig.add_subplot(rows, cols, k + 1, projection="3d"), frames[index], highlight,
                    _frame_title(index, frames[index]), ticks=False, fontsize=8)
    fig.tight_layout(rect=(0, legend_in / (3 * rows + legend_in), 1, 1))
    add_legend(fig, frames[0].scenario, ended=highlight_last is not None)
    fig.savefig(path)
    plt.close(fig)
    return path
