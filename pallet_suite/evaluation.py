"""The paper's Table II: run a planner for many seeded episodes (in parallel processes) and summarise.

Metrics: space_utilization (mean final utilisation), infeasible_rate / unstable_rate /
success_rate (share of episodes ending that way), mean_episode_length (env steps),
mean_episode_reward and episodes (count). Each rate gets a 95 % Wilson interval, each mean a 95 %
normal interval (mean +- 1.96 standard errors), under `<key>_ci95` as [low, high].
"""
from __future__ import annotations

import math
from collections import Counter
import sys
from concurrent.futures import ProcessPoolExecutor
from typing import Any, Iterator

import numpy as np
from tqdm import tqdm

from pallet_suite.errors import PalletError
from pallet_suite.planners.base import Planner
from pallet_suite.placement.loop import transport_summary
from pallet_suite.placement.target import END_REASONS
from pallet_suite.planners.rollout import EpisodeStats, run_episode
from pallet_suite.processes import context, die_with_parent
from pallet_suite.scenario import Scenario

TABLE_KEYS = ("space_utilization", "infeasible_rate", "unstable_rate", "mean_episode_length",
              "mean_episode_reward", "success_rate", "episodes")
Z95 = 1.959963984540054


def mean_interval(values: np.ndarray) -> list[float]:
    """95 % normal interval of the mean."""
    mean = float(np.mean(values))
    half = Z95 * float(np.std(values, ddof=1)) / math.sqrt(len(values)) if len(values) > 1 else 0.0
    return [mean - half, mean + half]


def wilson_interval(successes: int, n: int) -> list[float]:
    """95 % Wilson score interval of a proportion."""
    p = successes / n
    denominator = 1 + Z95 ** 2 / n
    centre = (p + Z95 ** 2 / (2 * n)) / denominator
    half = Z95 * math.sqrt(p * (1 - p) / n + Z95 ** 2 / (4 * n * n)) / denominator
    return [max(0.0, centre - half), min(1.0, centre + half)]


def summarize(stats: list[EpisodeStats]) -> dict[str, Any]:
    """Table II metrics and their 95 % intervals for a list of episodes."""
    if not stats:
        raise PalletError("no episodes to summarise")
    n = len(stats)
    out: dict[str, Any] = {}
    for key, values in (("space_utilization", [s.utilization for s in stats]),
                        ("mean_episode_length", [s.length for s in stats]),
                        ("mean_episode_reward", [s.reward for s in stats])):
        out[key] = float(np.mean(values))
        out[f"{key}_ci95"] = mean_interval(np.asarray(values, dtype=float))
    for key, reason in (("infeasible_rate", "infeasible"), ("unstable_rate", "unstable"),
                        ("success_rate", "success")):
        count = sum(s.end_reason == reason for s in stats)
        out[key] = count / n
        out[f"{key}_ci95"] = wilson_interval(count, n)
    out["episodes"] = n
    return {key: out[key] for name in TABLE_KEYS for key in (name, f"{name}_ci95") if key in out}


def common_keys(stats: list[EpisodeStats]) -> dict[str, Any]:
    """The placement loop's summary keys every target reports (`pallet_suite.placement.loop.SUMMARY_KEYS`), for
    the teleport target: eval's rows sit in one table with robosuite's and the real cell's."""
    reasons = Counter("truncated" if s.truncated else s.end_reason for s in stats)
    return {"target": "teleport", "complete": reasons.get("success", 0),
            "mean_utilization": float(np.mean([s.utilization for s in stats])),
            "end_reasons": {reason: reasons[reason] for reason in END_REASONS if reasons.get(reason)},
            "placements": int(sum(s.length for s in stats)), "collisions": 0, "unreachable": 0,
            "agreement_rate": None, "s_per_placement": None,
            **transport_summary([s.transport for s in stats], [s.end_reason == "success" for s in stats])}


_WORKER: dict[str, Any] = {}


def _init_worker(scenario: Scenario, planner: Planner, mask: str, env_kwargs: dict) -> None:
    if "torch" in sys.modules:  # a learned planner: one thread per episode process (the processes are the parallelism)
        sys.modules["torch"].set_num_threads(1)
    _WORKER.update(scenario=scenario, planner=planner, mask=mask, env_kwargs=env_kwargs)


def _init_pool_worker(*args) -> None:
    die_with_parent()
    _init_worker(*args)


def _episode(seed: int) -> EpisodeStats:
    return run_episode(_WORKER["scenario"], _WORKER["planner"], seed, mask=_WORKER["mask"], **_WORKER["env_kwargs"])


def run_episodes(scenario: Scenario, planner: Planner, episodes: int, seed: int = 0, mask: str = "heuristic",
                 workers: int = 1, env_kwargs: dict | None = None) -> Iterator[EpisodeStats]:
    """Episodes with seeds seed, seed+1, ... in that order, on `workers` processes (1 = this process).

    Each episode resets the planner with its own seed, so results do not depend on `workers`.
    """
    if episodes < 1 or workers < 1:
        raise PalletError(f"episodes and workers must be positive, got {episodes} and {workers}")
    seeds = [seed + i for i in range(episodes)]
    args = (scenario, planner, mask, env_kwargs or {})
    if workers == 1:
        _init_worker(*args)
        yield from map(_episode, seeds)
        return
    with ProcessPoolExecutor(min(workers, episodes), mp_context=context(), initializer=_init_pool_worker,
                             initargs=args) as pool:
        yield from pool.map(_episode, seeds)


def evaluate(scenario: Scenario, planner: Planner, episodes: int, seed: int = 0, mask: str = "heuristic",
             workers: int = 1, progress: bool = True, env_kwargs: dict | None = None
             ) -> tuple[dict[str, Any], list[EpisodeStats]]:
    """Table II metrics over `episodes` seeded episodes, and the episodes themselves."""
    stream = run_episodes(scenario, planner, episodes, seed, mask, workers, env_kwargs)
    stats = list(tqdm(stream, total=episodes, desc=f"eval {planner.name}", disable=not progress, leave=False))
    return summarize(stats), stats
