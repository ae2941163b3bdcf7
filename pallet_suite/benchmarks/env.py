"""`pallet bench env`: teleport env steps per second (mask + physics check), random planner, paper preset, one core."""
from __future__ import annotations

import time

import numpy as np

from pallet_suite.envs.palletize import PalletEnv
from pallet_suite.planners.random import RandomPlanner
from pallet_suite.scenario import load_scenario

STEPS = 300


def _steps_per_second(env: PalletEnv, planner: RandomPlanner, seed: int) -> float:
    """Steps/s over `STEPS` env steps driven by the random planner, episodes reset as they end."""
    orientations = env.scenario.orientations
    env.reset(seed=seed)
    planner.reset(seed)
    start = time.perf_counter()
    for _ in range(STEPS):
        placement = planner.plan(env.planning_state())
        _, _, terminated, truncated, _ = env.step(
            (placement.slot, orientations.index(placement.orientation), *placement.cell))
        if terminated or truncated:
            env.reset()
    return STEPS / (time.perf_counter() - start)


def run(repeats: int | None = None, seed: int = 0) -> tuple[dict, dict]:
    """Median env steps/s with the heuristic and with no mask."""
    repeats = repeats or 5
    scenario = load_scenario(preset="paper")
    metrics = {}
    for mask in ("heuristic", "none"):
        env, planner = PalletEnv(scenario=scenario, mask=mask), RandomPlanner(scenario)
        rates = [_steps_per_second(env, planner, seed + r) for r in range(repeats)]
        metrics[f"env_steps_per_s_{mask}"] = float(np.median(rates))
    config = {"preset": "paper", "planner": "random", "steps_per_repeat": STEPS, "repeats": repeats,
              "noise": True, "cores": 1}
    return metrics, config
