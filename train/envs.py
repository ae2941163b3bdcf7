"""The training envs: PalletEnv wrapped for PPO rollouts, built in subprocesses.

Each env process holds a `TrainEnv`: the teleport env (its physics check runs there), episode
statistics for the logs (SB3's Monitor), and two hooks for online mask learning:

- `ExternalMask`: the env's mask provider when the learned mask runs in the main process. The map
  for the chosen box arrives with the action (`(action, map)`), so no network weights live in the
  env processes and nothing is copied to them when the mask is retrained;
- recording: before a step the pallet state is copied; after it, the paper's recording policy
  (every unstable ending, other placements with p = 0.1) decides whether the (state, box,
  orientation) query goes back to the main process in `info["mask_query"]` for labelling.

`action_masks()` gives MaskablePPO its per-head masks when the provider lives in the env process.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import gymnasium as gym
import numpy as np
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv

from pallet_suite.boxes import Box
from pallet_suite.envs.palletize import PalletEnv
from pallet_suite.errors import PalletError
from pallet_suite.labelling.states import Query
from pallet_suite.masks.base import MaskProvider
from pallet_suite.pallet import PalletState
from pallet_suite.scenario import Scenario
from pallet_suite.train.cell_obs import CellObservation
from pallet_suite.train.mask_dataset import RecordingPolicy

MASKS = ("online", "heuristic", "none", "physics")
POLICIES = ("cells", "paper")
MASKINGS = ("project", "logits")
CHOICES = ("policy", "random")


class ExternalMask(MaskProvider):
    """The map handed in for the next step by the main process (the batched learned mask)."""

    name = "external"

    def __init__(self) -> None:
        self.next: np.ndarray | None = None

    def feasible(self, state: PalletState, box: Box, orientation: int) -> np.ndarray:
        if self.next is None:
            raise PalletError("no mask map was handed to the env for this step")
        return self.next


class TrainEnv(gym.Wrapper):
    """PalletEnv for training: accepts `(action, map)` for an external mask and records mask queries."""

    def __init__(self, env: PalletEnv, external: ExternalMask | None = None, record: bool = False,
                 recording: RecordingPolicy = RecordingPolicy(), seed: int = 0) -> None:
        super().__init__(env)
        self.pallet_env, self.external, self.record, self.recording = env, external, record, recording
        self.record_rng = np.random.default_rng([seed, 7])

    def step(self, action):
        if isinstance(action, tuple):
            action, given = action
            if self.external is None:
                raise PalletError("this env has its own mask provider; it takes plain actions")
            self.external.next = given
        env = self.pallet_env
        before = (env.state.copy(), env.sequence.buffer) if self.record else None
        obs, reward, terminated, truncated, info = self.env.step(action)
        if before is not None:
            state, buffer = before
            box = buffer[info["slot"]]
            unstable = info["end_reason"] == "unstable"
            # Failed endings are always recorded: an unstable one is a false positive of the mask, an
            # infeasible one (the mask allowed nothing) most likely holds false negatives.
            failed = unstable or info["end_reason"] == "infeasible"
            if box is not None and self.recording.should_record(failed, self.record_rng):
                orientation = env.scenario.orientations[int(np.asarray(action).ravel()[1])]
                cell = info["used_cell"] or info["chosen_cell"]  # where the box went (or was aimed)
                info["mask_query"] = Query(state, box, orientation, int(self.record_rng.integers(2 ** 31)),
                                           tuple(int(c) for c in cell), info["end_reason"] in ("unstable", "infeasible"))
        return obs, reward, terminated, truncated, info

    def action_masks(self) -> np.ndarray:
        """Per-head masks from this env's own provider (`PalletEnv.action_masks`)."""
        return self.pallet_env.action_masks()


@dataclass(frozen=True)
class EnvSpec:
    """How each training env is built (picklable, so subprocesses can build their own)."""

    scenario: Scenario
    mask: str = "online"
    selection: str = "policy"
    placement: str = "policy"
    record_probability: float = 0.1
    policy: str = "cells"

    def __post_init__(self) -> None:
        if self.mask not in MASKS:
            raise PalletError(f"unknown mask '{self.mask}' (known: {', '.join(MASKS)})")
        if self.policy not in POLICIES:
            raise PalletError(f"unknown policy '{self.policy}' (known: {', '.join(POLICIES)})")
        if self.selection not in CHOICES or self.placement not in CHOICES:
            raise PalletError(f"selection and placement must be one of {CHOICES}")

    def factory(self, rank: int, seed: int) -> Callable[[], gym.Env]:
        """A function building env number `rank` (seeded with seed + rank)."""

        def build() -> gym.Env:
            online = self.mask == "online"
            external = ExternalMask() if online else None
            # With the mask in the main process, random selection is drawn there (it must know the box).
            env = PalletEnv(scenario=self.scenario, mask=external if online else self.mask, seed=seed + rank,
                            selection="policy" if online else self.selection, placement=self.placement)
            wrapped = TrainEnv(env, external, record=online,
                               recording=RecordingPolicy(self.record_probability), seed=seed + rank)
            if self.policy == "cells":  # the learned mask narrows `allowed` in the main process
                wrapped = CellObservation(wrapped, None if online else env.mask)
            return Monitor(wrapped, info_keywords=("end_reason", "utilization", "placed"))

        return build


def make_vec_env(spec: EnvSpec, envs: int, seed: int) -> VecEnv:
    """`envs` training envs: in subprocesses (dying with this one) when more than one, else in this process."""
    from functools import partial

    from pallet_suite.processes import START_METHOD, in_worker

    if envs < 1:
        raise PalletError(f"--envs must be at least 1, got {envs}")
    factories = [spec.factory(rank, seed) for rank in range(envs)]
    if envs == 1:
        return DummyVecEnv(factories)
    return SubprocVecEnv([partial(in_worker, factory) for factory in factories], start_method=START_METHOD)
