"""The planner interface shared by heuristic planners, the trained policy, the arm and the real cell."""
from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Callable

from pallet_suite.boxes import Box
from pallet_suite.pallet import PalletState


@dataclass(frozen=True)
class Placement:
    """One decision: which buffer slot, which orientation, which grid cell (minimum corner)."""

    slot: int
    orientation: int
    cell: tuple[int, int]


@dataclass(frozen=True)
class PlanningState:
    """What a planner sees: the pallet (grid and settled poses) and the buffer (None = empty slot).

    `reachable`, set by a deployment, says whether the robot can carry out a placement that fits
    (its arm clears the pile on the way, for instance); None means every placement that fits. A
    planner that ranks its options plays its best reachable one; the deployment still checks
    whatever it is given.
    """

    pallet: PalletState
    buffer: tuple[Box | None, ...]
    reachable: Callable[[Placement], bool] | None = field(default=None, compare=False)


class Planner(ABC):
    """Chooses a placement for the current state; `reset` starts a new episode with a seed."""

    name: str = "planner"

    def reset(self, seed: int | None = None) -> None:
        """Forget episode state and reseed any randomness."""

    @abstractmethod
    def plan(self, state: PlanningState) -> Placement:
        """The next placement; it need not be feasible (the env projects it, as in the paper)."""
