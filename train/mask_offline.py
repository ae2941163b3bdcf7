"""The offline mask experiment: physics-labelled states from random play, then IoU against dataset size.

`generate` plays seeded episodes with random choices among the heuristic mask's cells (the
labelling package's random play), stops each after a random number of boxes (none up to all but
one), picks a buffer box and orientation, labels the map with the physics labeller and appends the
record to a shard folder. Record i depends only on (seed, i), so runs resume and workers agree.
"""
from __future__ import annotations

import json
import multiprocessing
from pathlib import Path

import numpy as np
from tqdm import tqdm

from pallet_suite.labelling.dataset import Record, ShardWriter, read_records
from pallet_suite.labelling.labeller import Labeller
from pallet_suite.labelling.states import Query, random_play
from pallet_suite.masks.learned import encoding_for, new_model
from pallet_suite.scenario import Scenario
from pallet_suite.train.mask_dataset import MaskDataset
from pallet_suite.train.mask_plots import plot_curves, plot_size_curve, write_history
from pallet_suite.train.mask_training import TrainConfig, evaluate, train_mask

_LABELLER: Labeller | None = None


def make_query(scenario: Scenario, seed: int, index: int) -> Query:
    """Query `index` of a run: a random-play pile of 0..n-1 boxes, a buffer box, an allowed orientation."""
    rng = np.random.default_rng([seed, index])
    episode = scenario.drawn(rng)  # with catalog_draw, each pile of a catalog of its own
    total = len(episode.boxes)
    state, sequence = random_play(episode, int(rng.integers(0, total)), rng)
    boxes = [b for b in sequence.buffer if b is not None] or episode.box_types
    return Query(state, boxes[int(rng.integers(len(boxes)))], int(rng.choice(scenario.orientations)),
                 int(rng.integers(2 ** 31)))


def _label_one(args: tuple[Scenario, int, int]) -> Record:
    global _LABELLER
    scenario, seed, index = args
    if _LABELLER is None or _LABELLER.oracle.scenario is not scenario:
        _LABELLER = Labeller.for_scenario(scenario)
    query = make_query(scenario, seed, index)
    label = _LABELLER.label(query.state, query.box, query.orientation, query.seed).feasible
    return Record(index, query, label)


def generate(scenario: Scenario, out: str | Path, count: int, seed: int = 0, workers: int = 1) -> int:
    """Label records 0..count-1 of run `seed` into shard folder `out`, skipping those already there."""
    with ShardWriter(out, scenario, shard_size=32) as writer:
        todo = [(scenario, seed, i) for i in range(count) if i not in writer.done]
        bar = tqdm(total=len(todo), desc="labelling", unit="map")
        if workers > 1:
            with multiprocessing.get_context("fork").Pool(workers) as pool:
                for record in pool.imap_unordered(_label_one, todo):
                    writer.append(record)
                    bar.update()
        else:
            for job in todo:
                writer.append(_label_one(job))
                bar.update()
        bar.close()
    return len(todo)


def size_curve(source: str | Path, sizes: list[int], out: str | Path, epochs: int = 30,
               config: TrainConfig | None = None, widths: tuple[int, ...] | None = None,
               net: str = "cells") -> list[dict]:
    """Train one model per dataset size (the first N labelled records) and score each on one common
    validation set (the validation split of all records); writes size_curve.{json,png} and one run
    folder per size under `out`."""
    config = config or TrainConfig()
    out = Path(out)
    scenario, records = read_records(source)
    records = [r for r in records if r.label is not None]
    everything = MaskDataset(scenario, capacity=len(records))
    everything.extend(records)
    common_val = everything.split("val")
    encoding = encoding_for(scenario, net)
    rows = []
    for size in sizes:
        dataset = MaskDataset(scenario, capacity=max(size, 5))
        dataset.extend(records[:size])
        model = new_model(encoding, widths, seed=config.seed)
        run = out / f"n{size}"
        result = train_mask(model, dataset, epochs, config, encoding, checkpoint=run)
        write_history(result.history, run / "metrics.csv")
        plot_curves(result.history, run / "curves.png", f"{scenario.name}: {size} records")
        scores = evaluate(model, encoding, common_val, config.eval_batch_size)
        rows.append({"records": size, "train": len(dataset.split("train")), "own_val_iou": result.best.iou,
                     "common_val_records": len(common_val), **{f"common_{k}": v for k, v in scores.items()},
                     "epochs": len(result.history), "dice_weight": config.dice_weight})
        (out / "size_curve.json").write_text(json.dumps(rows, indent=2))
    plot_size_curve([r["records"] for r in rows], [r["common_iou"] for r in rows], out / "size_curve.png",
                    f"{scenario.name}: validation IoU vs labelled records")
    return rows
