"""What the placement loop drives: a target that builds pallets, placement by placement.

Three targets implement it as thin adapters: the teleport env (boxes dropped by physics alone,
`pallet_suite.placement.teleport`), robosuite (an arm carries every box, `pallet_suite.arm.target`)
and the real cell over CAN (`pallet_suite.hardware.target`). A new target is one more adapter; the
loop (`pallet_suite.placement.loop`) owns the order of things, the end reasons and the summary, so
rows from different targets sit in one table.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

from pallet_suite.pallet import PalletState
from pallet_suite.planners.base import Placement, PlanningState

# Why an episode ended; the same words on every target.
END_REASONS = {
    "success": "every box placed and every placed box judged stable (with a transport test, the pile passes it)",
    "infeasible": "no feasible cell for the chosen box (the planner or the env's mask found none)",
    "unstable": "a placed box (or the pile under it) failed the stability verdict",
    "unreachable": "the arm cannot carry the placement out without touching the pile (refused before moving)",
    "collision": "an arm link, the tool or the carried box touched something while moving",
    "grasp": "the suction cup failed to hold or lost the box",
    "empty_slot": "the planner chose an empty buffer slot",
    "refused": "the cell could not trust an input (a tag, a pose, the plan) and refused before moving",
    "safe_stop": "a fault stopped the cell (drives quick-stopped, valve off; see the cell's status and read-back)",
    "truncated": "the step limit was reached",
    "transport_unsafe": "every box placed and stable, but the pile fails the scenario's transport test (EUMOS 40509)",
}


def arrival_order(seed: int, count: int) -> list[int]:
    """The order (indices into the scenario's boxes) in which the teleport env delivers `count` boxes after
    `reset(seed=seed)`: the arm targets use it too, so a seed means the same boxes on every target."""
    from gymnasium.utils.seeding import np_random

    return [int(i) for i in np_random(seed)[0].permutation(count)]


class TargetStop(Exception):
    """Raised by a target when the episode cannot go on before a placement is made (a safe stop, a tag that
    cannot be trusted); `end` is one of END_REASONS."""

    def __init__(self, end: str, detail: str) -> None:
        super().__init__(f"{end}: {detail}")
        self.end, self.detail = end, detail


@dataclass
class Step:
    """What one placement did on the target.

    `end` is None when the box was placed and the episode goes on (or ends by itself once the last
    box is down); otherwise one of END_REASONS. `teleport_stable` / `arm_stable` are the two
    verdicts a target with an arm compares (None where it has only one, or none was reached);
    `row` holds the target's own per-placement fields.
    """

    placed: bool
    end: str | None = None
    detail: str | None = None
    reward: float = 0.0
    teleport_stable: bool | None = None
    arm_stable: bool | None = None
    seconds: float | None = None
    row: dict = field(default_factory=dict)


class Target(ABC):
    """A place where pallets are built: the teleport env, robosuite, the real cell."""

    name: str = "target"
    # The teleport env moves a chosen cell that does not fit to the nearest feasible one and scores an
    # empty slot itself, as the paper's env does; on the other targets the loop refuses both first.
    projects: bool = False

    @abstractmethod
    def begin(self, seed: int) -> None:
        """Start a new pallet whose boxes arrive in the order `seed` draws (the same order on every target)."""

    @abstractmethod
    def state(self) -> PlanningState | None:
        """What the planner sees now (with the robot's reach where the target has one); None once every box
        is placed. May raise TargetStop."""

    @abstractmethod
    def carry_out(self, placement: Placement) -> Step:
        """Carry out and judge one placement; arm, pile and fault outcomes are reported, never raised."""

    @property
    @abstractmethod
    def pallet(self) -> PalletState:
        """The pallet as it stands (what the utilisation is measured on)."""

    def boxes_total(self) -> int:
        """How many boxes a complete pallet holds."""
        return len(self.pallet.scenario.boxes)

    def truncated(self) -> bool:
        """Whether the episode ran out of steps (only the teleport env has a step limit)."""
        return False

    def halted(self) -> bool:
        """Whether the operator stopped the whole run (Ctrl-C on the cell): no further pallets are started."""
        return False

    def finish(self, end: str) -> dict:
        """End the pallet (home the arm, close the cell, judge the built pile); extra episode fields. A target
        may change a "success" it cannot confirm: `{"end_reason": ...}` in the result overrides it."""
        return {}

    def close(self) -> dict:
        """Release the target (simulators, files); extra summary fields (a demo's path, a video's)."""
        return {}
