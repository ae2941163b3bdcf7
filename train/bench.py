"""`pallet bench train`: env steps/s while training with online mask learning on the paper preset.

A short real run (PPO, one env, the learned mask in the main process, one labelling worker, so
one core as the bench convention asks) from a random policy and a random mask. Steps/s is wall
clock from the start of learning to the last policy update, so labelling and mask training are in
it. Also reported: seconds of labelling per recorded state and of mask training per update.
"""
from __future__ import annotations

import tempfile

import numpy as np
import torch

from pallet_suite.scenario import load_scenario
from train.agent import AgentConfig
from train.online_mask import OnlineMaskConfig
from train.run import RunConfig, TrainingRun

STEPS, N_STEPS = 128, 64


def _one(seed: int) -> dict[str, float]:
    scenario = load_scenario(preset="paper")
    config = RunConfig(scenario=scenario.to_dict(), steps=STEPS, seed=seed, mask="online", envs=1,
                       agent=AgentConfig(n_steps=N_STEPS, batch_size=N_STEPS),
                       online=OnlineMaskConfig(label_workers=1))
    with tempfile.TemporaryDirectory() as out:
        run = TrainingRun.open(out, config, resume=False)
        run.train(progress=False)
        rows = run.update_rows
    last = rows[-1]
    labelled = sum(r["labelled"] for r in rows)
    return {"train_env_steps_per_s": last["timesteps"] / last["wall_s"],
            "label_s_per_record": sum(r["label_s"] for r in rows) / max(labelled, 1),
            "mask_train_s_per_update": float(np.mean([r["mask_train_s"] for r in rows]))}


def run(repeats: int | None = None, seed: int = 0) -> tuple[dict, dict]:
    """Medians over `repeats` (default 3) short training runs."""
    repeats = repeats or 3
    torch.set_num_threads(1)
    results = [_one(seed + r) for r in range(repeats)]
    metrics = {key: float(np.median([r[key] for r in results])) for key in results[0]}
    config = {"preset": "paper", "mask": "online", "steps_per_repeat": STEPS, "n_steps": N_STEPS, "envs": 1,
              "label_workers": 1, "repeats": repeats, "cores": 1, "torch_threads": 1}
    return metrics, config
