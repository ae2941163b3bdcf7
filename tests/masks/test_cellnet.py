"""The per-cell mask network: channels, the paper's shortcuts fixed, the loss only where physics decides."""
import numpy as np
import pytest
import torch

from pallet_suite.cells import CHANNELS, MASK_CHANNELS, NAMES, OptionEncoder
from pallet_suite.masks.cellnet import CellEncoding, CellMaskNet, CellNetConfig, decided
from pallet_suite.masks.learned import load_checkpoint, make_learned_mask, save_checkpoint
from tests.conftest import HARD6, SOFT4


def test_option_channels_describe_the_support(paper, pile):
    channels, fits = OptionEncoder(paper).encode(pile, HARD6, 0)
    assert channels.shape == (CHANNELS, 25, 25) and fits.shape == (25, 25)
    c = {name: channels[i] for i, name in enumerate(NAMES)}
    assert c["floor"][12, 12] == 1 and c["support"][12, 12] == 1          # open floor
    assert c["support"][0, 0] == 1 and c["floor"][0, 0] == 0              # fully on the soft box
    assert c["top_rigidity_mean"][0, 0] == pytest.approx(0.5 / 3)
    assert c["on_soft"][0, 0] == 1 and c["on_hard"][6, 0] == 1
    assert c["support"][0, 3] == pytest.approx(0.5)                       # half over the soft box's top
    assert c["support_y_low"][0, 3] == pytest.approx(1.0) and c["support_y_high"][0, 3] == 0
    assert c["mass"][12, 12] == pytest.approx(5000 * 216 / (5000 * 288))  # 6x6x6 hard over the 8x6x6 hard
    assert not fits[24, 24] and channels[:, 24, 24].sum() == 0


def test_shortcuts_are_fixed_in_predictions(paper, pile):
    mask = make_learned_mask(paper, seed=0)
    with torch.no_grad():
        mask.model.body[-1].bias.fill_(-50.0)  # the network says "unstable" everywhere
    allowed = mask.feasible(pile, HARD6, 0)
    inputs, fits = CellEncoding.for_scenario(paper).encode_batch([(pile, HARD6, 0)])
    fixed, verdict = decided(inputs)
    assert np.array_equal(allowed, (verdict[0].numpy() & fits[0]))  # only the floor cells remain
    assert allowed[12, 12] and not allowed[0, 0]
    with torch.no_grad():
        mask.model.body[-1].bias.fill_(50.0)
    allowed = mask.feasible(pile, SOFT4, 0)
    assert allowed[0, 0] and not allowed[0, 5]  # 1 of 6 columns on the box top: under 25 % support


def test_learnable_cells_exclude_shortcuts(paper, pile):
    inputs, fits = CellEncoding.for_scenario(paper).encode_batch([(pile, HARD6, 0)])
    learn = CellMaskNet().learnable(inputs, torch.from_numpy(fits))[0]
    assert learn[0, 0] and not learn[12, 12] and not learn[24, 24]


def test_an_arm_reach_network_learns_floor_cells_and_sees_positions(paper, pile):
    inputs, fits = CellEncoding.for_scenario(paper).encode_batch([(pile, HARD6, 0)])
    net = CellMaskNet(CellNetConfig(arm_reach=True))
    learn = net.learnable(inputs, torch.from_numpy(fits))[0]
    assert learn[0, 0] and learn[12, 12] and not learn[24, 24]  # the floor is learnt, off-pallet still not
    with torch.no_grad():
        net.body[-1].bias.fill_(-50.0)
        assert (net(inputs)[0][fits[0]] < 0).all()  # nothing fixed feasible, not even the floor
        # The same inputs give other logits at other positions: a network that sees where a cell lies.
        flat = torch.ones_like(inputs)
        net.body[-1].bias.zero_()
        logits = net(flat)[0]
    assert not torch.allclose(logits[2, 2], logits[20, 20])


def test_arm_reach_survives_a_checkpoint_and_old_files_learn_no_reach(real, tmp_path):
    mask = make_learned_mask(real, seed=0)
    assert mask.model.config.arm_reach  # a new mask for a scenario with an arm learns reach
    save_checkpoint(tmp_path, mask.model, mask.encoding)
    model, _, _ = load_checkpoint(tmp_path, real)
    assert model.config.arm_reach
    assert CellNetConfig.from_dict({"in_channels": 19, "width": 32}).arm_reach is False


def test_network_is_small_and_fast_enough(paper):
    net = CellMaskNet()
    assert sum(p.numel() for p in net.parameters()) < 40_000
    assert net(torch.zeros(3, len(MASK_CHANNELS), 25, 25)).shape == (3, 25, 25)


def test_encoded_queries_are_remembered_by_identity(paper, pile):
    from pallet_suite.labelling.states import Query
    encoding = CellEncoding.for_scenario(paper)
    first, again = Query(pile, HARD6, 0, 0), Query(pile, SOFT4, 0, 0)
    inputs, fits = encoding.encode_queries([first, again, first])
    plain, plain_fits = encoding.encode_batch([(pile, HARD6, 0), (pile, SOFT4, 0), (pile, HARD6, 0)])
    assert torch.equal(inputs, plain) and np.array_equal(fits, plain_fits)
    assert len(encoding._memo) == 2  # the repeated query was encoded once
    other = Query(pile, SOFT4, 0, 1)  # equal content, another query: not mistaken for `again`
    assert torch.equal(encoding.encode_queries([other])[0][0], plain[1]) and len(encoding._memo) == 3
