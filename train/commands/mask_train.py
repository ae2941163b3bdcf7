"""`pallet mask-train DATA --out CKPT`: train the mask network (per-cell 2D CNN or 3D U-Net) on physics labels.

DATA is a labelling shard folder or file, or a saved feasible dataset; the scenario comes with it.
The run folder CKPT receives the checkpoint (mask.pt + mask.json), metrics.csv, curves.png and
compare.png (learned against physics maps on validation records).
"""
from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

import click

from pallet_suite.commands.options import FiniteRange


@click.command("mask-train")
@click.argument("data", type=click.Path(exists=True))
@click.option("--out", "out", required=True, type=click.Path(file_okay=False), help="Run folder for the checkpoint.")
@click.option("--epochs", default=30, show_default=True, type=click.IntRange(1))
@click.option("--batch-size", default=16, show_default=True, type=click.IntRange(1))
@click.option("--lr", default=5e-3, show_default=True, type=FiniteRange(min=0, max=10, min_open=True))
@click.option("--dice-weight", default=0.0, show_default=True, type=FiniteRange(min=0, max=100),
              help="Weight of the soft Dice term added to BCE (0: BCE only).")
@click.option("--patience", default=4, show_default=True, type=click.IntRange(1), help="Early-stopping epochs.")
@click.option("--capacity", default=16000, show_default=True, type=click.IntRange(5), help="FIFO capacity.")
@click.option("--limit", default=None, type=click.IntRange(5), help="Use only the first N labelled records.")
@click.option("--mask-net", "net", default="cells", show_default=True, type=click.Choice(["cells", "unet3d"]),
              help="cells: per-cell 2D CNN over support channels; unet3d: the paper's 3D U-Net.")
@click.option("--widths", default=None, help="Channels: U-Net per level (default 6,12,24) or the per-cell width (32).")
@click.option("--arm-reach/--no-arm-reach", "arm_reach", default=None,
              help="Per-cell network: learn the scenario's arm reach from labels that judge it (positions in, floor "
                   "cells learnt). Default: when the scenario names an arm.")
@click.option("--threads", default=2, show_default=True, type=click.IntRange(1), help="Torch threads.")
@click.option("--seed", default=0, show_default=True, type=int)
@click.option("--json", "as_json", is_flag=True, help="Print the best epoch's metrics as JSON.")
def mask_train(data: str, out: str, epochs: int, batch_size: int, lr: float, dice_weight: float, patience: int,
               capacity: int, limit: int | None, net: str, widths: str | None, arm_reach: bool | None, threads: int,
               seed: int, as_json: bool) -> None:
    """Train the learned action mask on labelled DATA and write the run folder OUT."""
    import torch

    from pallet_suite.commands.inputs import reading
    from pallet_suite.commands.paths import output_folder
    from pallet_suite.errors import PalletError
    from pallet_suite.labelling.dataset import read_records
    from pallet_suite.masks.learned import LearnedMask, encoding_for, new_model
    from pallet_suite.train.mask_dataset import MaskDataset
    from pallet_suite.train.mask_plots import plot_comparison, plot_curves, write_history
    from pallet_suite.train.mask_training import TrainConfig, train_mask

    widths = widths or ("32" if net == "cells" else "6,12,24")
    try:
        width_list = tuple(int(w) for w in widths.split(","))
    except ValueError:
        raise PalletError(f"--widths must be comma-separated integers, got {widths!r}") from None
    if not width_list or min(width_list) < 1:
        raise PalletError(f"--widths must be positive integers, got {widths!r}")
    output_folder(out, "--out")
    torch.set_num_threads(threads)
    with reading(data, "label shard"):
        scenario, records = read_records(data)
    records = [r for r in records if r.label is not None][:limit]
    dataset = MaskDataset(scenario, capacity)
    dataset.extend(records)
    click.echo(f"{len(dataset)} labelled records ({len(dataset.split('train'))} train, "
               f"{len(dataset.split('val'))} validation), scenario '{scenario.name}'", err=True)
    encoding = encoding_for(scenario, net)
    model = new_model(encoding, width_list, seed=seed, arm_reach=arm_reach)
    run = Path(out)
    config = TrainConfig(batch_size=batch_size, lr=lr, dice_weight=dice_weight, patience=patience, seed=seed)
    result = train_mask(model, dataset, epochs, config, encoding, checkpoint=run)
    write_history(result.history, run / "metrics.csv")
    plot_curves(result.history, run / "curves.png",
                f"{scenario.name}: {len(dataset)} records, dice weight {dice_weight:g}")
    val = dataset.split("val")
    plot_comparison(LearnedMask(model, encoding), val[:: max(1, len(val) // 4)][:4], run / "compare.png")
    (run / "train.json").write_text(json.dumps({"data": str(data), "records": len(dataset),
                                                "config": asdict(config), "net": net, "widths": list(width_list),
                                                "arm_reach": getattr(model.config, "arm_reach", False),
                                                **result.as_dict()}, indent=2))
    best = result.best
    if as_json:
        click.echo(json.dumps({"checkpoint": str(run), "records": len(dataset), "epochs": len(result.history),
                               "net": net, "arm_reach": getattr(model.config, "arm_reach", False), "iou": best.iou, "precision": best.precision, "recall": best.recall,
                               "physics_fpr": best.physics_fpr, "physics_fnr": best.physics_fnr,
                               "best_epoch": best.epoch}))
    else:
        click.echo(f"best epoch {best.epoch}: IoU {best.iou:.4f}  precision {best.precision:.4f}  "
                   f"recall {best.recall:.4f}  physics-cell FPR {best.physics_fpr:.4f}  -> {run}")
