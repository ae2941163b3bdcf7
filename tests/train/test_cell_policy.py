"""The per-cell actor-critic: where the critic's features come from, and what the value loss may touch."""
import pytest
import torch

from pallet_suite.cells import CHANNELS
from pallet_suite.errors import PalletError
from pallet_suite.train.cell_policy import CRITICS, CROP_GROUPS, MASKED, CellActorCritic, CellNetConfig, crops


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


def whole_grid(net: CellActorCritic, obs: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
    """The actor-critic run on every cell of every used option row (what the windows must reproduce)."""
    rows, allowed = obs["rows"].long(), obs["allowed"] > 0.5
    used = (rows >= 0) & allowed.flatten(2).any(dim=2)
    sample, slot = used.nonzero(as_tuple=True)
    x, mask = obs["cells"][sample, slot], allowed[sample, slot]
    features = net.actor(x)
    logits = torch.full((rows.shape[0], net.actions, *net.grid), MASKED)
    logits[sample, rows[sample, slot]] = net.logit(features).squeeze(1).masked_fill(~mask, MASKED)
    h = features.detach() if net.critic is None else net.critic(x)
    weight = mask[:, None].float()
    row = torch.cat([(h * weight).sum(dim=(2, 3)) / weight.sum(dim=(2, 3)), (h * weight).amax(dim=(2, 3))], dim=1)
    pooled = torch.stack([torch.cat([row[sample == b].mean(dim=0), row[sample == b].amax(dim=0)]) if (sample == b).any()
                          else torch.zeros(2 * row.shape[1]) for b in range(rows.shape[0])])
    logits = logits.flatten(1)
    logits[~used.any(dim=1)] = 0.0  # nothing allowed: uniform over every action
    return logits, net.value(pooled).squeeze(1)


def scattered_observation(batch: int, grid: int = 25) -> dict[str, torch.Tensor]:
    """Option rows whose allowed cells fill windows of every size, at the edges of the pallet too."""
    generator = torch.Generator().manual_seed(1)
    cells = torch.randn(batch, 4, CHANNELS, grid, grid, generator=generator)
    allowed = torch.zeros(batch, 4, grid, grid)
    for b in range(batch):
        for k in range(3):
            x0, y0 = (int(v) for v in torch.randint(0, grid, (2,), generator=generator))
            x1, y1 = (int(v) for v in torch.randint(1, grid + 1, (2,), generator=generator))
            x0, x1, y0, y1 = min(x0, x1 - 1), max(x0 + 1, x1), min(y0, y1 - 1), max(y0 + 1, y1)
            allowed[b, k, x0:x1, y0:y1] = (torch.rand(x1 - x0, y1 - y0, generator=generator) > 0.3).float()
    allowed[1] = 0  # a sample where nothing is allowed
    return {"cells": cells, "rows": torch.tensor([[0.0, 1.0, 2.0, -1.0]] * batch), "allowed": allowed}


@pytest.mark.parametrize("critic", CRITICS)
def test_windows_give_the_whole_grid_logits_and_value(critic):
    torch.manual_seed(0)
    net = CellActorCritic(6, (25, 25), CellNetConfig(critic=critic))
    obs = scattered_observation(90)  # 267 used rows: three window sizes
    assert len(crops(obs["allowed"][obs["allowed"].flatten(2).any(dim=2)] > 0.5, CROP_GROUPS)) == CROP_GROUPS
    logits, value = net(obs)
    want_logits, want_value = whole_grid(net, obs)
    assert torch.equal(logits, want_logits)  # the same products summed in the same order, cell by cell
    torch.testing.assert_close(value, want_value, rtol=1e-5, atol=1e-6)  # pooled sums: their own order
    (torch.log_softmax(logits, dim=1)[:, 7].sum() + value.sum()).backward()
    grads = {name: p.grad.clone() for name, p in net.named_parameters()}
    net.zero_grad()
    want_logits, want_value = whole_grid(net, obs)
    (torch.log_softmax(want_logits, dim=1)[:, 7].sum() + want_value.sum()).backward()
    for name, p in net.named_parameters():
        torch.testing.assert_close(grads[name], p.grad, rtol=1e-4, atol=1e-5, msg=name)


def test_windows_hold_every_allowed_cell_and_its_neighbours():
    mask = torch.zeros(3, 25, 25, dtype=torch.bool)
    mask[0, 0, 0] = True                 # a corner of the pallet: the window stops at the edges
    mask[1, 10:12, 4] = True
    mask[2, 24, 24] = mask[2, 3, 20] = True
    (rows, ix, iy), = crops(mask, 1)
    assert ix.shape[1] == 23 and iy.shape[1] == 6  # row 2: x 3-24 grown to 2-24 (the edge), y 20-24 to 19-24
    for r, x, y in zip(rows.tolist(), ix, iy):
        window = torch.zeros(25, 25, dtype=torch.bool)
        window[x[:, None], y[None, :]] = True
        grown = torch.nn.functional.max_pool2d(mask[r][None, None].float(), 3, 1, 1)[0, 0] > 0
        assert window[grown].all() and 0 <= int(x.min()) and int(x.max()) < 25
