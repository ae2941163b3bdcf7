"""The physics-aware greedy planner and the paper's two ablations built on it.

Greedy score of dropping a box (slot, orientation) at a cell, over the heuristic mask's cells,
higher is better (every term is scaled to about [0, 1]):

  + w_contact  * side contact: share of the box's side area touching walls or neighbours
  - w_top      * top height / H          (fill low, layer by layer)
  - w_gap      * empty volume trapped under the box / box volume
  - w_bl       * (x + y) / (L + W)       (pack from one corner)
  - w_headroom * unusable headroom: 0 < H - top < the smallest remaining box side
  + w_hard     * strength * (1 - top / H) (heavy, hard boxes go low and go first)
  - w_soft_low * (1 - strength) * hard boxes still to come * (share resting on the floor or hard tops)
    (soft boxes stack on soft ones, so they do not take room a hard box needs below it)
  - w_crush    * strength * share of the footprint resting on soft tops (a heavy box crushes them)

`strength` is the box's density x rigidity over the catalog's largest (`BoxScales`: computed from the
box's properties, so a box outside the catalog is read too). The best `verify` candidates
(the best the robot can reach, where the state says what it can) are then checked by physics
(`pallet_suite.planners.verify`): dropped `samples` times with the
scenario's placement noise, the first that stays well inside the thresholds wins. With a scenario that
names a transport test (`transport: {k: ...}`) a candidate holds only if the pile with it also passes
that test at k (`pallet_suite.physics.transport.TransportOracle`: tested on the candidates that hold
under gravity, best first, until one passes).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pallet_suite.masks.geometric import HeuristicMask
from pallet_suite.planners.base import Placement, Planner, PlanningState
from pallet_suite.planners.features import BoxScales, StepContext, cell_terms
from pallet_suite.planners.options import (Option, enumerate_options, filled_slots, give_up, ranked_cells,
                                           reachable_first)
from pallet_suite.planners.verify import decision_oracle, verify_candidates
from pallet_suite.scenario import Scenario


@dataclass(frozen=True)
class GreedyWeights:
    """Weights of the greedy score (see the module docstring)."""

    contact: float = 1.0
    top: float = 1.0
    gap: float = 2.0
    bottom_left: float = 0.3
    headroom: float = 1.0
    hard: float = 1.0
    soft_low: float = 1.0
    crush: float = 3.0


class GreedyPlanner(Planner):
    """Maximises the greedy score over every box, orientation and heuristic-feasible cell, checked by physics."""

    name = "greedy"

    def __init__(self, scenario: Scenario, seed: int = 0, weights: GreedyWeights = GreedyWeights(),
                 verify: int = 6, samples: int = 2) -> None:
        self.scenario, self.weights, self.verify, self.samples = scenario, weights, verify, samples
        self.mask = HeuristicMask()
        self.oracle = decision_oracle(scenario)
        self.scales = BoxScales.of(scenario.box_types)
        self.reset(seed)

    def reset(self, seed: int | None = None) -> None:
        self.rng = np.random.default_rng(seed)

    def plan(self, state: PlanningState) -> Placement:
        options = self.choices(state)
        ranked = self.rank(state, options)
        return self.check(state, ranked) if ranked else give_up(state)

    def choices(self, state: PlanningState) -> list[Option]:
        """The options the planner chooses among (all of them; ablations narrow this)."""
        return enumerate_options(state, self.mask)

    def rank(self, state: PlanningState, options: list[Option]) -> list[tuple[float, Option, int, int]]:
        """The best `verify` (score, option, x, y) the robot can reach, best first."""
        context = StepContext.of(state.pallet, self.scales)
        scores = [np.where(option.feasible, self.score(state, option, context), -np.inf) for option in options]
        best = reachable_first(state, ranked_cells(options, scores, descending=True), self.verify)
        index = {(option.slot, option.orientation): (option, score) for option, score in zip(options, scores)}
        ranked = []
        for placement in best:
            option, score = index[(placement.slot, placement.orientation)]
            ranked.append((float(score[placement.cell]), option, *placement.cell))
        return ranked

    def score(self, state: PlanningState, option: Option, context: StepContext) -> np.ndarray:
        """float[L, W] greedy score of each cell for this option (-inf where the footprint leaves the pallet)."""
        w = self.weights
        t = cell_terms(state.pallet, option.extent, option.drop, context)
        strength = self.scales.strength_of(option.box)
        soft_low = (1.0 - strength) * context.hard_left * np.where(t["floor"] > 0, 1.0, t["on_hard"])
        score = (w.contact * t["contact"] - w.top * t["top"] - w.gap * t["gap"] - w.bottom_left * t["corner"]
                 - w.headroom * t["headroom"] + w.hard * strength * (1 - t["top"]) - w.soft_low * soft_low
                 - w.crush * strength * t["on_soft"])
        return np.where(option.drop >= 0, score, -np.inf)

    def check(self, state: PlanningState, ranked: list[tuple[float, Option, int, int]]) -> Placement:
        """The first candidate that physics keeps well inside the thresholds (`verify_candidates`)."""
        return verify_candidates(self.oracle, state, [option.placement(x, y) for _, option, x, y in ranked],
                                 self.samples, self.rng)


class RandomSelectionPlanner(GreedyPlanner):
    """The paper's random-selection ablation: a uniformly random box, then the greedy orientation and cell."""

    name = "random-selection"

    def choices(self, state: PlanningState) -> list[Option]:
        slots = filled_slots(state)
        if not slots:
            return []
        slot = slots[int(self.rng.integers(len(slots)))]
        return [o for o in enumerate_options(state, self.mask) if state.buffer[o.slot] == state.buffer[slot]]


class RandomPlacementPlanner(GreedyPlanner):
    """The paper's random-placement ablation: the greedy box and orientation, a uniformly random feasible cell."""

    name = "random-placement"

    def plan(self, state: PlanningState) -> Placement:
        ranked = self.rank(state, self.choices(state))
        if not ranked:
            return give_up(state)
        option = ranked[0][1]
        cells = np.argwhere(option.feasible)
        x, y = cells[int(self.rng.integers(len(cells)))]
        return option.placement(x, y)
