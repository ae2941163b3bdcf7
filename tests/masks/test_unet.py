"""The mask U-Net: output shape on any grid, the oneDNN batch-1 path, gradients."""
import pytest
import torch

from pallet_suite.masks.unet import MaskUNet, UNetConfig


@pytest.mark.parametrize("grid", [(25, 25, 20), (12, 12, 10), (7, 9, 5), (24, 24, 20)])
def test_output_is_one_logit_per_column(grid):
    model = MaskUNet(UNetConfig(8, grid[2])).eval()
    with torch.inference_mode():
        out = model(torch.randn(2, 8, *grid))
    assert out.shape == (2, grid[0], grid[1])
    assert torch.isfinite(out).all()


def test_batch_one_matches_batched_forward():
    """Batch 1 goes through oneDNN directly, batch 3 through PyTorch's own choice: same numbers."""
    torch.manual_seed(0)
    model = MaskUNet(UNetConfig(8, 10, (4, 8))).eval()
    x = torch.randn(3, 8, 12, 12, 10)
    with torch.inference_mode():
        together = model(x)
        alone = torch.cat([model(x[i:i + 1]) for i in range(3)])
    assert torch.allclose(together, alone, atol=1e-5)


def test_wrong_input_shape_is_refused():
    model = MaskUNet(UNetConfig(8, 10))
    with pytest.raises(ValueError, match="expected"):
        model(torch.randn(1, 8, 12, 12, 9))
    with pytest.raises(ValueError, match="expected"):
        model(torch.randn(1, 7, 12, 12, 10))


def test_gradients_reach_every_parameter():
    model = MaskUNet(UNetConfig(8, 6, (4, 8, 16)))
    model(torch.randn(1, 8, 9, 9, 6)).sum().backward()
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in model.parameters())


def test_config_round_trips():
    config = UNetConfig(8, 20, (6, 12))
    assert UNetConfig.from_dict(config.to_dict()) == config
