"""The per-cell actor-critic: where the critic's features come from, and what the value loss may touch."""
import pytest
import torch

from pallet_suite.cells import CHANNELS
from pallet_suite.errors import PalletError
from pallet_suite.train.cell_policy import CellActorCritic, CellNetConfig


def observation(batch: int = 3, rows: int = 4, grid: int = 9) -> dict[str, torch.Tensor]:
    generator = torch.Generator().manual_seed(0)
    return {"cells": torch.randn(batch, rows, CHANNELS, grid, grid, generator=generator),
            "rows": torch.tensor([[0.0, 1.0, 2.0, -1.0]] * batch),
            "allowed": (torch.rand(batch, rows, grid, grid, generator=generator) > 0.3).float()}


def grads_of_value(net: CellActorCritic) -> dict[str, torch.Tensor | None]:
    net.zero_grad()
    _, value = net(observation())
    value.sum().backward()
    return {name: p.grad for name, p in net.named_parameters()}


def test_shared_critic_reads_the_actor_but_its_loss_never_reaches_it():
    net = CellActorCritic(6, (9, 9), CellNetConfig(critic="shared"))
    assert not any(name.startswith("critic.") for name, _ in net.named_parameters())
    grads = grads_of_value(net)
    assert all(grads[n] is None or not grads[n].any() for n in grads if n.startswith(("actor.", "logit.")))
    assert all(grads[n] is not None and grads[n].any() for n in grads if n.startswith("value."))
    with torch.no_grad():  # the value does depend on the actor's features
        before = net(observation())[1]
        net.actor[0].bias.add_(1.0)
        assert not torch.allclose(before, net(observation())[1])


def test_own_critic_trains_its_trunk_and_leaves_the_actor_alone():
    net = CellActorCritic(6, (9, 9), CellNetConfig(critic="own"))
    grads = grads_of_value(net)
    assert any(grads[n] is not None and grads[n].any() for n in grads if n.startswith("critic."))
    assert all(grads[n] is None or not grads[n].any() for n in grads if n.startswith(("actor.", "logit.")))


def test_unknown_critic_is_refused():
    with pytest.raises(PalletError, match="unknown critic"):
        CellNetConfig(critic="oracle")
