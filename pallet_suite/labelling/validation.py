"""Studies that say whether the labels can be trusted, reproducible from the command line.

1. Shortcut disagreement: for a sample of cells that a shortcut decides (floor -> stable, under 25 %
   support -> unstable, lids that cannot carry the box -> unstable, the stand rule -> stable), run the
   full simulation anyway (every box the load can reach free) and count how often it disagrees. The stand
   rule decides a draw, not a cell: its sample is the cells whose first draw it decides, simulated at
   that very draw.
2. Heuristic vs physics: Zhao et al.'s support rule against the physics labels, as IoU, precision
   and recall of the feasible set, and whether the heuristic's set lies inside the physics one.

From the command line: `pallet label-audit --preset paper --states 50 --json`.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Iterable

import numpy as np

from pallet_suite.labelling.labeller import Labeller, cell_rng, shortcuts
from pallet_suite.labelling.states import Query, iter_mid_episode_queries
from pallet_suite.masks.geometric import HeuristicMask
from pallet_suite.physics.oracle import StabilityOracle, top_loads
from pallet_suite.physics.statics import StandRule
from pallet_suite.physics.world import release_pose
from pallet_suite.scenario import Scenario

# (items, stage name, item count) -> the same items, e.g. wrapped in a progress bar
Progress = Callable[[Iterable[Query], str, int], Iterable[Query]]


@dataclass(frozen=True)
class Disagreement:
    """How often full simulation contradicts a shortcut on the sampled cells."""

    sampled: int
    disagree: int

    @property
    def rate(self) -> float:
        return self.disagree / self.sampled if self.sampled else 0.0


def shortcut_disagreement(queries: Iterable[Query], oracle: StabilityOracle, cells_per_map: int = 10,
                          seed: int = 0) -> dict[str, Disagreement]:
    """Simulate up to `cells_per_map` random cells per query and shortcut (floor, low support, crushed lids,
    the stand rule), each with the labels' noise for that cell."""
    rng = np.random.default_rng(seed)
    counts = {"floor": [0, 0], "low_support": [0, 0], "crushed": [0, 0], "stands": [0, 0]}
    for query in queries:
        state, box, orientation = query.state, query.box, query.orientation
        cuts = shortcuts(state, box, orientation)
        stands = _stand_cells(query, cuts.to_simulate)
        for name, mask, expected in (("floor", cuts.floor, True), ("low_support", cuts.low_support, False),
                                     ("crushed", cuts.crushed, False), ("stands", stands, True)):
            cells = np.argwhere(mask)
            for x, y in cells[rng.permutation(len(cells))[:cells_per_map]]:
                placed = state.candidate(box, orientation, int(x), int(y))
                stable = oracle.judge(state, placed, cell_rng(query.seed, int(x), int(y))).stable
                counts[name][0] += 1
                counts[name][1] += stable != expected
    return {name: Disagreement(*c) for name, c in counts.items()}


def _stand_cells(query: Query, candidates: np.ndarray) -> np.ndarray:
    """The `candidates` cells whose first noisy draw (the labels' `cell_rng`) the stand rule decides."""
    stands = np.zeros_like(candidates)
    if not candidates.any():
        return stands
    state, box, orientation = query.state, query.box, query.orientation
    rule = StandRule(state, box, orientation, top_loads(state))
    for x, y in np.argwhere(candidates):
        placed = state.candidate(box, orientation, int(x), int(y))
        stands[x, y] = rule.stands(placed, release_pose(state, placed, cell_rng(query.seed, int(x), int(y))))
    return stands


def set_agreement(predicted: np.ndarray, truth: np.ndarray) -> dict[str, float]:
    """IoU, precision and recall of `predicted` against `truth` (stacked bool maps), pooled over cells."""
    tp = float((predicted & truth).sum())
    fp = float((predicted & ~truth).sum())
    fn = float((~predicted & truth).sum())
    return {"iou": tp / (tp + fp + fn) if tp + fp + fn else 1.0,
            "precision": tp / (tp + fp) if tp + fp else 1.0,
            "recall": tp / (tp + fn) if tp + fn else 1.0,
            "false_positive_cells": fp, "false_negative_cells": fn}


def heuristic_vs_physics(queries: Iterable[Query], labeller: Labeller) -> dict[str, float]:
    """The heuristic mask scored against physics labels; `subset_maps` = maps where it is a subset."""
    heuristic = HeuristicMask()
    pred, truth = [], []
    for query in queries:
        pred.append(heuristic.feasible(query.state, query.box, query.orientation))
        truth.append(labeller.label(query.state, query.box, query.orientation, query.seed).feasible)
    pred, truth = np.stack(pred), np.stack(truth)
    subset = ~(pred & ~truth).any(axis=(1, 2))
    return {**set_agreement(pred, truth), "subset_maps": float(subset.mean()), "maps": float(len(pred))}


def no_progress(items: Iterable[Query], stage: str, total: int) -> Iterable[Query]:
    """The `progress` of a silent study: `items` unchanged."""
    return items


def study(scenario: Scenario, states: int, seed: int = 0, cells_per_map: int = 10,
          progress: Progress = no_progress) -> dict:
    """Both studies on `states` random-play queries; a JSON-ready dict.

    `progress(items, stage, total)` wraps each stage's loop over the states (random play, shortcut
    cells, physics labels), e.g. with a progress bar: a paper-preset state costs about a second.
    """
    oracle = StabilityOracle(scenario)
    queries = list(progress(iter_mid_episode_queries(scenario, states, seed, oracle), "random play", states))
    shortcut = shortcut_disagreement(progress(queries, "shortcut cells", states), oracle, cells_per_map, seed)
    agreement = heuristic_vs_physics(progress(queries, "physics labels", states), Labeller(oracle))
    return {"scenario": scenario.name, "states": states, "seed": seed,
            "shortcuts": {name: {"sampled": d.sampled, "disagree": d.disagree, "rate": d.rate}
                          for name, d in shortcut.items()},
            "heuristic_vs_physics": agreement}
