"""Building the agent: SB3 PPO (or sb3-contrib MaskablePPO) over the env's MultiDiscrete action.

The action (slot, orientation, x, y) gets one categorical head per dimension (SB3's
MultiCategorical distribution over the 61 logits of the paper grid). The released code instead
drew a Gaussian over the logits and took an argmax, which makes the log-probability of the action
actually played unknown to PPO's ratio; categorical heads give exact log-probabilities and
entropies. With `masking="logits"`, MaskablePPO zeroes the probability of each head's infeasible
values (per-head marginal masks, see `train.envs.marginal_action_mask`); with `masking="project"`
(the paper) the env moves the chosen cell to the nearest feasible one.

VecNormalize: the observation is already scaled to [0, 1] by the env, so only rewards are
normalised (per-box rewards are ~0.01 while an empty-slot choice costs -1, and PPO's value loss
behaves better on unit-scale returns).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from pallet_suite.errors import CheckpointError, PalletError
from train.features import PalletFeatures

MASKINGS = ("project", "logits")


@dataclass(frozen=True)
class AgentConfig:
    """PPO settings and network sizes (per-env rollout length `n_steps`)."""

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

    def to_dict(self) -> dict:
        return asdict(self)


def algorithm(masking: str) -> type:
    """PPO for projection, MaskablePPO for logit masking."""
    if masking not in MASKINGS:
        raise PalletError(f"unknown masking '{masking}' (known: {', '.join(MASKINGS)})")
    if masking == "logits":
        from sb3_contrib import MaskablePPO

        return MaskablePPO
    return PPO


def normalize(venv: VecEnv, config: AgentConfig) -> VecNormalize:
    """Reward normalisation only (observations are already in [0, 1])."""
    return VecNormalize(venv, norm_obs=False, norm_reward=config.norm_reward, gamma=config.gamma)


def build_agent(venv: VecEnv, config: AgentConfig, masking: str = "project", seed: int = 0,
                tensorboard_log: str | Path | None = None):
    """A fresh PPO / MaskablePPO with the 3D-CNN + MLP features extractor."""
    policy_kwargs = {"features_extractor_class": PalletFeatures,
                     "features_extractor_kwargs": {"pallet_dim": config.pallet_dim, "buffer_dim": config.buffer_dim},
                     "net_arch": {"pi": [config.hidden], "vf": [config.hidden]}}
    return algorithm(masking)(
        "MultiInputPolicy", venv, n_steps=config.n_steps, batch_size=config.batch_size, n_epochs=config.n_epochs,
        learning_rate=config.learning_rate, gamma=config.gamma, gae_lambda=config.gae_lambda,
        clip_range=config.clip_range, ent_coef=config.ent_coef, vf_coef=config.vf_coef, seed=seed,
        policy_kwargs=policy_kwargs, tensorboard_log=None if tensorboard_log is None else str(tensorboard_log),
        device="cpu", verbose=0)


def load_agent(path: str | Path, masking: str = "project", venv: VecEnv | None = None):
    """A saved agent (policy.zip); CheckpointError when missing or unreadable."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"policy file not found: {path}")
    try:
        return algorithm(masking).load(str(path), env=venv, device="cpu")
    except (ValueError, KeyError, RuntimeError, OSError, EOFError) as exc:
        raise CheckpointError(f"{path}: policy does not load ({str(exc).splitlines()[0]})") from None
    except Exception as exc:  # zip/pickle errors of a corrupt file come in many types
        raise CheckpointError(f"{path}: not a policy checkpoint ({type(exc).__name__})") from None
