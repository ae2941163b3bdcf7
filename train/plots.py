"""The paper's training figures from run folders' `updates.csv`, as one 2 x 2 figure: validation IoU
of the mask (Fig. 3), space utilisation (Fig. 5), infeasible and unstable endings (Fig. 4) and
successful episodes, over env steps.

Rates and utilisation are the rolling values over the last 100 episodes at each policy update, as
logged during training; runs without a learned mask have no IoU line. Each run keeps one colour in
every panel; in the end-reason panel the line style tells the reason.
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
    keys = ["timesteps"] + [key for _, _, series in PANELS for key, _, _ in series]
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


def plot_runs(run_dirs: Sequence[str | Path], out: str | Path, labels: Sequence[str] | None = None) -> Path:
    """Draw the four panels for `run_dirs` into the PNG `out`; PalletError if a folder has no log."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    runs = _load(run_dirs, labels)
    fig, axes = plt.subplots(2, 2, figsize=FIGSIZE, dpi=100, sharex=True)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, (title, ylabel, series) in zip(axes.flat, PANELS):
        for i, (_, rows) in enumerate(runs):  # one colour per run in every panel
            for key, style, _ in series:
                xs, ys = _series(rows, key)
                if xs:
                    ax.plot(xs, ys, linestyle=style, linewidth=1.5, color=colours[i % len(colours)])
        ax.set_title(title, fontsize=10)
        ax.set_ylabel(ylabel)
        ax.set_ylim(0, 1)
        ax.grid(alpha=0.3)
        if len(series) > 1:
            ax.legend(handles=[Line2D([], [], color="0.3", linestyle=style, label=name) for _, style, name in series],
                      fontsize=8, loc="upper right")
    for ax in axes[1]:
        ax.set_xlabel("env steps (placements tried)")
    handles = [Line2D([], [], color=colours[i % len(colours)], linewidth=2, label=label)
               for i, (label, _) in enumerate(runs)]
    fig.legend(handles=handles, loc="lower center", ncol=min(4, len(runs)), fontsize=9, frameon=False)
    fig.tight_layout(rect=(0, 0.04 + 0.03 * ((len(runs) - 1) // 4), 1, 1))
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)
    return out
