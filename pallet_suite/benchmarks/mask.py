"""`pallet bench mask`: cost of one learned-mask decision (encode + forward + threshold) on one thread.

Requests are real mid-episode piles on the paper preset (grid-only random play, so no physics
cost enters the figure). Both networks are measured side by side on the same requests: the
per-cell 2D network (the default; keys `mask_*`) and the paper's 3D U-Net (keys `unet3d_*`).
`*_infer_ms_median` is one request per call; the batch-16 figure is the per-request share of one
call serving 16 (many envs or the whole buffer in one pass).
"""
from __future__ import annotations

import time

import numpy as np

from pallet_suite.random_piles import random_grid_pile
from pallet_suite.scenario import Scenario, load_scenario

BATCH = 16


def _requests(scenario: Scenario, count: int, rng: np.random.Generator) -> list:
    """`count` (state, box, orientation) requests from grid-only random play of 5-25 boxes."""
    out = []
    for _ in range(count):
        state, sequence = random_grid_pile(scenario, int(rng.integers(5, 26)), rng)
        out.append((state, sequence.buffer[0], int(rng.choice(scenario.orientations))))
    return out


def _median_ms(call, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        call()
        times.append(time.perf_counter() - started)
    return float(np.median(times) * 1000)


def _measure(mask, requests: list, repeats: int) -> dict[str, float]:
    for _ in range(5):
        mask.feasible_batch(requests[:1])
        mask.feasible_batch(requests)
    single = iter(range(10 ** 9))
    one = _median_ms(lambda: mask.feasible_batch([requests[next(single) % BATCH]]), repeats)
    batch = _median_ms(lambda: mask.feasible_batch(requests), max(5, repeats // 4))
    encode = _median_ms(lambda: mask.encoding.encode(*requests[0]), repeats)
    return {"infer_ms_median": one, "infer_ms_per_sample_batch16": batch / BATCH, "encode_ms_median": encode}


def run(repeats: int | None = None, seed: int = 0) -> tuple[dict, dict]:
    import torch

    from pallet_suite.masks.learned import make_learned_mask

    repeats = repeats or 50
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    metrics, parameters = {}, {}
    try:
        scenario = load_scenario(preset="paper")
        requests = _requests(scenario, BATCH, np.random.default_rng(seed))
        for net, prefix in (("cells", "mask"), ("unet3d", "unet3d")):
            mask = make_learned_mask(scenario, seed=seed, net=net)
            metrics.update({f"{prefix}_{k}": v for k, v in _measure(mask, requests, repeats).items()})
            parameters[net] = sum(p.numel() for p in mask.model.parameters())
    finally:
        torch.set_num_threads(threads)
    metrics["unet3d_over_cells_infer_ratio"] = metrics["unet3d_infer_ms_median"] / metrics["mask_infer_ms_median"]
    config = {"preset": "paper", "grid": list(scenario.grid_shape), "threads": 1, "repeats": repeats,
              "batch": BATCH, "seed": seed, "parameters": parameters}
    return metrics, config
