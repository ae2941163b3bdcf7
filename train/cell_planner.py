"""The per-cell policy as a `Planner`, optionally with decision-time verification (`verify`).

Without verification the planner plays the policy's most likely allowed action: the learned
planner as trained, no simulation at run time. With `verify=K` the K most likely allowed actions
are physics-checked in order (`pallet_suite.planners.verify`, as greedy checks its candidates) and
the first that holds is played; this spends K x `samples` simulations per decision at most (and, when
the scenario names a transport test, one exact drop and one transport test per candidate that stands),
so it is reported apart from the pure learned planner. When the mask allows no cell at all (on `paper`,
judged by physics alone, that ended 2 of the 5 episodes verification otherwise loses), it also
rescues the decision: the policy's K most likely placements among the cells where the box merely fits are
checked the same way, and the planner gives up only if none of them holds (up to 2K x `samples`
simulations). A state that says what the robot can reach (`PlanningState.reachable`, set by every target whose
scenario names an arm) has the policy's 32 best placements filtered by it first, so the planner plays its best
placement the arm can carry out.
"""
from __future__ import annotations

import numpy as np
import torch

from pallet_suite.errors import PalletError
from pallet_suite.masks.base import MaskProvider
from pallet_suite.planners.base import Placement, Planner, PlanningState
from pallet_suite.planners.options import give_up, reachable_first
from pallet_suite.planners.verify import decision_oracle, first_holding, verify_candidates
from pallet_suite.scenario import Scenario
from pallet_suite.train.cell_obs import CellObserver
from pallet_suite.train.cell_policy import CellPolicy


REACHABLE_POOL = 32  # ranked placements the robot's reach may filter, best first


class CellPolicyPlanner(Planner):
    """A trained per-cell policy with its run's mask; `verify` > 0 adds the physics check of its best K."""

    name = "learned"  # what the CLI, pictures and docs call it: the learned planner

    def __init__(self, policy: CellPolicy, scenario: Scenario, mask: MaskProvider | None, verify: int = 0,
                 samples: int = 2, seed: int = 0, trained: Scenario | None = None) -> None:
        """`trained`: the scenario the policy was trained on, whose catalog sets the box scales it reads
        (default `scenario`)."""
        if verify < 0 or samples < 1:
            raise PalletError(f"verify must be >= 0 and samples >= 1, got {verify} and {samples}")
        self.policy, self.scenario, self.mask = policy.eval(), scenario, mask
        self.verify, self.samples = verify, samples
        self.observer = CellObserver(scenario, mask, trained)
        self.fits = CellObserver(scenario, None, trained)  # every cell where the box fits: the rescue's candidates
        self.oracle = decision_oracle(scenario)
        if verify:
            self.name = f"learned+verify{verify}"
        self.reset(seed)

    def reset(self, seed: int | None = None) -> None:
        self.rng = np.random.default_rng(seed)

    def ranked(self, state: PlanningState, count: int, observer: CellObserver | None = None) -> list[Placement]:
        """The policy's `count` most likely allowed placements, best first; empty when the mask (that of
        `observer`, default the planner's) allows none."""
        obs = (observer or self.observer).observe(state.pallet, state.buffer)
        allowed = int(obs["allowed"][obs["rows"] >= 0].sum())
        if not allowed:
            return []
        batch = {k: torch.as_tensor(v)[None] for k, v in obs.items()}
        with torch.no_grad():
            logits = self.policy.logits(batch)[0]
        top = torch.topk(logits, min(count, allowed)).indices
        actions = self.policy.from_flat(top).numpy()
        return [Placement(int(a[0]), self.scenario.orientations[int(a[1])], (int(a[2]), int(a[3]))) for a in actions]

    def plan(self, state: PlanningState) -> Placement:
        if not any(b is not None for b in state.buffer):
            raise PalletError("the buffer is empty: nothing to place")
        ranked = self._reachable(state, self.ranked(state, self._pool(state)))
        if not self.verify:
            return ranked[0] if ranked else give_up(state)  # the env ends the episode as infeasible, as in training
        if ranked:
            return verify_candidates(self.oracle, state, ranked, self.samples, self.rng)
        rescue = self._reachable(state, self.ranked(state, self._pool(state), self.fits))
        rescued = first_holding(self.oracle, state, rescue, self.samples, self.rng)
        return rescued if rescued is not None else give_up(state)

    def _pool(self, state: PlanningState) -> int:
        """How many ranked placements to draw: `verify` (at least one), or `REACHABLE_POOL` when the
        robot's reach must filter them first."""
        return max(1, self.verify) if state.reachable is None else max(REACHABLE_POOL, self.verify)

    def _reachable(self, state: PlanningState, ranked: list[Placement]) -> list[Placement]:
        """The first max(1, verify) placements of `ranked` that the robot can carry out."""
        return reachable_first(state, ranked, max(1, self.verify))
