"""`pallet bench train`: env steps/s while training with online mask learning on the paper preset.

A short real run (PPO, one env, the learned mask in the main process, one labelling worker, so
one core as the bench convention asks) from a random policy and a random mask. Steps/s is wall
clock from the start of learning to the last policy update, so labelling and mask training are in
it. Also reported: seconds of labelling per recorded state and of mask training per update.

Two configurations run side by side on the same seeds: today's default (per-cell policy, per-cell
mask network; keys without prefix) and the paper's (factorised policy, 3D U-Net; `paper_*` keys),
which is what this figure measured before the per-cell networks.
"""
from __future__ import annotations

import tempfile

import numpy as np
import torch

from pallet_suite.scenario import load_scenario
from pallet_suite.train.agent import AgentConfig
from pallet_suite.train.online_mask import OnlineMaskConfig
from pallet_suite.train.run import RunConfig, TrainingRun

STEPS, N_STEPS = 128, 64


def _one(seed: int, policy: str, net: str) -> dict[str, float]:
    scenario = load_scenario(preset="paper")
    agent = AgentConfig.fine_tuning(N_STEPS, 1) if policy == "cells" else AgentConfig(n_steps=N_STEPS,
                                                                                      batch_size=N_STEPS)
    config = RunConfig(scenario=scenario.to_dict(), steps=STEPS, seed=seed, mask="online", envs=1, agent=agent,
                       online=OnlineMaskConfig(label_workers=1, net=net), policy=policy)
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
    metrics = {}
    for prefix, policy, net in (("", "cells", "cells"), ("paper_", "paper", "unet3d")):
        results = [_one(seed + r, policy, net) for r in range(repeats)]
        metrics.update({prefix + key: float(np.median([r[key] for r in results])) for key in results[0]})
    metrics["speedup_over_paper"] = metrics["train_env_steps_per_s"] / metrics["paper_train_env_steps_per_s"]
    config = {"preset": "paper", "mask": "online", "steps_per_repeat": STEPS, "n_steps": N_STEPS, "envs": 1,
              "label_workers": 1, "repeats": repeats, "cores": 1, "torch_threads": 1,
              "default": {"policy": "cells", "mask_net": "cells"}, "paper": {"policy": "paper", "mask_net": "unet3d"}}
    return metrics, config
