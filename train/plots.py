"""The paper's training figures from run folders' `updates.csv`: validation IoU over timesteps (Fig. 3),
end-reason frequencies (Fig. 4) and space utilisation (Fig. 5), one line per run.

Rates and utilisation are the rolling values over the last 100 episodes at each policy update, as
logged during training; runs without a learned mask have no IoU line.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

from pallet_suite.errors import PalletError
from train.checkpoint import CONFIG_FILE, read_csv

PANELS = (("mask_iou", "Fig. 3: mask validation IoU"), ("utilization", "Fig. 5: space utilisation"),
          ("infeasible_rate", "Fig. 4: infeasible endings"), ("unstable_rate", "Fig. 4: unstable endings"),
          ("success_rate", "Fig. 4: successful episodes"))


def _series(rows: list[dict], key: str) -> tuple[list[float], list[float]]:
    xs, ys = [], []
    for row in rows:
        value = row.get(key, "")
        if value not in ("", None) and math.isfinite(float(value)):
            xs.append(float(row["timesteps"]))
            ys.append(float(value))
    return xs, ys


def plot_runs(run_dirs: Sequence[str | Path], out: str | Path, labels: Sequence[str] | None = None) -> Path:
    """Draw the five panels for `run_dirs` into the PNG `out`; PalletError if a folder has no log."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = []
    for i, folder in enumerate(run_dirs):
        folder = Path(folder)
        rows = read_csv(folder / "updates.csv")
        if not (folder / CONFIG_FILE).is_file() or not rows:
            raise PalletError(f"{folder}: not a training run with logged updates (updates.csv)")
        runs.append((labels[i] if labels else folder.name, rows))
    fig, axes = plt.subplots(1, len(PANELS), figsize=(4 * len(PANELS), 3.4), dpi=100)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, (key, title) in zip(axes, PANELS):
        for i, (label, rows) in enumerate(runs):  # one colour per run in every panel
            xs, ys = _series(rows, key)
            if xs:
                ax.plot(xs, ys, label=label, linewidth=1.4, color=colours[i % len(colours)])
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("env steps")
        ax.set_ylim(0, 1)
        ax.grid(alpha=0.3)
    axes[1].legend(fontsize=7)
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)
    return out
