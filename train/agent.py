"""Building, saving and restoring the agent: SB3 PPO (or sb3-contrib MaskablePPO) with one of two policies.

- `cells` (default): the per-cell policy (`pallet_suite.train.cell_policy`), one categorical over every
  (slot, orientation, x, y) with the mask applied to the logits; it reads the per-cell
  observation (`pallet_suite.train.cell_obs`).
- `paper`: the paper's factorised head, one categorical per MultiDiscrete dimension (SB3's
  MultiCategorical over the 61 logits of the paper grid) on the 3D-CNN + MLP features extractor.
  The released code instead drew a Gaussian over the logits and took an argmax, which makes the
  log-probability of the action actually played unknown to PPO's ratio; categorical heads give
  exact log-probabilities and entropies. With `masking="logits"`, MaskablePPO zeroes the
  probability of each head's infeasible values (per-head marginal masks, see
  `pallet_suite.envs.palletize.marginal_action_mask`); with `masking="project"` (the paper) the env moves the
  chosen cell to the nearest feasible one.

VecNormalize: the observation is already scaled by the env, so only rewards are normalised
(per-box rewards are ~0.01 while an empty-slot choice costs -1, and PPO's value loss behaves better
on unit-scale returns).

Saving never pickles: the policy and its optimiser are plain tensor state dicts (`policy.pt`,
`policy_optimizer.pt`, read back with `weights_only=True`), the reward normaliser's statistics a
JSON file; the network is rebuilt from the run's config and the weights loaded into it. Folders
written by older versions hold a pickled `policy.zip`, which is refused, not loaded.
"""
from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.buffers import DictRolloutBuffer
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from pallet_suite.atomic import atomic_write
from pallet_suite.errors import CheckpointError, PalletError
from pallet_suite.train.cell_policy import CellPolicy
from pallet_suite.tensors import load_tensors
from pallet_suite.train.checkpoint import NORMALIZER_FILE, POLICY_FILE, read_normalizer, refuse_legacy
from pallet_suite.train.checkpoint import POLICY_OPTIMIZER_FILE as OPTIMIZER_FILE
from pallet_suite.train.features import PalletFeatures

MASKINGS = ("project", "logits")
POLICIES = ("cells", "paper")


@dataclass(frozen=True)
class AgentConfig:
    """PPO settings and network sizes (per-env rollout length `n_steps`); `target_kl` stops an update's
    epochs early once the policy has moved that far (the guard that keeps fine-tuning from undoing a
    warm start)."""

    n_steps: int = 128
    batch_size: int = 128
    n_epochs: int = 4
    learning_rate: float = 3e-4
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.01
    vf_coef: float = 0.5
    pallet_dim: int = 128
    buffer_dim: int = 64
    hidden: int = 128
    norm_reward: bool = True
    target_kl: float | None = None
    critic: str = "shared"  # per-cell policy: the critic reads the actor's features ("shared") or its own trunk

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def fine_tuning(cls, n_steps: int, envs: int) -> "AgentConfig":
        """The per-cell policy's settings: a small learning rate and clip range, no entropy bonus and a
        KL guard, so PPO refines a warm-started policy instead of scattering it."""
        return cls(n_steps=n_steps, batch_size=min(64, n_steps * envs), n_epochs=4, learning_rate=1e-4,
                   clip_range=0.1, ent_coef=0.0, target_kl=0.03)


def algorithm(masking: str) -> type:
    """PPO for projection, MaskablePPO for logit masking."""
    if masking not in MASKINGS:
        raise PalletError(f"unknown masking '{masking}' (known: {', '.join(MASKINGS)})")
    if masking == "logits":
        from sb3_contrib import MaskablePPO

        return MaskablePPO
    return PPO


def _policy(config: AgentConfig, masking: str, policy: str) -> tuple[type | str, dict]:
    if policy not in POLICIES:
        raise PalletError(f"unknown policy '{policy}' (known: {', '.join(POLICIES)})")
    if policy == "cells":
        if masking != "project":
            raise PalletError("the per-cell policy masks its own logits: use --masking project with --policy cells")
        return CellPolicy, {"net": {"critic": config.critic}}
    kwargs = {"features_extractor_class": PalletFeatures,
              "features_extractor_kwargs": {"pallet_dim": config.pallet_dim, "buffer_dim": config.buffer_dim},
              "net_arch": {"pi": [config.hidden], "vf": [config.hidden]}}
    if masking == "logits":
        from sb3_contrib.common.maskable.policies import MaskableMultiInputActorCriticPolicy

        return MaskableMultiInputActorCriticPolicy, kwargs
    from stable_baselines3.common.policies import MultiInputActorCriticPolicy

    return MultiInputActorCriticPolicy, kwargs


def normalize(venv: VecEnv, config: AgentConfig) -> VecNormalize:
    """Reward normalisation only (observations are already scaled)."""
    return VecNormalize(venv, norm_obs=False, norm_reward=config.norm_reward, gamma=config.gamma)


class MinibatchBuffer(DictRolloutBuffer):
    """SB3's rollout buffer for dict observations, handing each minibatch to torch without copying it twice.

    SB3 gathers a minibatch with fancy indexing (a fresh array) and then copies that array again into a
    tensor; with the per-cell observation a PPO minibatch of 64 steps is 36 MB of channels, so the second
    copy cost about 40 ms per minibatch, every epoch. Every array `_get_samples` hands to `to_torch` is such
    a fresh gather that nothing else holds, so the tensor may share its memory: the same values, one copy."""

    def to_torch(self, array: np.ndarray, copy: bool = False) -> torch.Tensor:
        return super().to_torch(array, copy=False)


def build_agent(venv: VecEnv, config: AgentConfig, masking: str = "project", seed: int = 0,
                tensorboard_log: str | Path | None = None, policy: str = "cells"):
    """A fresh PPO / MaskablePPO with the chosen policy."""
    policy_class, policy_kwargs = _policy(config, masking, policy)
    buffer = {"rollout_buffer_class": MinibatchBuffer} if masking == "project" else {}
    return algorithm(masking)(
        policy_class, venv, n_steps=config.n_steps, batch_size=config.batch_size, n_epochs=config.n_epochs,
        learning_rate=config.learning_rate, gamma=config.gamma, gae_lambda=config.gae_lambda,
        clip_range=config.clip_range, ent_coef=config.ent_coef, vf_coef=config.vf_coef, target_kl=config.target_kl,
        seed=seed, policy_kwargs=policy_kwargs,
        tensorboard_log=None if tensorboard_log is None else str(tensorboard_log), device="cpu", verbose=0, **buffer)


def build_policy(observation_space: gym.spaces.Dict, action_space: gym.spaces.MultiDiscrete, config: AgentConfig,
                 masking: str = "project", policy: str = "cells"):
    """The policy network alone (what a planner needs), untrained."""
    policy_class, policy_kwargs = _policy(config, masking, policy)
    return policy_class(observation_space, action_space, lambda _: config.learning_rate, **policy_kwargs)


def load_policy_weights(module: torch.nn.Module, folder: str | Path) -> None:
    """Load `policy.pt` from a checkpoint folder into a freshly built policy; CheckpointError if unusable."""
    folder = Path(folder)
    refuse_legacy(folder)
    path = folder / POLICY_FILE
    if not path.is_file():
        raise CheckpointError(f"policy weights not found: {path}")
    state = load_tensors(path)
    try:
        module.load_state_dict(state)
    except (RuntimeError, KeyError, TypeError, AttributeError) as exc:
        raise CheckpointError(f"{path}: weights do not fit this policy ({str(exc).splitlines()[0][:160]})") from None


def save_agent(model, venv: VecNormalize, folder: str | Path) -> None:
    """Policy weights, optimiser state and reward-normaliser statistics into `folder`, each atomically."""
    folder = Path(folder)
    weights = {k: v.detach().cpu().clone() for k, v in model.policy.state_dict().items()}
    atomic_write(folder / POLICY_FILE, lambda handle: torch.save(weights, handle))
    atomic_write(folder / OPTIMIZER_FILE, lambda handle: torch.save(model.policy.optimizer.state_dict(), handle))
    stats = {"mean": float(venv.ret_rms.mean), "var": float(venv.ret_rms.var), "count": float(venv.ret_rms.count)}
    atomic_write(folder / NORMALIZER_FILE, lambda handle: handle.write(json.dumps(stats).encode()))


def restore_agent(model, venv: VecNormalize, folder: str | Path, timesteps: int) -> None:
    """Load what `save_agent` wrote into a freshly built agent and normaliser."""
    folder = Path(folder)
    load_policy_weights(model.policy, folder)
    if (folder / OPTIMIZER_FILE).is_file():
        try:
            model.policy.optimizer.load_state_dict(load_tensors(folder / OPTIMIZER_FILE))
        except (ValueError, KeyError, RuntimeError) as exc:
            raise CheckpointError(f"{folder / OPTIMIZER_FILE}: does not fit this policy ({exc})") from None
    mean, var, count = read_normalizer(folder)
    venv.ret_rms.mean, venv.ret_rms.var, venv.ret_rms.count = np.float64(mean), np.float64(var), count
    model.num_timesteps = int(timesteps)
