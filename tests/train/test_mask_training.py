"""Mask training: loss, metrics, a learnable case where validation IoU must rise, checkpoints."""
import json
import numpy as np
import pytest
import torch

from pallet_suite.labelling.dataset import Record
from pallet_suite.labelling.states import Query
from pallet_suite.masks.geometric import HeuristicMask
from pallet_suite.masks.learned import Encoding, make_learned_mask, new_model
from pallet_suite.pallet import PalletState
from pallet_suite.random_piles import random_grid_pile
from pallet_suite.train.mask_dataset import MaskDataset
from pallet_suite.train.mask_training import TrainConfig, evaluate, mask_loss, train_mask


def geometric_records(scenario, count, seed=0):
    """Grid-only random piles labelled by the heuristic rule: a cheap, learnable stand-in for physics."""
    rng = np.random.default_rng(seed)
    rule = HeuristicMask()
    out = []
    for i in range(count):
        state, sequence = random_grid_pile(scenario, int(rng.integers(0, 5)), rng)
        box, orientation = sequence.buffer[0], int(rng.choice(scenario.orientations))
        out.append(Record(i, Query(state, box, orientation, i), rule.feasible(state, box, orientation)))
    return out


def test_loss_ignores_cells_outside_geometry():
    logits = torch.tensor([[[5.0, -5.0]]])
    target = torch.tensor([[[1.0, 0.0]]])
    inside = torch.tensor([[[True, False]]])
    wrong_outside = torch.tensor([[[1.0, 1.0]]])
    assert mask_loss(logits, target, inside) == pytest.approx(float(mask_loss(logits, wrong_outside, inside)))
    assert mask_loss(logits, target, inside, dice_weight=1.0) > mask_loss(logits, target, inside)


def test_iou_precision_recall(quick):
    records = geometric_records(quick, 10)
    model = new_model(Encoding.for_scenario(quick))
    with torch.no_grad():
        model.head.bias.fill_(50.0)  # predict every fitting cell feasible
    scores = evaluate(model, Encoding.for_scenario(quick), records)
    truth = sum(int(r.label.sum()) for r in records)
    fits = sum(int(r.query.state.feasible_space(r.query.state.extent(r.query.box, r.query.orientation)).sum())
               for r in records)
    assert scores["recall"] == pytest.approx(1.0)
    assert scores["precision"] == pytest.approx(truth / fits)
    assert scores["iou"] == pytest.approx(truth / fits)


@pytest.mark.parametrize("dice_weight", [0.0, 1.0])
def test_validation_iou_rises(quick, tmp_path, dice_weight):
    torch.set_num_threads(1)
    dataset = MaskDataset(quick)
    dataset.extend(geometric_records(quick, 150))
    encoding = Encoding.for_scenario(quick)
    model = new_model(encoding, seed=1)
    before = evaluate(model, encoding, dataset.split("val"))["iou"]
    result = train_mask(model, dataset, 8, TrainConfig(batch_size=16, lr=1e-2, dice_weight=dice_weight, patience=8),
                        checkpoint=tmp_path / "ck", progress=False)
    after = evaluate(model, encoding, dataset.split("val"))["iou"]
    assert after == pytest.approx(result.best.iou)  # best weights restored
    assert after > before + 0.1 and after > 0.8
    saved = make_learned_mask(quick, checkpoint=tmp_path / "ck")
    assert evaluate(saved.model, saved.encoding, dataset.split("val"))["iou"] == pytest.approx(after)


def test_early_stopping(quick):
    dataset = MaskDataset(quick)
    dataset.extend(geometric_records(quick, 20))
    result = train_mask(new_model(Encoding.for_scenario(quick)), dataset, 30,
                        TrainConfig(batch_size=8, lr=1e-9, patience=2, min_delta=0.5), progress=False)
    assert result.stopped_early and len(result.history) == 3


def test_mask_train_command_writes_the_run_folder(quick, tmp_path):
    from click.testing import CliRunner

    from pallet_suite.cli import main
    from pallet_suite.train.mask_offline import generate

    generate(quick, tmp_path / "shards", 10, seed=4)
    out = tmp_path / "run"
    result = CliRunner().invoke(main, ["mask-train", str(tmp_path / "shards"), "--out", str(out), "--epochs", "2",
                                       "--batch-size", "4", "--mask-net", "unet3d", "--widths", "4,8", "--threads",
                                       "1", "--json"])
    assert result.exit_code == 0, result.output
    assert {"mask.pt", "mask.json", "metrics.csv", "curves.png", "compare.png", "train.json"} <= \
        {p.name for p in out.iterdir()}
    assert len((out / "metrics.csv").read_text().splitlines()) == 3
    assert make_learned_mask(quick, checkpoint=out).model.config.widths == (4, 8)
    cells = CliRunner().invoke(main, ["mask-train", str(tmp_path / "shards"), "--out", str(tmp_path / "cells"),
                                      "--epochs", "2", "--batch-size", "4", "--widths", "8", "--threads", "1",
                                      "--json"])
    assert cells.exit_code == 0, cells.output
    assert make_learned_mask(quick, checkpoint=tmp_path / "cells").model.config.width == 8
    assert "physics_fpr" in cells.output
    reach = CliRunner().invoke(main, ["mask-train", str(tmp_path / "shards"), "--out", str(tmp_path / "reach"),
                                      "--epochs", "1", "--batch-size", "4", "--widths", "8", "--threads", "1",
                                      "--arm-reach", "--json"])
    assert reach.exit_code == 0, reach.output
    assert json.loads(next(line for line in reach.output.splitlines() if line.startswith("{")))["arm_reach"] is True
    assert make_learned_mask(quick, checkpoint=tmp_path / "reach").model.config.arm_reach
    assert not make_learned_mask(quick, checkpoint=tmp_path / "cells").model.config.arm_reach  # quick names no arm
    unet = CliRunner().invoke(main, ["mask-train", str(tmp_path / "shards"), "--out", str(tmp_path / "u"),
                                     "--mask-net", "unet3d", "--arm-reach"])
    assert unet.exit_code == 2 and "reach" in unet.output
    bad = CliRunner().invoke(main, ["mask-train", str(tmp_path / "shards"), "--out", str(out), "--widths", "a"])
    assert bad.exit_code == 2 and "widths" in bad.output


@pytest.mark.parametrize("mirror,transpose", [((True, False), False), ((False, True), False), ((True, True), True),
                                              ((False, False), True)])
def test_symmetry_matches_encoding_the_mirrored_pile(quick, mirror, transpose):
    """Augmenting an encoded pile gives exactly the encoding (and label) of the mirrored pile."""
    from pallet_suite.boxes import Box
    from pallet_suite.train.mask_training import symmetry

    length, width, _ = quick.grid_shape
    piles = [PalletState(quick), PalletState(quick)]
    hard, soft, query = Box((6, 4, 4), 5000, 3), Box((6, 6, 2), 500, 0.5), Box((6, 4, 2), 500, 0.5)
    for box, orientation, (x, y) in ((hard, 0, (0, 1)), (soft, 0, (3, 5)), (hard, 1, (7, 0))):
        piles[0].place(box, orientation, x, y)
        ex, ey, _ = piles[0].extent(box, orientation)
        if mirror[0]:
            x = length - ex - x
        if mirror[1]:
            y = width - ey - y
        if transpose:
            x, y, orientation = y, x, orientation ^ 1
        piles[1].place(box, orientation, x, y)
    encoding, rule = Encoding.for_scenario(quick), HeuristicMask()
    o = 0
    x0, f0 = encoding.encode(piles[0], query, o)
    x1, f1 = encoding.encode(piles[1], query, o ^ 1 if transpose else o)
    label0 = rule.feasible(piles[0], query, o)
    label1 = rule.feasible(piles[1], query, o ^ 1 if transpose else o)
    x, t, f = symmetry(torch.from_numpy(x0), torch.from_numpy(label0.astype(np.float32)), torch.from_numpy(f0),
                       mirror, transpose)
    assert torch.equal(x, torch.from_numpy(x1))
    assert np.array_equal(t.numpy().astype(bool), label1) and np.array_equal(f.numpy(), f1)


def test_validation_can_be_capped_to_the_newest_records(quick):
    dataset = MaskDataset(quick)
    dataset.extend(geometric_records(quick, 40))
    encoding = Encoding.for_scenario(quick)
    model = new_model(encoding, seed=2)
    with torch.no_grad():
        model.head.bias.fill_(50.0)  # every fitting cell feasible: IoU is the feasible share, which varies
    config = TrainConfig(batch_size=8, lr=0.0, max_batches=1, max_val_records=3, augment=False)
    result = train_mask(model, dataset, 1, config, encoding, progress=False)
    newest = evaluate(model, encoding, dataset.split("val")[-3:])
    whole = evaluate(model, encoding, dataset.split("val"))
    assert result.best.iou == pytest.approx(newest["iou"]) and newest["iou"] != pytest.approx(whole["iou"])


def test_cell_network_learns_where_physics_decides(quick):
    """The per-cell network trains only on the cells the shortcuts leave open, and gets better there."""
    from pallet_suite.masks.learned import encoding_for

    torch.set_num_threads(1)
    dataset = MaskDataset(quick)
    dataset.extend(geometric_records(quick, 150, seed=3))
    encoding = encoding_for(quick, "cells")
    model = new_model(encoding, seed=1)
    before = evaluate(model, encoding, dataset.split("val"))
    result = train_mask(model, dataset, 6, TrainConfig(batch_size=16, lr=1e-2, patience=6), encoding, progress=False)
    assert result.best.iou > before["iou"] and result.best.iou > 0.9
    assert 0.0 <= result.best.physics_fpr < 0.2


def test_sparse_records_are_scored_and_trained_on_their_labelled_cells_only(quick):
    """A sparse record's open cells carry no loss and no score: flipping their labels changes nothing."""
    import dataclasses

    records = geometric_records(quick, 10, seed=4)
    rng = np.random.default_rng(0)
    sparse = [dataclasses.replace(r, labelled=rng.random(r.label.shape) < 0.3) for r in records]
    flipped = [dataclasses.replace(r, label=np.where(r.labelled, r.label, ~r.label)) for r in sparse]
    encoding = Encoding.for_scenario(quick)
    model = new_model(encoding, seed=2)
    same = [evaluate(model, encoding, data) for data in (sparse, flipped, records)]
    assert all(np.isclose(same[0][k], same[1][k], equal_nan=True) for k in same[0])
    assert not all(np.isclose(same[0][k], same[2][k], equal_nan=True) for k in same[0])
    weights = []
    for data in (sparse, flipped):
        dataset = MaskDataset(quick)
        dataset.extend(data)
        trained = new_model(encoding, seed=2)
        train_mask(trained, dataset, 1, TrainConfig(batch_size=4, augment=False), encoding, progress=False)
        weights.append(trained.state_dict())
    for name, value in weights[0].items():
        assert torch.equal(value, weights[1][name]), name


def test_scores_are_undefined_not_perfect_without_positives(quick):
    """Validation maps that allow no cell give NaN IoU/recall, never a reassuring 1.0."""
    records = [Record(r.index, r.query, np.zeros_like(r.label)) for r in geometric_records(quick, 4)]
    model = new_model(Encoding.for_scenario(quick))
    with torch.no_grad():
        model.head.bias.fill_(-50.0)  # predicts nothing either
    scores = evaluate(model, Encoding.for_scenario(quick), records)
    assert np.isnan(scores["iou"]) and np.isnan(scores["recall"]) and np.isnan(scores["precision"])
