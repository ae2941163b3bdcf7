"""Pictures of one episode: the pallet after every step as a GIF, or a contact sheet PNG.

Boxes are drawn as matplotlib 3D bars at their grid cells in the shared visual language of
`pallet_suite.render` (hue: rigidity, lightness: density, legend of the box types). Every frame
carries a header that says what happened: the step, the box placed and where, the count and
utilisation, and on the last frame how the episode ended. A placement that ended it (unstable or
infeasible) is drawn where it went in `ENDED_RGBA`, outlined, and named with its verdict against
the scenario's threshold (e.g. "drift 0.81 inch > 0.5 inch"), as `render_pallet` names it.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Sequence

import numpy as np

from pallet_suite.errors import PalletError
from pallet_suite.pallet import PalletState
from pallet_suite.render import ENDED_RGBA, Ending, add_legend, box_text, draw_pallet, legend_rows, with_box

if TYPE_CHECKING:
    from pallet_suite.planners.rollout import EpisodeStats

GIF_SIZE_PX = 480     # frame width; watchable on a laptop screen, small enough to attach to an issue
GIF_FPS = 2.0         # one placement per frame: two a second can be followed by eye
HEADER_LINES = 3      # lines of text above every frame (step and box, count, ending)


@dataclass(frozen=True)
class Frame:
    """One picture of an episode: the pallet, what the header says about the step, the box to outline."""

    state: PalletState
    lines: tuple[str, ...]
    highlight: int | None = None


def episode_frames(episode: "EpisodeStats") -> list[Frame]:
    """The frames of a recorded episode (`run_episode(..., record=True)`), each with its header.

    Frame 0 is the empty pallet; frame k the pallet after step k. The last frame of an episode that
    ended on a placement adds that box at its cell, outlined, with its verdict against the threshold.
    """
    states = episode.frames
    if not states:
        raise PalletError("no frames to render (record the episode: run_episode(..., record=True))")
    steps, unit = len(states) - 1, states[0].scenario.unit
    frames = [Frame(states[0], (f"step 0 of {steps}: empty pallet", _tally(states[0])))]
    for k in range(1, len(states)):
        before, after = states[k - 1], states[k]
        new = after.placed[len(before.placed):]
        what = "; ".join(f"placed {box_text(p.box, unit)} at x {p.cell[0] * after.scenario.resolution:g}, "
                         f"y {p.cell[1] * after.scenario.resolution:g}" for p in new) or "nothing placed"
        frames.append(Frame(after, (f"step {k} of {steps}: {what}", _tally(after))))
    last = frames[-1]
    e = episode.ending
    first = f"step {steps} of {steps}: end {episode.end_reason}"
    if e is not None and episode.end_reason == "infeasible":  # the box went nowhere: named, not drawn
        text = f"no allowed cell for the {box_text(e.box, unit)} box"
        return frames[:-1] + [Frame(last.state, (first, text, _tally(last.state)))]
    if e is not None:
        placed = last.state.candidate(e.box, e.orientation, *e.cell)
        text = Ending.of(placed, e.verdict).text(last.state.scenario).replace("\n", ": ")
        state = with_box(last.state, placed)
        return frames[:-1] + [Frame(state, (first, text, _tally(last.state)), len(state.placed) - 1)]
    return frames[:-1] + [Frame(last.state, last.lines + (_end_line(episode),))]


def _tally(state: PalletState) -> str:
    return f"{len(state.placed)} of {len(state.scenario.boxes)} boxes on the pallet, utilisation {state.utilization:.2f}"


def _end_line(episode: "EpisodeStats") -> str:
    if episode.end_reason == "success":
        return "end success: every box placed"
    if episode.truncated or episode.end_reason is None:
        return f"end truncated after {episode.length} steps"
    return f"end {episode.end_reason}"


def _figure():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def render_frames(frames: Sequence[Frame], size_px: int = GIF_SIZE_PX) -> list[np.ndarray]:
    """One RGB image (uint8[H, W, 3]) per frame, `size_px` wide: header, pallet, box-type legend."""
    if size_px < 160:
        raise PalletError(f"frame size must be at least 160 px, got {size_px}")
    if not frames:
        raise PalletError("no frames to render")
    plt = _figure()
    scenario = frames[0].state.scenario
    ended = any(f.highlight is not None for f in frames)
    dpi = 80
    fontsize = max(6.0, size_px / 60)
    line_px = fontsize * dpi / 72 * 1.45
    header_px = HEADER_LINES * line_px + 6
    legend_px = 16 * legend_rows(scenario, ended=ended, ncol=1) + 8
    height_px = size_px + header_px + legend_px
    fig = plt.figure(figsize=(size_px / dpi, height_px / dpi), dpi=dpi)
    images = []
    for frame in frames:
        fig.clear()
        bottom = legend_px / height_px
        ax = fig.add_axes((0.0, bottom, 1.0, size_px / height_px), projection="3d")
        draw_pallet(ax, frame.state, frame.highlight, " ", ticks=False, fontsize=fontsize)
        for row, line in enumerate(frame.lines):
            colour = ENDED_RGBA if frame.highlight is not None and row == 1 else "black"
            fig.text(0.02, 1.0 - (4 + (row + 1) * line_px) / height_px, _fit(line, size_px, fontsize),
                     fontsize=fontsize, color=colour, weight="bold" if row == 0 else "normal")
        add_legend(fig, scenario, ended=ended, ncol=1, fontsize=fontsize * 0.8)
        fig.canvas.draw()
        images.append(np.asarray(fig.canvas.buffer_rgba())[:, :, :3].copy())
    plt.close(fig)
    return images


def _fit(line: str, width_px: float, fontsize: float) -> str:
    """`line` cut to what fits `width_px` at `fontsize` (about 0.55 em per character), with an ellipsis."""
    room = int(width_px * 0.96 / (fontsize * 80 / 72 * 0.55))
    return line if len(line) <= room else line[:room - 1] + "…"


def write_episode(episode: "EpisodeStats", path: str | Path, size_px: int = GIF_SIZE_PX,
                  fps: float = GIF_FPS) -> Path:
    """Write a recorded episode as an animated GIF (`.gif`, `size_px` wide at `fps`) or a contact sheet of
    up to 12 frames (`.png`), every frame headed by its step, its box and, last, the episode's end."""
    path = Path(path)
    if fps <= 0:
        raise PalletError(f"fps must be positive, got {fps}")
    if path.suffix.lower() not in (".gif", ".png"):
        raise PalletError(f"--render needs a .gif or .png file, got {path.name}")
    frames = episode_frames(episode)
    if path.suffix.lower() == ".gif":
        import imageio.v3 as iio

        # Pillow's GIF writer takes milliseconds per frame.
        iio.imwrite(path, np.stack(render_frames(frames, size_px)), duration=1000.0 / fps, loop=0)
        return path
    plt = _figure()
    picks = np.unique(np.linspace(0, len(frames) - 1, min(12, len(frames))).round().astype(int))
    cols = min(4, len(picks))
    rows = int(np.ceil(len(picks) / cols))
    ended = frames[-1].highlight is not None
    legend_in = 0.3 * legend_rows(frames[0].state.scenario, ended=ended) + 0.2
    caption_in = 0.22 * len(frames[-1].lines) + 0.1
    fig = plt.figure(figsize=(3 * cols, 3 * rows + legend_in + caption_in), dpi=80)
    for k, index in enumerate(picks):
        frame = frames[index]
        title = f"step {index}" + (f", end {episode.end_reason or 'truncated'}" if index == len(frames) - 1 else "")
        draw_pallet(fig.add_subplot(rows, cols, k + 1, projection="3d"), frame.state, frame.highlight, title,
                    ticks=False, fontsize=8)
    total_in = 3 * rows + legend_in + caption_in
    fig.tight_layout(rect=(0, legend_in / total_in, 1, 1 - caption_in / total_in))
    fig.text(0.01, 1 - 0.05 / total_in, "\n".join(frames[-1].lines), va="top", fontsize=9,
             color=ENDED_RGBA if ended else "black")
    add_legend(fig, frames[0].state.scenario, ended=ended)
    fig.savefig(path)
    plt.close(fig)
    return path
