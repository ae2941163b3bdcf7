"""Pictures of mask training: learning curves, predicted against physics maps, IoU against dataset size."""
from __future__ import annotations

import csv
from dataclasses import asdict, fields
from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from pallet_suite.labelling.dataset import Record  # noqa: E402
from pallet_suite.masks.learned import LearnedMask  # noqa: E402
from pallet_suite.train.mask_training import EpochMetrics  # noqa: E402


def write_history(history: Sequence[EpochMetrics], path: str | Path) -> Path:
    """One CSV row per epoch."""
    path = Path(path)
    with path.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=[f.name for f in fields(EpochMetrics)])
        writer.writeheader()
        writer.writerows(asdict(m) for m in history)
    return path


def plot_curves(history: Sequence[EpochMetrics], path: str | Path, title: str = "") -> Path:
    """Training and validation loss, and validation IoU / precision / recall, per epoch."""
    epochs = [m.epoch for m in history]
    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
    left.plot(epochs, [m.train_loss for m in history], label="train")
    left.plot(epochs, [m.val_loss for m in history], label="validation")
    left.set(xlabel="epoch", ylabel="loss", title="loss")
    left.legend()
    for key in ("iou", "precision", "recall"):
        right.plot(epochs, [getattr(m, key) for m in history], marker="o", label=key)
    right.set(xlabel="epoch", ylabel="score", title="validation map scores", ylim=(0, 1.02))
    right.legend()
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return Path(path)


def plot_comparison(mask: LearnedMask, records: Sequence[Record], path: str | Path) -> Path:
    """Per record: the physics label, the learned map and their disagreement (red: false feasible)."""
    requests = [(r.query.state, r.query.box, r.query.orientation) for r in records]
    predicted = mask.feasible_batch(requests)
    fig, axes = plt.subplots(len(records), 3, figsize=(8, 2.6 * len(records)), squeeze=False)
    for row, (record, pred) in enumerate(zip(records, predicted)):
        truth = record.label
        wrong = np.zeros((*truth.shape, 3))
        wrong[pred & ~truth] = (1, 0, 0)
        wrong[~pred & truth] = (0, 0, 1)
        box = record.query.box
        name = f"{'x'.join(f'{s:g}' for s in box.size)} d{box.density:g} r{box.rigidity:g} o{record.query.orientation}"
        for col, (image, label) in enumerate(((truth, f"physics ({len(record.query.state.placed)} boxes)"),
                                              (pred, "learned"), (wrong, "red: false +, blue: false -"))):
            ax = axes[row, col]
            ax.imshow(np.swapaxes(image, 0, 1), origin="lower", cmap="Greens" if image.ndim == 2 else None,
                      vmin=0, vmax=1)
            ax.set_title(label if col else f"{name}\n{label}", fontsize=8)
            ax.set_xticks([])
            ax.set_yticks([])
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return Path(path)


def plot_size_curve(sizes: Sequence[int], ious: Sequence[float], path: str | Path, title: str = "") -> Path:
    """Best validation IoU against the number of labelled records used."""
    fig, ax = plt.subplots(figsize=(5, 4))
    ax.plot(sizes, ious, marker="o")
    for size, iou in zip(sizes, ious):
        ax.annotate(f"{iou:.3f}", (size, iou), textcoords="offset points", xytext=(0, 6), ha="center")
    ax.axhline(0.95, color="grey", linestyle="--", label="target 0.95")
    ax.set(xscale="log", xlabel="labelled records", ylabel="validation IoU", title=title)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return Path(path)
