"""The features extractor: output size, both branches used, gradients reach both."""
import torch

from pallet_suite.envs.palletize import PalletEnv
from pallet_suite.train.features import PalletFeatures


def _batch(space, n=3, seed=0):
    torch.manual_seed(seed)
    return {"pallet": torch.rand(n, *space["pallet"].shape), "buffer": torch.rand(n, *space["buffer"].shape)}


def test_output_shape_on_both_grids(quick, paper):
    for scenario in (quick, paper):
        space = PalletEnv(scenario=scenario).observation_space
        extractor = PalletFeatures(space, pallet_dim=32, buffer_dim=16)
        out = extractor(_batch(space))
        assert out.shape == (3, 48) and extractor.features_dim == 48


def test_pallet_and_buffer_both_change_the_features(quick):
    space = PalletEnv(scenario=quick).observation_space
    extractor = PalletFeatures(space)
    obs = _batch(space)
    base = extractor(obs)
    other_buffer = {**obs, "buffer": torch.zeros_like(obs["buffer"])}
    other_pallet = {**obs, "pallet": torch.zeros_like(obs["pallet"])}
    assert not torch.allclose(base[:, 128:], extractor(other_buffer)[:, 128:])
    assert torch.allclose(base[:, :128], extractor(other_buffer)[:, :128])
    assert not torch.allclose(base[:, :128], extractor(other_pallet)[:, :128])


def test_gradients_reach_both_branches(quick):
    space = PalletEnv(scenario=quick).observation_space
    extractor = PalletFeatures(space)
    extractor(_batch(space)).sum().backward()
    assert extractor.grid[0].weight.grad.abs().sum() > 0
    assert extractor.buffer[1].weight.grad.abs().sum() > 0
