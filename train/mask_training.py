"""Supervised training of the mask network on the feasible dataset: loss, metrics, schedule, early stop.

The loss covers only the cells the network must learn (`model.learnable`: where the box fits
the pallet, and for the per-cell network also not decided by the paper's shortcuts) and that the
record's label decides (all cells of a full map, the requested ones of a sparse map): BCE, plus optionally a soft Dice term
(`dice_weight`), which weighs the few feasible cells of a crowded pallet as much as the many of an
empty one. Validation reports IoU, precision and recall of the thresholded, geometry-restricted
map, pooled over all labelled cells of the validation records (the paper's IoU), and the false-positive and
false-negative rates over the cells only physics decides (fit, off the floor, at least 25 %
supported: `physics_fpr`, `physics_fnr`), optionally only the newest
`max_val_records` of them (online learning caps it so validation does not grow with the FIFO).
The learning rate follows a cosine schedule over the call's epochs; training stops early when
validation IoU has not risen by `min_delta` for `patience` epochs, and the best weights are
restored (and, with `checkpoint`, written atomically each time they improve).

`train_mask` is what online mask learning calls at every policy update, with the same optimizer
each time if it passes one.
"""
from __future__ import annotations

import copy
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np
import torch
from torch.nn import functional as F
from tqdm import tqdm

from pallet_suite.errors import PalletError
from pallet_suite.labelling.dataset import Record
from pallet_suite.masks.cellnet import CellEncoding, CellMaskNet, decided
from pallet_suite.masks.learned import (CORNER_CHANNELS, SIZE_CHANNELS, Encoding, MaskEncoding, MaskNet,
                                        save_checkpoint)
from pallet_suite.train.mask_dataset import MaskDataset


@dataclass(frozen=True)
class TrainConfig:
    """Optimisation settings for `train_mask`."""

    batch_size: int = 16
    lr: float = 5e-3
    weight_decay: float = 1e-5
    dice_weight: float = 0.0
    patience: int = 4
    min_delta: float = 1e-3
    max_batches: int | None = None  # per epoch; None = one pass over the training split
    augment: bool = True            # random mirror / transpose of each training sample
    eval_batch_size: int = 64
    max_val_records: int | None = None  # validate on the newest this many; None = the whole split
    seed: int = 0


@dataclass(frozen=True)
class EpochMetrics:
    """One epoch: training loss, validation loss and the validation map scores."""

    epoch: int
    train_loss: float
    val_loss: float
    iou: float
    precision: float
    recall: float
    lr: float
    seconds: float
    physics_fpr: float = float("nan")
    physics_fnr: float = float("nan")


@dataclass
class TrainResult:
    """Every epoch's metrics, the best epoch's and whether training stopped early."""

    history: list[EpochMetrics] = field(default_factory=list)
    best: EpochMetrics | None = None
    stopped_early: bool = False

    def as_dict(self) -> dict:
        return {"history": [asdict(m) for m in self.history], "best": asdict(self.best) if self.best else None,
                "stopped_early": self.stopped_early}


def mask_loss(logits: torch.Tensor, target: torch.Tensor, fits: torch.Tensor, dice_weight: float = 0.0) -> torch.Tensor:
    """Mean BCE over cells where the box fits, plus `dice_weight` x soft Dice loss over the same cells."""
    weight = fits.float()
    cells = weight.sum().clamp_min(1.0)
    loss = (F.binary_cross_entropy_with_logits(logits, target, reduction="none") * weight).sum() / cells
    if dice_weight:
        prob = torch.sigmoid(logits) * weight
        hit = target * weight
        dice = 1.0 - (2.0 * (prob * hit).sum() + 1.0) / (prob.sum() + hit.sum() + 1.0)
        loss = loss + dice_weight * dice
    return loss


def _batch(encoding: MaskEncoding,
           records: Sequence[Record]) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """(inputs, target, fit maps, labelled cells) of `records`; labelled is all True for full maps."""
    if isinstance(encoding, CellEncoding):
        inputs, fits = encoding.encode_queries([r.query for r in records])
    else:
        inputs, fits = encoding.encode_batch([(r.query.state, r.query.box, r.query.orientation) for r in records])
    target = torch.from_numpy(np.stack([r.label for r in records]).astype(np.float32))
    labelled = torch.from_numpy(np.stack([np.ones(fits.shape[1:], dtype=bool) if r.labelled is None else
                                          np.asarray(r.labelled, dtype=bool) for r in records]))
    return inputs, target, torch.from_numpy(fits), labelled


def physics_cells(cells: CellEncoding, records: Sequence[Record]) -> torch.Tensor:
    """bool[B, L, W]: cells where the box fits and neither shortcut decides (what needs physics), read
    from the per-cell encoding `cells` (which remembers the records it encoded)."""
    inputs, fits = cells.encode_queries([r.query for r in records])
    return torch.from_numpy(fits) & ~decided(inputs)[0]


def _mirror_corners(grid: torch.Tensor, dim: int, extent: int) -> torch.Tensor:
    """Mirror a corner-indexed map along `dim`: corner c of a box `extent` long goes to n - extent - c."""
    valid = grid.shape[dim] - extent + 1
    out = torch.zeros_like(grid)
    if valid > 0:
        out.narrow(dim, 0, valid).copy_(grid.narrow(dim, 0, valid).flip(dim))
    return out


def symmetry(x: torch.Tensor, target: torch.Tensor, fits: torch.Tensor, mirror: tuple[bool, bool],
             transpose: bool) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """One encoded sample (C, L, W, H) with its label and fit map (L, W) under a pallet symmetry.

    Pallet channels mirror voxel by voxel; the landing column, the label and the fit map are
    indexed by the box's minimum corner, so they mirror within the corners the box can take.
    Transposing (square grids only) also swaps the footprint's two size channels.
    """
    length, width = x.shape[1:3]
    extent = (round(float(x[SIZE_CHANNELS[0], 0, 0, 0]) * length), round(float(x[SIZE_CHANNELS[1], 0, 0, 0]) * width))
    corner = list(CORNER_CHANNELS)
    voxel = [c for c in range(x.shape[0]) if c not in CORNER_CHANNELS and c not in SIZE_CHANNELS]
    for axis in (0, 1):
        if mirror[axis]:
            x = x.clone()
            x[voxel] = x[voxel].flip(axis + 1)
            x[corner] = _mirror_corners(x[corner], axis + 1, extent[axis])
            target = _mirror_corners(target, axis, extent[axis])
            fits = _mirror_corners(fits, axis, extent[axis])
    if transpose:
        if length != width:
            raise PalletError("only a square pallet can be transposed")
        order = list(range(x.shape[0]))
        order[SIZE_CHANNELS[0]], order[SIZE_CHANNELS[1]] = SIZE_CHANNELS[1], SIZE_CHANNELS[0]
        x = x.transpose(1, 2)[order]
        target, fits = target.T, fits.T
    return x, target, fits


def augment(inputs: torch.Tensor, target: torch.Tensor, fits: torch.Tensor,
            rng: np.random.Generator) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Each sample under a random symmetry of the pallet (mirror x, mirror y, transpose if square).

    Physics is mirror-symmetric and so is the placement noise, so a mirrored pile has the mirrored
    label: eight samples for the price of one labelled map.
    """
    square = inputs.shape[2] == inputs.shape[3]
    out = [symmetry(inputs[i], target[i], fits[i], (rng.random() < 0.5, rng.random() < 0.5),
                    square and rng.random() < 0.5) for i in range(len(inputs))]
    return (torch.stack([o[0] for o in out]), torch.stack([o[1] for o in out]),
            torch.stack([o[2] for o in out]))


def evaluate(model: MaskNet, encoding: MaskEncoding, records: Sequence[Record], batch_size: int = 64,
             dice_weight: float = 0.0) -> dict[str, float]:
    """Loss, IoU, precision and recall of the geometry-restricted map (logit > 0) over `records`, and
    the false-positive / false-negative rates over the cells only physics decides."""
    model.eval()
    cells = encoding if isinstance(encoding, CellEncoding) else None  # the U-Net's records get a per-cell one
    tp = fp = fn = 0
    physics_fp = physics_neg = physics_fn = physics_pos = 0
    loss_sum = 0.0
    with torch.inference_mode():
        for start in range(0, len(records), batch_size):
            chunk = records[start:start + batch_size]
            inputs, target, fits, labelled = _batch(encoding, chunk)
            logits = model(inputs)
            weight = model.learnable(inputs, fits) & labelled
            loss_sum += float(mask_loss(logits, target, weight, dice_weight)) * len(inputs)
            pred = (logits > 0) & fits & labelled
            truth = target.bool() & labelled
            tp += int((pred & truth).sum())
            fp += int((pred & ~truth).sum())
            fn += int((~pred & truth).sum())
            hard = labelled & physics_cells(cells or CellEncoding.for_scenario(chunk[0].query.state.scenario), chunk)
            physics_fp += int((pred & ~truth & hard).sum())
            physics_neg += int((~truth & hard).sum())
            physics_fn += int((~pred & truth & hard).sum())
            physics_pos += int((truth & hard).sum())
    return {"loss": loss_sum / max(len(records), 1),
            # undefined, not perfect, when the validation maps allow no cell at all (or nothing is predicted)
            "iou": tp / (tp + fp + fn) if tp + fn else float("nan"),
            "precision": tp / (tp + fp) if tp + fp else float("nan"),
            "recall": tp / (tp + fn) if tp + fn else float("nan"),
            "physics_fpr": physics_fp / physics_neg if physics_neg else 0.0,
            "physics_fnr": physics_fn / physics_pos if physics_pos else 0.0}


def train_mask(model: MaskNet, dataset: MaskDataset, epochs: int, config: TrainConfig = TrainConfig(),
               encoding: MaskEncoding | None = None, optimizer: torch.optim.Optimizer | None = None,
               checkpoint: str | Path | None = None, progress: bool = True,
               on_epoch: Callable[[EpochMetrics], None] | None = None) -> TrainResult:
    """Train `model` in place on the dataset's training split for up to `epochs`; best weights are kept."""
    if epochs < 1:
        raise PalletError(f"epochs must be at least 1, got {epochs}")
    if encoding is None:
        kind = CellEncoding if isinstance(model, CellMaskNet) else Encoding
        encoding = kind.for_scenario(dataset.scenario)
    train, val = dataset.split("train"), dataset.split("val")
    if config.max_val_records is not None:
        val = val[-config.max_val_records:]
    if not train or not val:
        raise PalletError(f"need training and validation records, have {len(train)} and {len(val)} "
                          f"(at least {5} labelled records)")
    optimizer = optimizer or torch.optim.AdamW(model.parameters(), lr=config.lr, weight_decay=config.weight_decay)
    steps = len(range(0, len(train), config.batch_size))
    if config.max_batches is not None:
        steps = min(steps, config.max_batches)
    schedule = torch.optim.lr_scheduler.OneCycleLR(optimizer, max_lr=config.lr, total_steps=epochs * steps,
                                                   pct_start=min(0.3, 1.0 / epochs))
    rng = np.random.default_rng(config.seed)
    result = TrainResult()
    best_state, best_iou, stale = None, -np.inf, 0
    bar = tqdm(total=epochs * steps, desc="mask training", unit="batch", disable=not progress)
    for epoch in range(1, epochs + 1):
        started = time.perf_counter()
        model.train()
        order = rng.permutation(len(train))
        losses = []
        for step in range(steps):
            idx = order[step * config.batch_size:(step + 1) * config.batch_size]
            inputs, target, fits, labelled = _batch(encoding, [train[i] for i in idx])
            # Cells a sparse label leaves open count as not fitting, so they carry no loss (both
            # networks' learnable(inputs, fits) is fits & a map of inputs, so this is
            # learnable(inputs, fits) & labelled) and mirror with the fit map under augmentation.
            fits = fits & labelled
            if config.augment and isinstance(encoding, Encoding):
                inputs, target, fits = augment(inputs, target, fits, rng)
            loss = mask_loss(model(inputs), target, model.learnable(inputs, fits), config.dice_weight)
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()
            schedule.step()
            losses.append(loss.item())
            bar.update()
            bar.set_postfix(loss=f"{np.mean(losses[-20:]):.4f}")
        scores = evaluate(model, encoding, val, config.eval_batch_size, config.dice_weight)
        metrics = EpochMetrics(epoch, float(np.mean(losses)), scores["loss"], scores["iou"], scores["precision"],
                               scores["recall"], float(optimizer.param_groups[0]["lr"]),
                               time.perf_counter() - started, scores["physics_fpr"], scores["physics_fnr"])
        result.history.append(metrics)
        if progress:
            bar.write(f"epoch {epoch}: train loss {metrics.train_loss:.4f}  val loss {metrics.val_loss:.4f}  "
                      f"IoU {metrics.iou:.4f}  precision {metrics.precision:.4f}  recall {metrics.recall:.4f}  "
                      f"physics-cell FPR {metrics.physics_fpr:.4f}")
        if on_epoch is not None:
            on_epoch(metrics)
        score = metrics.iou if math.isfinite(metrics.iou) else -metrics.val_loss  # no positives: by loss
        if score > best_iou + config.min_delta or best_state is None:
            best_iou, stale, result.best = score, 0, metrics
            best_state = copy.deepcopy(model.state_dict())
            if checkpoint is not None:
                save_checkpoint(checkpoint, model, encoding, extra={"metrics": asdict(metrics)})
        else:
            stale += 1
            if stale >= config.patience:
                result.stopped_early = True
                break
    bar.close()
    model.load_state_dict(best_state)
    model.eval()
    return result
