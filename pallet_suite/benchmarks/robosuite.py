"""`pallet bench robosuite`: arm env speed and seconds per arm placement (one core, warm JIT).

`arm_env_steps_per_s`: Palletize `env.step` calls per second holding still (UR5e, OSC pose,
20 Hz control, 25 physics substeps each), after robosuite's numba warm-up.
`s_per_placement_median`: wall seconds for the executor to carry one box from the buffer table to
the pallet floor (approach, descend, grasp, lift, rotate, move, lower, release, retreat, settle).
`placement_env_steps_per_s` is the same env.step rate measured during those placements, and
`phase_steps` counts the control steps of each phase (median over placements), which is what a
placement's time is made of: seconds per placement = steps per placement / steps per second.
"""
from __future__ import annotations

import collections
import statistics
import time


def run(repeats: int | None, seed: int) -> tuple[dict, dict]:
    import numpy as np
    import torch

    from pallet_suite.arm.quiet import quiet_robosuite

    quiet_robosuite()
    from pallet_suite.arm.deploy import make_env
    from pallet_suite.arm.executor import ArmExecutor
    from pallet_suite.planners.base import Placement
    from pallet_suite.scenario import load_scenario

    torch.set_num_threads(1)
    repeats = repeats or 3
    scenario = load_scenario(preset="real")
    env = make_env(scenario, "UR5e", seed)
    env.reset()
    hold = np.zeros(env.action_dim)
    hold[-1] = -1.0
    for _ in range(400):  # numba JIT warm-up
        env.step(hold)
    rates = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(200):
            env.step(hold)
        rates.append(200 / (time.perf_counter() - start))
    phases: collections.Counter = collections.Counter()
    executor = ArmExecutor(env, on_step=lambda action: phases.update([executor.phase]))
    cells = [(0, 0), (12, 0), (0, 12), (12, 12)]
    seconds, steps, per_phase = [], [], []
    for k in range(repeats):
        if k % len(cells) == 0:
            env.reset()
        phases.clear()
        start = time.perf_counter()
        result = executor.execute(Placement(0, 0, cells[k % len(cells)]))
        seconds.append(time.perf_counter() - start)
        if not result.ok:
            raise RuntimeError(f"bench placement failed: {result.as_dict()}")
        steps.append(result.steps)
        per_phase.append(dict(phases))
        env.commit_placement(result.placed, result.body)
    env.close()
    names = sorted({name for row in per_phase for name in row})
    metrics = {"arm_env_steps_per_s": statistics.median(rates), "s_per_placement_median": statistics.median(seconds),
               "steps_per_placement_median": statistics.median(steps),
               "placement_env_steps_per_s": sum(steps) / sum(seconds),
               "phase_steps": {n: statistics.median(row.get(n, 0) for row in per_phase) for n in names}}
    config = {"robot": "UR5e", "preset": "real", "control_freq": 20, "repeats": repeats, "threads": 1,
              "placement": "buffer table to pallet floor"}
    return metrics, config
