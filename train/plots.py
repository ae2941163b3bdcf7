"""The paper's training figures from run folders' `updates.csv`, as one 2 x 2 figure: validation IoU
of the mask (Fig. 3), space utilisation (Fig. 5), infeasible and unstable endings (Fig. 4) and
successful episodes, over env steps.

Rates and utilisation are the rolling values over the last 100 episodes at each policy update, as
logged during training; runs without a learned mask have no IoU line. Each run keeps one colour in
every panel; in the end-reason panel the line style tells the reason and each line's last share is
written beside it. A short run reads from its first update: a series of few points has a marker on
each (one update is a dot, not an invisible line), the y axes leave 0 and 1 clear of the frame, and
a caption under the panels says how long each run is and, for a short one, what its points are.
"""
from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Sequence

from pallet_suite.errors import PalletError
from pallet_suite.train.checkpoint import CONFIG_FILE, read_csv

# (title, y label, [(csv column, line style, legend suffix)])
PANELS = (
    ("Fig. 3: learned mask quality", "validation IoU (0-1)", [("mask_iou", "-", "")]),
    ("Fig. 5: space utilisation", "packed volume / pallet volume", [("utilization", "-", "")]),
    ("Fig. 4: episode end reasons", "fraction of last 100 episodes",
     [("infeasible_rate", "--", "infeasible"), ("unstable_rate", "-", "unstable")]),
    ("successful episodes", "fraction of last 100 episodes", [("success_rate", "-", "")]),
)
FIGSIZE = (10.0, 7.5)  # inches at 100 dpi: 1000 x 750 px
MARKERS_BELOW = 30     # points: a series with fewer has a marker on each
MARKERS = ("o", "s")   # by series within a panel (infeasible, unstable): a lone point still tells its reason
Y_LIMITS = (-0.04, 1.04)  # every panel is a fraction; 0 and 1 stay off the frame
WINDOW = 100           # episodes the logged rates and utilisation are rolled over
SHORT_UPDATES = 10     # a run with fewer updates (or fewer than WINDOW episodes) is called short


def _series(rows: list[dict[str, float]], key: str) -> tuple[list[float], list[float]]:
    """(timesteps, values) of column `key`, skipping rows where it is empty or not finite."""
    xs, ys = [], []
    for row in rows:
        value = row.get(key)
        if value is not None and math.isfinite(value):
            xs.append(row["timesteps"])
            ys.append(value)
    return xs, ys


def _numbers(path: Path, rows: list[dict]) -> list[dict[str, float]]:
    """The plotted columns of `rows` as floats (empty cells left out); PalletError naming a cell that is not a number."""
    keys = ["timesteps", "episodes"] + [key for _, _, series in PANELS for key, _, _ in series]
    parsed = []
    for line, row in enumerate(rows, start=2):
        if row.get("timesteps") in ("", None):
            raise PalletError(f"{path}: line {line} has no timesteps")
        numbers = {}
        for key in keys:
            if row.get(key) not in ("", None):
                try:
                    numbers[key] = float(row[key])
                except ValueError:
                    raise PalletError(f"{path}: line {line}, column {key}: {row[key]!r} is not a number") from None
        parsed.append(numbers)
    return parsed


def _load(run_dirs: Sequence[str | Path], labels: Sequence[str] | None) -> list[tuple[str, list[dict[str, float]]]]:
    runs = []
    for i, folder in enumerate(run_dirs):
        folder = Path(folder)
        log = folder / "updates.csv"
        try:
            rows = read_csv(log)
        except UnicodeDecodeError as exc:
            raise PalletError(f"{log}: not UTF-8 text (byte {exc.start})") from None
        except csv.Error as exc:
            raise PalletError(f"{log}: not a CSV file ({exc})") from None
        if not (folder / CONFIG_FILE).is_file() or not rows:
            raise PalletError(f"{folder}: not a training run with logged updates (updates.csv)")
        runs.append((labels[i] if labels else folder.name, _numbers(log, rows)))
    return runs


def caption(runs: Sequence[tuple[str, list[dict[str, float]]]]) -> str:
    """The line(s) under the panels: each run's updates and env steps (and, while its rates cover fewer than
    WINDOW episodes, how many), and for a short run what its points are: rates over the few episodes so
    far of a barely trained planner, not a learning curve."""
    parts, short = [], False
    for label, rows in runs:
        last = rows[-1]
        window = last.get("episodes")  # the episodes the logged rates are over (at most WINDOW)
        text = f"{label}: {len(rows)} update{'s' if len(rows) != 1 else ''}, {last['timesteps']:,.0f} env steps"
        few = window is not None and window < WINDOW
        parts.append(text + (f", rates over its {window:,.0f} episodes" if few else ""))
        short = short or len(rows) < SHORT_UPDATES or few
    line = "; ".join(parts)
    if short:
        line += (f"\nA short run: each point is a rate over the episodes so far (at most the last {WINDOW}) of a "
                 "barely trained planner: where learning starts, not a learning curve.")
    return line


def _label_last(ax, xs: list[float], ys: list[float], name: str, colour: str, row: int) -> None:
    """Write `name` and the last share (e.g. "infeasible 100%") left of a line's last point, inside the panel."""
    low = ys[-1] < 0.5  # stack the labels away from the nearer edge
    ax.annotate(f"{name} {ys[-1]:.0%}", (xs[-1], ys[-1]), xytext=(-7, (1 if low else -1) * (4 + 11 * row)),
                textcoords="offset points", fontsize=8, color=colour, ha="right", va="bottom" if low else "top")


def plot_runs(run_dirs: Sequence[str | Path], out: str | Path, labels: Sequence[str] | None = None) -> Path:
    """Draw the four panels for `run_dirs` into the PNG `out`; PalletError if a folder has no log."""
    import matplotlib.pyplot as plt

    fig = draw_runs(run_dirs, labels)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)
    return out


def draw_runs(run_dirs: Sequence[str | Path], labels: Sequence[str] | None = None):
    """The figure of `plot_runs` (matplotlib, Agg): four panels, the runs' legend and the caption."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    runs = _load(run_dirs, labels)
    fig, axes = plt.subplots(2, 2, figsize=FIGSIZE, dpi=100, sharex=True)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    steps = [row["timesteps"] for _, rows in runs for row in rows]
    first, last_step = min(steps), max(steps)
    # From 0, unless every run starts late (a resumed run): then from its first update.
    left = first - 0.02 * (last_step - first) if 0.25 * last_step < first < last_step else 0.0
    for ax, (title, ylabel, series) in zip(axes.flat, PANELS):
        for i, (_, rows) in enumerate(runs):  # one colour per run in every panel
            colour = colours[i % len(colours)]
            for row, (key, style, name) in enumerate(series):
                xs, ys = _series(rows, key)
                if not xs:
                    continue
                ax.plot(xs, ys, linestyle=style, linewidth=1.5, color=colour, clip_on=False,
                        marker=MARKERS[row] if len(xs) < MARKERS_BELOW else None, markersize=4.5)
                if name and len(xs) < MARKERS_BELOW:  # a long series' shares show in its line
                    _label_last(ax, xs, ys, name, colour, row + i * len(series))
        ax.set_title(title, fontsize=10)
        ax.set_ylabel(ylabel)
        ax.set_ylim(*Y_LIMITS)
        ax.set_xlim(left, last_step + 0.04 * (last_step - left))
        ax.grid(alpha=0.3)
        if len(series) > 1:
            ax.legend(handles=[Line2D([], [], color="0.3", linestyle=style, marker=marker, markersize=4.5, label=name)
                               for (_, style, name), marker in zip(series, MARKERS)], fontsize=8, loc="best")
    for ax in axes[1]:
        ax.set_xlabel("env steps (placements tried)")
    handles = [Line2D([], [], color=colours[i % len(colours)], linewidth=2, marker="o", markersize=4, label=label)
               for i, (label, _) in enumerate(runs)]
    text = caption(runs)
    caption_in = 0.18 * (text.count("\n") + 1) + 0.1
    legend_in = 0.3 * (1 + (len(runs) - 1) // 4)
    fig.legend(handles=handles, loc="lower center", ncol=min(4, len(runs)), fontsize=9, frameon=False,
               bbox_to_anchor=(0.5, caption_in / FIGSIZE[1]))
    fig.text(0.5, 0.01, text, ha="center", va="bottom", fontsize=8, color="0.25", wrap=True)
    fig.tight_layout(rect=(0, (caption_in + legend_in) / FIGSIZE[1], 1, 1))
    return fig
