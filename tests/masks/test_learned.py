"""The learned provider: encoding, batching, thresholding within geometry, safe checkpoints."""
import json

import numpy as np
import pytest
import torch

from pallet_suite.errors import CheckpointError
from pallet_suite.masks.learned import CHANNELS, Encoding, LearnedMask, load_checkpoint, make_learned_mask, \
    new_model, save_checkpoint
from pallet_suite.masks.registry import make_mask
from pallet_suite.pallet import PalletState
from tests.conftest import HARD6, SOFT4, SOFT6


def test_encoding_channels(paper, pile):
    encoding = Encoding.for_scenario(paper)
    x, fits = encoding.encode(pile, SOFT4, 0)
    assert x.shape == (CHANNELS, 25, 25, 20) and fits.shape == (25, 25)
    assert x[0].max() == pytest.approx(1.0)          # the hard box carries the catalog's top density
    assert x[1, 0, 0, 0] == pytest.approx(0.5 / 3)   # soft rigidity over the largest rigidity
    # landing column of corner (0, 0): the 6x6x4 box rests on top of the 6-high soft box
    assert x[2, 0, 0].nonzero()[0].tolist() == [6, 7, 8, 9]
    # a corner whose footprint leaves the pallet has no landing column and does not fit
    assert not fits[24, 24] and x[2, 24, 24].sum() == 0
    # footprint profile of corner (0, 3): half the 6x6 footprint on the soft box top (6), half on the floor
    assert x[3, 0, 3, 6] == pytest.approx(0.5) and x[3, 0, 3, 0] == pytest.approx(0.5)
    assert x[3, 0, 0].sum() == pytest.approx(1.0) and x[3, 24, 24].sum() == 0
    assert np.allclose(x[4:, 5, 5, 5], [6 / 25, 6 / 25, 4 / 20, 500 / 5000, 0.5 / 3])


@pytest.mark.parametrize("net", ["cells", "unet3d"])
def test_random_provider_is_seeded_and_stays_in_geometry(paper, pile, net):
    a = make_learned_mask(paper, seed=3, net=net)
    b = make_learned_mask(paper, seed=3, net=net)
    c = make_learned_mask(paper, seed=4, net=net)
    requests = [(pile, SOFT6, o) for o in range(6)]
    maps = a.feasible_batch(requests)
    assert maps.shape == (6, 25, 25) and maps.dtype == bool
    assert np.array_equal(maps, b.feasible_batch(requests))
    assert not np.array_equal(a.logits(requests)[0], c.logits(requests)[0])
    for (state, box, o), m in zip(requests, maps):
        assert not (m & ~state.feasible_space(state.extent(box, o))).any()


@pytest.mark.parametrize("net", ["cells", "unet3d"])
def test_batch_equals_single_requests(paper, pile, net):
    mask = make_learned_mask(paper, seed=1, net=net)
    requests = [(pile, SOFT6, 0), (PalletState(paper), HARD6, 2), (pile, SOFT4, 5)]
    logits, _ = mask.logits(requests)
    for i, request in enumerate(requests):
        assert np.allclose(mask.logits([request])[0][0], logits[i], atol=1e-4)


def test_threshold_controls_the_map(paper, pile):
    model, encoding = new_model(Encoding.for_scenario(paper)), Encoding.for_scenario(paper)
    with torch.no_grad():
        model.head.bias.fill_(5.0)  # every logit shifted far up: an open map inside geometry
    open_map = LearnedMask(model, encoding, 0.5).feasible(pile, SOFT6, 0)
    assert np.array_equal(open_map, pile.feasible_space(pile.extent(SOFT6, 0)))
    with torch.no_grad():
        model.head.bias.fill_(-50.0)
    assert not LearnedMask(model, encoding, 0.5).feasible(pile, SOFT6, 0).any()


@pytest.mark.parametrize("net", ["cells", "unet3d"])
def test_checkpoint_round_trip_through_registry(paper, pile, tmp_path, net):
    mask = make_learned_mask(paper, seed=5, net=net)
    save_checkpoint(tmp_path / "ck", mask.model, mask.encoding, threshold=0.4)
    for path in (tmp_path / "ck", tmp_path / "ck" / "mask.pt"):
        loaded = make_mask("learned", paper, checkpoint=path)
        assert loaded.threshold == 0.4
        assert np.allclose(loaded.logits([(pile, SOFT6, 0)])[0], mask.logits([(pile, SOFT6, 0)])[0])


@pytest.mark.parametrize("net, key, value", [("unet3d", "widths", [8, 16]), ("cells", "width", 8)])
def test_checkpoint_errors(paper, quick, tmp_path, net, key, value):
    with pytest.raises(CheckpointError, match="not found"):
        make_learned_mask(paper, checkpoint=tmp_path / "missing")
    mask = make_learned_mask(paper, net=net)
    folder = save_checkpoint(tmp_path / "ck", mask.model, mask.encoding)
    small = make_learned_mask(quick, net=net)
    with pytest.raises(CheckpointError, match="grid"):  # a grid larger than the one trained on
        make_learned_mask(paper, checkpoint=save_checkpoint(tmp_path / "small", small.model, small.encoding))
    config = json.loads((folder / "mask.json").read_text())
    config["network"][key] = value
    (folder / "mask.json").write_text(json.dumps(config))
    with pytest.raises(CheckpointError, match="do not load"):
        load_checkpoint(folder)
    (folder / "mask.json").write_text("{not json")
    with pytest.raises(CheckpointError, match="config"):
        load_checkpoint(folder)


def test_pickled_objects_are_refused(paper, tmp_path):
    """weights_only loading: a checkpoint carrying an arbitrary Python object does not load."""
    mask = make_learned_mask(paper)
    folder = save_checkpoint(tmp_path / "ck", mask.model, mask.encoding)
    state = mask.model.state_dict()
    state["payload"] = {1, 2, 3}.__class__  # a class object: only unpickled by full pickle
    torch.save(state, folder / "mask.pt")
    with pytest.raises(CheckpointError, match="do not load"):
        load_checkpoint(folder)


def test_bench_reports_its_keys():
    from pallet_suite.benchmarks.mask import run

    metrics, config = run(repeats=2, seed=0)
    assert {"mask_infer_ms_median", "mask_infer_ms_per_sample_batch16"} <= set(metrics)
    assert all(v > 0 for v in metrics.values()) and config["threads"] == 1


def test_learned_mask_drives_the_env(quick, tmp_path):
    """The env asks the provider for each step's map and projects the chosen cell onto it."""
    import gymnasium

    import pallet_suite  # noqa: F401  (registers the env)

    mask = make_learned_mask(quick, seed=2, net="unet3d")
    with torch.no_grad():
        mask.model.head.bias.fill_(50.0)  # an open map: every fitting cell allowed
    folder = save_checkpoint(tmp_path / "ck", mask.model, mask.encoding)
    env = gymnasium.make("pallet_suite/Palletize-v0", preset="quick", mask="learned", mask_checkpoint=str(folder))
    env.reset(seed=0)
    _, _, terminated, _, info = env.step(np.array([0, 0, 11, 11]))  # off-pallet corner: projected onto the map
    assert info["placed"] == 1 and not terminated
    env.close()
