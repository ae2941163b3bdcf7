"""The per-cell policy: a logit for every (slot, orientation, x, y), one categorical over all of them.

Each option row of the observation (`pallet_suite.train.cell_obs`) goes through the same small fully
convolutional actor: 1x1 convolutions read the option's channels at each cell, one 3x3
convolution adds the neighbourhood, and a 1x1 head gives the cell's logit. Cells the mask does not
allow get a logit of `MASKED` before the softmax, so their probability is zero (to float
precision) and the log-probability of the action played is exact. A state where the mask allows
nothing gets a uniform distribution over every action (the env then ends the episode as
infeasible, as it does for the paper's projection).

The critic pools per-cell features (mean and max over allowed cells, then mean and max over option
rows) into a value. With `critic="shared"` (the default) those are the actor trunk's features,
detached: the value loss never reaches the actor, so a warm-started actor is not disturbed by a
freshly initialised value loss, and the critic costs no convolutions of its own (it was about 45 % of
a PPO update's compute). `critic="own"` gives the critic its own trunk of the actor's shape, the
layout the bundled planner was trained with.

Actions stay in the env's MultiDiscrete layout (slot, orientation index, x, y); the flat index is
((slot * O + orientation) * L + x) * W + y.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import gymnasium as gym
import torch
from stable_baselines3.common.policies import BasePolicy
from torch import nn

import pallet_suite.torch_cpu  # noqa: F401  (subnormals flushed: see the module)
from pallet_suite.cells import CHANNELS
from pallet_suite.errors import PalletError

MASKED = -1e8
CRITICS = ("shared", "own")
CROP_ROWS = 64  # option rows per window size (`crops`), up to CROP_GROUPS sizes: each group is one more pass
CROP_GROUPS = 3
UNDERFLOW = -104.0  # exp(x) of a float32 x below this rounds to +0.0 (the smallest subnormal is exp(-103.3))


@dataclass(frozen=True)
class CellNetConfig:
    """Widths of the trunk and the value head, and where the critic's per-cell features come from."""

    hidden: int = 32
    value_hidden: int = 64
    critic: str = "shared"

    def __post_init__(self) -> None:
        if self.critic not in CRITICS:
            raise PalletError(f"unknown critic {self.critic!r} (known: {', '.join(CRITICS)})")

    def to_dict(self) -> dict:
        return asdict(self)


def _trunk(hidden: int) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(CHANNELS, hidden, 1), nn.ReLU(), nn.Conv2d(hidden, hidden, 3, padding=1), nn.ReLU(),
                         nn.Conv2d(hidden, hidden, 1), nn.ReLU())


class CellActorCritic(nn.Module):
    """Observation dict -> (flat masked logits [B, A*L*W], value [B])."""

    def __init__(self, actions: int, grid: tuple[int, int], config: CellNetConfig = CellNetConfig()) -> None:
        super().__init__()
        self.actions, self.grid, self.config = actions, grid, config
        self.actor = _trunk(config.hidden)
        self.logit = nn.Conv2d(config.hidden, 1, 1)
        self.critic = _trunk(config.hidden) if config.critic == "own" else None
        self.value = nn.Sequential(nn.Linear(4 * config.hidden, config.value_hidden), nn.ReLU(),
                                   nn.Linear(config.value_hidden, 1))
        # NHWC convolutions run about 1.3-1.6x faster on CPU than NCHW at these widths (oneDNN)
        self.to(memory_format=torch.channels_last)

    def forward(self, obs: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        cells, rows, allowed = obs["cells"], obs["rows"].long(), obs["allowed"] > 0.5
        batch, k = rows.shape
        length, width = self.grid
        used = (rows >= 0) & allowed.flatten(2).any(dim=2)
        sample, slot = used.nonzero(as_tuple=True)
        cell_mask = allowed[sample, slot]
        nhwc = cells.permute(0, 1, 3, 4, 2)  # the trunks run channels-last: crops are gathered in that layout
        logits_r = cells.new_full((len(sample), length, width), MASKED)
        stats = cells.new_zeros((len(sample), 2 * self.config.hidden))
        for members, ix, iy in crops(cell_mask, min(CROP_GROUPS, max(1, len(sample) // CROP_ROWS))):
            at = (members[:, None, None], ix[:, :, None], iy[:, None, :])
            x = nhwc[sample[members][:, None, None], slot[members][:, None, None], ix[:, :, None], iy[:, None, :]]
            x = x.permute(0, 3, 1, 2)
            mask = cell_mask[at]
            features = self.actor(x)
            logits_r = logits_r.index_put(at, self.logit(features).squeeze(1))
            critic_features = features.detach() if self.critic is None else self.critic(x)
            stats = stats.index_put((members,), _row_stats(critic_features, mask))
        logits_r = logits_r.masked_fill(~cell_mask, MASKED)
        logits = torch.full((batch, self.actions, length, width), MASKED, dtype=cells.dtype, device=cells.device)
        logits[sample, rows[sample, slot]] = logits_r
        logits = logits.flatten(1)
        nothing = ~used.any(dim=1)
        if nothing.any():
            logits = torch.where(nothing[:, None], torch.zeros_like(logits), logits)
        return logits, self._value(stats, sample, batch)

    def _value(self, row: torch.Tensor, sample: torch.Tensor, batch: int) -> torch.Tensor:
        """Each option row's pooled features `row` [R, 2 * hidden] (`_row_stats`) pooled over each sample's rows
        (mean and max), then the value head."""
        hidden = self.config.hidden
        pooled = row.new_zeros((batch, 4 * hidden))
        if len(sample):
            counts = row.new_zeros(batch).index_add_(0, sample, torch.ones_like(sample, dtype=row.dtype))
            total = row.new_zeros((batch, 2 * hidden)).index_add_(0, sample, row)
            top = row.new_zeros((batch, 2 * hidden)).scatter_reduce_(
                0, sample[:, None].expand_as(row), row, "amax", include_self=False)
            pooled = torch.cat([total / counts.clamp(min=1.0)[:, None], top], dim=1)
        return self.value(pooled).squeeze(1)


def _probabilities(log_probs: torch.Tensor) -> torch.Tensor:
    """`log_probs.exp()`, value for value (gradient too), without exp's slow path on the masked cells.

    exp of a float32 below UNDERFLOW is exactly +0.0, but the CPU kernel takes a path several times
    slower for such inputs (20 ms instead of 3 ms for a minibatch's 1.2 M logits, nearly all masked):
    those entries are set to 0 directly."""
    gone = log_probs < UNDERFLOW
    return log_probs.masked_fill(gone, 0.0).exp().masked_fill(gone, 0.0)


def _row_stats(h: torch.Tensor, cell_mask: torch.Tensor) -> torch.Tensor:
    """[R, 2 * hidden]: per-cell critic features h [R, hidden, H, W] averaged and maxed over the allowed cells
    (the max with 0 elsewhere: the features are ReLU outputs, so that is the max over the allowed cells)."""
    weight = cell_mask[:, None].to(h.dtype)
    mean = (h * weight).sum(dim=(2, 3)) / weight.sum(dim=(2, 3)).clamp(min=1.0)
    peak = h.masked_fill(~cell_mask[:, None], 0.0).amax(dim=(2, 3))
    return torch.cat([mean, peak], dim=1)


def crops(cell_mask: torch.Tensor, groups: int) -> list[tuple[torch.Tensor, torch.Tensor, torch.Tensor]]:
    """Windows of the grid that hold every allowed cell of each row and its 3 x 3 neighbourhood, in up to
    `groups` groups of rows sharing a window size: [(rows, x indices [r, H], y indices [r, W]), ...].

    Why the trunk may run on a window alone: a cell's logit and critic features depend on the channels
    of its 3 x 3 neighbourhood only (1x1, 3x3, 1x1 convolutions), and only allowed cells are read (the
    others are masked before the softmax and left out of the critic's pooling, so no gradient comes from
    them either). A window that holds the allowed cells grown by one cell, or reaches the pallet's edge
    where the convolution pads with zeros as it does on the whole grid, gives those cells exactly their
    whole-grid inputs. Early in training the allowed cells of a row fill about 58 % of the grid on
    average; rows sorted by window area share a few sizes so each group is one batched pass."""
    r, length, width = cell_mask.shape
    if r == 0:
        return []
    any_x, any_y = cell_mask.any(dim=2), cell_mask.any(dim=1)
    ax, ay = torch.arange(length), torch.arange(width)
    x0 = (torch.where(any_x, ax, length).amin(dim=1) - 1).clamp(min=0)
    x1 = (torch.where(any_x, ax, -1).amax(dim=1) + 2).clamp(max=length)
    y0 = (torch.where(any_y, ay, width).amin(dim=1) - 1).clamp(min=0)
    y1 = (torch.where(any_y, ay, -1).amax(dim=1) + 2).clamp(max=width)
    order = torch.argsort((x1 - x0) * (y1 - y0), stable=True)
    out = []
    for members in torch.tensor_split(order, min(groups, r)):
        h, w = int((x1 - x0)[members].max()), int((y1 - y0)[members].max())
        sx, sy = torch.minimum(x0[members], x1[members] - h).clamp(min=0), torch.minimum(y0[members], y1[members] - w).clamp(min=0)
        out.append((members, sx[:, None] + torch.arange(h), sy[:, None] + torch.arange(w)))
    return out


class CellPolicy(BasePolicy):
    """SB3 policy over the per-cell observation; PPO trains it as it trains its own ActorCriticPolicy."""

    def __init__(self, observation_space: gym.spaces.Dict, action_space: gym.spaces.MultiDiscrete, lr_schedule,
                 net: dict | None = None, use_sde: bool = False, **kwargs) -> None:
        super().__init__(observation_space, action_space, optimizer_class=torch.optim.Adam,
                         optimizer_kwargs={"eps": 1e-5}, normalize_images=False)
        nvec = [int(v) for v in action_space.nvec]
        self.nvec = nvec
        self.net_config = CellNetConfig(**(net or {}))
        self.net = CellActorCritic(nvec[0] * nvec[1], (nvec[2], nvec[3]), self.net_config)
        self.optimizer = self.optimizer_class(self.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs)

    def _get_constructor_parameters(self) -> dict:
        data = super()._get_constructor_parameters()
        data.update(net=self.net_config.to_dict())
        return data

    # ---- actions <-> flat indices ----------------------------------------------------------------
    def to_flat(self, actions: torch.Tensor) -> torch.Tensor:
        n, o, length, width = self.nvec
        a = actions.long()
        return ((a[:, 0] * o + a[:, 1]) * length + a[:, 2]) * width + a[:, 3]

    def from_flat(self, flat: torch.Tensor) -> torch.Tensor:
        n, o, length, width = self.nvec
        y = flat % width
        x = (flat // width) % length
        row = flat // (width * length)
        return torch.stack([row // o, row % o, x, y], dim=1)

    # ---- SB3 interface ---------------------------------------------------------------------------
    def forward(self, obs, deterministic: bool = False):
        logits, values = self.net(obs)
        dist = torch.distributions.Categorical(logits=logits)
        flat = torch.argmax(logits, dim=1) if deterministic else dist.sample()
        return self.from_flat(flat), values[:, None], dist.log_prob(flat)

    def evaluate_actions(self, obs, actions: torch.Tensor):
        logits, values = self.net(obs)
        log_probs = torch.log_softmax(logits, dim=1)
        flat = self.to_flat(actions)
        chosen = log_probs.gather(1, flat[:, None]).squeeze(1)
        entropy = -(_probabilities(log_probs) * log_probs).sum(dim=1)
        return values[:, None], chosen, entropy

    def predict_values(self, obs) -> torch.Tensor:
        return self.net(obs)[1][:, None]

    def _predict(self, observation, deterministic: bool = False) -> torch.Tensor:
        return self.forward(observation, deterministic)[0]

    def logits(self, obs) -> torch.Tensor:
        """Flat masked logits [B, A*L*W] (what decision-time verification ranks)."""
        return self.net(obs)[0]
