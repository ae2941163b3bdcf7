"""Warm start of the per-cell policy from the physics-aware greedy planner: cloning, then DAgger.

Demonstrations are (per-cell observation, greedy's action) pairs. Round 0 plays greedy's own
episodes; each DAgger round lets the current policy act (its most likely allowed action) and
asks greedy what it would have done in the states the policy reaches, so the clone learns to
recover from its own mistakes. Episodes run in the teleport env with the geometric `none` mask:
greedy supplies actions only, never feasibility, and the policy's `allowed` map during cloning is
the pallet's geometry (the learned mask narrows it later, in PPO).

The demonstrations are written to one compressed npz (`Demonstrations.save`, atomic) so a later
run can reuse them (`--demonstrations FILE`).
"""
from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import torch
from tqdm import tqdm

from pallet_suite.atomic import atomic_write
from pallet_suite.envs.palletize import PalletEnv
from pallet_suite.errors import CheckpointError, PalletError
from pallet_suite.planners.greedy import GreedyPlanner
from pallet_suite.planners.options import filled_slots
from pallet_suite.scenario import Scenario
from pallet_suite.train.cell_obs import CellObserver
from pallet_suite.train.cell_policy import CellPolicy

FORMAT = "pallet_suite.demonstrations/1"


@dataclass(frozen=True)
class WarmStartConfig:
    """How many demonstration episodes, DAgger rounds and cloning epochs."""

    episodes: int = 60
    dagger_rounds: int = 2
    dagger_episodes: int = 20
    epochs: int = 6
    batch_size: int = 64
    lr: float = 1e-3

    def __post_init__(self) -> None:
        for name in ("episodes", "epochs", "batch_size"):
            if getattr(self, name) < 1:
                raise PalletError(f"warm start {name} must be positive, got {getattr(self, name)}")
        if self.dagger_rounds < 0 or self.dagger_episodes < 0:
            raise PalletError("warm start DAgger rounds and episodes must not be negative")

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class Demonstrations:
    """Observations (cells stored as float16) and the teacher's flat actions, one row per decision."""

    cells: np.ndarray     # float16[M, K, C, L, W]
    rows: np.ndarray      # int16[M, K]
    allowed: np.ndarray   # bool[M, K, L, W]
    actions: np.ndarray   # int64[M] flat action indices

    def __len__(self) -> int:
        return len(self.actions)

    @classmethod
    def concat(cls, parts: list["Demonstrations"]) -> "Demonstrations":
        return cls(*(np.concatenate([getattr(p, f) for p in parts]) for f in ("cells", "rows", "allowed", "actions")))

    def batch(self, index: np.ndarray) -> dict[str, torch.Tensor]:
        return {"cells": torch.from_numpy(self.cells[index].astype(np.float32)),
                "rows": torch.from_numpy(self.rows[index].astype(np.float32)),
                "allowed": torch.from_numpy(self.allowed[index].astype(np.float32))}

    def save(self, path: str | Path, scenario: Scenario) -> Path:
        import json

        meta = json.dumps({"format": FORMAT, "scenario": scenario.to_dict()})

        def write(handle) -> None:
            np.savez_compressed(handle, cells=self.cells, rows=self.rows, allowed=self.allowed, actions=self.actions,
                                meta=np.array(meta))

        return atomic_write(path, write, suffix=".npz")

    @classmethod
    def load(cls, path: str | Path, scenario: Scenario) -> "Demonstrations":
        from pallet_suite.json_files import parse_json

        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as data:
                text = str(data["meta"])
                parts = [data[k] for k in ("cells", "rows", "allowed", "actions")]
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise CheckpointError(f"{path}: not a demonstrations file ({exc})") from None
        meta = parse_json(text, CheckpointError, f"{path}: the demonstrations' meta")
        if not isinstance(meta, dict) or meta.get("format") != FORMAT:
            raise CheckpointError(f"{path}: not a demonstrations file (format {meta!r})")
        if meta.get("scenario", {}).get("pallet") != scenario.to_dict()["pallet"]:
            raise CheckpointError(f"{path}: demonstrations for another pallet")
        return cls(*parts)


Actor = Callable[[dict[str, np.ndarray]], np.ndarray]


def collect(scenario: Scenario, episodes: int, seed: int, actor: Actor | None = None,
            progress: bool = True, desc: str = "greedy demonstrations") -> tuple[Demonstrations, list[float]]:
    """Greedy's action in every state of `episodes` episodes played by `actor` (None: greedy itself).

    Returns the demonstrations and each episode's final utilisation."""
    env = PalletEnv(scenario=scenario, mask="none")
    teacher = GreedyPlanner(scenario, seed=seed)
    observer = CellObserver(scenario)
    o, (length, width) = len(scenario.orientations), scenario.grid_shape[:2]
    parts: dict[str, list] = {"cells": [], "rows": [], "allowed": [], "actions": []}
    utilization = []
    for episode in tqdm(range(episodes), desc=desc, disable=not progress, leave=False):
        env.reset(seed=seed + episode)
        teacher.reset(seed + episode)
        done = False
        while not done:
            state = env.planning_state()
            obs = observer.observe(state.pallet, state.buffer)
            choice = teacher.plan(state)
            index = scenario.orientations.index(choice.orientation)
            flat = ((choice.slot * o + index) * length + choice.cell[0]) * width + choice.cell[1]
            row = choice.slot * o + index
            k = np.flatnonzero(obs["rows"] == row)
            if filled_slots(state) and len(k) and obs["allowed"][k[0], choice.cell[0], choice.cell[1]] > 0:
                parts["cells"].append(obs["cells"].astype(np.float16))
                parts["rows"].append(obs["rows"].astype(np.int16))
                parts["allowed"].append(obs["allowed"] > 0.5)
                parts["actions"].append(flat)
            action = (choice.slot, index, *choice.cell) if actor is None else actor(obs)
            _, _, terminated, truncated, _ = env.step(action)
            done = terminated or truncated
        utilization.append(env.state.utilization)
    if not parts["actions"]:
        raise PalletError("greedy made no decision to learn from")
    return Demonstrations(np.stack(parts["cells"]), np.stack(parts["rows"]), np.stack(parts["allowed"]),
                          np.asarray(parts["actions"], np.int64)), utilization


def clone(policy: CellPolicy, demos: Demonstrations, config: WarmStartConfig, seed: int = 0,
          progress: bool = True) -> dict[str, float]:
    """Behaviour cloning: cross-entropy of the actor's masked softmax against the teacher's actions.

    Only the actor is trained; returns the last epoch's loss and the share of decisions where the
    policy's most likely action is the teacher's."""
    actor = list(policy.net.actor.parameters()) + list(policy.net.logit.parameters())
    optimizer = torch.optim.Adam(actor, lr=config.lr)
    rng = np.random.default_rng(seed)
    targets = torch.from_numpy(demos.actions)
    steps = max(1, len(demos) // config.batch_size)
    bar = tqdm(total=config.epochs * steps, desc="cloning greedy", unit="batch", disable=not progress, leave=False)
    policy.set_training_mode(True)
    loss_sum = match = 0.0
    for _ in range(config.epochs):
        order = rng.permutation(len(demos))
        loss_sum = match = 0.0
        for step in range(steps):
            index = order[step * config.batch_size:(step + 1) * config.batch_size]
            logits = policy.logits(demos.batch(index))
            loss = torch.nn.functional.cross_entropy(logits, targets[index])
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()
            loss_sum += loss.item() * len(index)
            match += float((logits.argmax(dim=1) == targets[index]).sum())
            bar.update()
            bar.set_postfix(loss=f"{loss.item():.3f}")
    bar.close()
    policy.set_training_mode(False)
    seen = steps * config.batch_size if len(demos) >= config.batch_size else len(demos)
    return {"clone_loss": loss_sum / seen, "clone_match": match / seen}


def policy_actor(policy: CellPolicy) -> Actor:
    """The policy's most likely allowed action for one observation (DAgger's acting policy)."""

    def act(obs: dict[str, np.ndarray]) -> np.ndarray:
        batch = {k: torch.as_tensor(v, dtype=torch.float32)[None] for k, v in obs.items()}
        with torch.no_grad():
            return policy.forward(batch, deterministic=True)[0][0].numpy()

    return act


def warm_start(policy: CellPolicy, scenario: Scenario, config: WarmStartConfig, seed: int,
               demonstrations: str | Path | None = None, out: str | Path | None = None,
               progress: bool = True, log: Callable[[str], None] = print) -> dict[str, float]:
    """Clone greedy into `policy` (demonstrations from a file, or collected here), then DAgger rounds.

    With `out` the demonstrations (all rounds) are written there. Returns the figures of the
    last round: cloning loss and match, utilisation of the policy's own DAgger episodes."""
    started = time.perf_counter()
    if demonstrations is not None:
        demos = Demonstrations.load(demonstrations, scenario)
        log(f"warm start: {len(demos)} greedy decisions from {demonstrations}")
    else:
        demos, utilization = collect(scenario, config.episodes, seed, progress=progress)
        log(f"warm start: {len(demos)} greedy decisions from {config.episodes} episodes "
            f"(greedy utilisation {np.mean(utilization):.3f})")
    figures = clone(policy, demos, config, seed, progress)
    log(f"warm start: cloned, action match {figures['clone_match']:.2f}")
    for round_index in range(1, config.dagger_rounds + 1):
        if not config.dagger_episodes:
            break
        fresh, utilization = collect(scenario, config.dagger_episodes, seed + 10_000 * round_index,
                                     actor=policy_actor(policy), progress=progress, desc=f"DAgger round {round_index}")
        demos = Demonstrations.concat([demos, fresh])
        figures = {**clone(policy, demos, config, seed + round_index, progress),
                   "dagger_utilization": float(np.mean(utilization))}
        log(f"warm start: DAgger round {round_index}: policy utilisation {figures['dagger_utilization']:.3f}, "
            f"{len(demos)} decisions, action match {figures['clone_match']:.2f}")
    if out is not None:
        demos.save(out, scenario)
    figures.update(demonstrations=len(demos), warm_start_s=time.perf_counter() - started)
    return figures
