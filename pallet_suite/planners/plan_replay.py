"""A plan file as a planner: `pallet deploy --plan FILE` replays the plan's placements in order.

The robosuite run and the real cell drive any Planner through their own loops; replaying a plan
through the same interface keeps one loop per target. The plan is checked as `pallet simulate`
checks it before anything moves, and the boxes are made to arrive in the plan's order (`arrival_order`),
so each placement finds its box on the buffer. What a run did not execute is stated by `plan_outcome`.
"""
from __future__ import annotations

from collections import Counter
from dataclasses import replace
from pathlib import Path
from typing import Sequence

from pallet_suite.boxes import Box
from pallet_suite.errors import PlanError
from pallet_suite.plan import PlanStep, load_plan
from pallet_suite.planners.base import Placement, Planner, PlanningState
from pallet_suite.scenario import Scenario


def load_checked_plan(path: str | Path) -> tuple[Scenario, list[PlanStep]]:
    """A plan file and its scenario; PlanError (one line) for a bad file or a placement `pallet simulate`
    refuses (off the pallet, over the height limit), checked on the grid without moving anything."""
    from pallet_suite.simulate import build_state

    scenario, steps = load_plan(path)
    if not steps:
        raise PlanError(f"{path}: the plan has no placements")
    build_state(scenario, steps, physics=False)
    return scenario, steps


def require_stable_plan(scenario: Scenario, steps: Sequence[PlanStep]) -> None:
    """PlanError (one line) when the stability oracle, with exact placements, sees the plan's pile fall:
    a real cell must not start building a pile that `pallet simulate` already knows collapses."""
    from pallet_suite.simulate import simulate_plan

    report = simulate_plan(scenario, list(steps))
    if not report.stable:
        verdict = report.steps[report.first_unstable]
        raise PlanError(f"placements[{report.first_unstable}] is unstable under physics ({verdict['reason']}); "
                        f"the cell will not build a pile that falls (see `pallet simulate`)")


class PlanPlanner(Planner):
    """Plays `steps` one per decision, choosing the buffer slot that holds the step's box."""

    name = "plan"

    def __init__(self, steps: Sequence[PlanStep]) -> None:
        self.steps = tuple(steps)
        self.next = 0

    def reset(self, seed: int | None = None) -> None:
        """Start again at the plan's first placement (the seed is unused: a plan has no randomness)."""
        self.next = 0

    def plan(self, state: PlanningState) -> Placement:
        """The next placement of the plan; PlanError when the plan is done or its box is not on the buffer."""
        if self.next >= len(self.steps):
            raise PlanError(f"the plan has no placement left after its {len(self.steps)}")
        step = self.steps[self.next]
        slot = next((i for i, box in enumerate(state.buffer) if box == step.box), None)
        if slot is None:
            seen = [None if box is None else list(box.size) for box in state.buffer]
            raise PlanError(f"placements[{self.next}]: its box {step.box.to_dict()} is not on the buffer "
                            f"(buffer: {seen})")
        self.next += 1
        return Placement(slot, step.orientation, step.cell)


def plan_boxes(scenario: Scenario, steps: Sequence[PlanStep]) -> Scenario:
    """`scenario` holding exactly the plan's boxes (types in order of first use, with their counts; a plan from an
    episode of a drawn catalog is that catalog, so no draw is left)."""
    counts = Counter(step.box for step in steps)
    types = list(dict.fromkeys(step.box for step in steps))
    return replace(scenario, catalog=tuple((box, counts[box]) for box in types), catalog_draw=None)


def arrival_order(boxes: Sequence[Box], steps: Sequence[PlanStep]) -> list[int]:
    """Indices into `boxes` (one entry per physical box) that deliver the plan's boxes in the plan's order;
    PlanError when `boxes` lacks one."""
    free = list(range(len(boxes)))
    order = []
    for index, step in enumerate(steps):
        match = next((i for i in free if boxes[i] == step.box), None)
        if match is None:
            raise PlanError(f"placements[{index}]: no box {step.box.to_dict()} is left for it "
                            f"({sum(b == step.box for b in boxes)} available)")
        free.remove(match)
        order.append(match)
    return order


def plan_outcome(total: int, executed: int, reason: str | None) -> dict:
    """Report fields of a plan run: how many of its `total` placements were executed and, when not all
    were, which placement stopped it and why (`reason`)."""
    missed = None
    if executed < total:
        missed = f"placements[{executed}] of {total} and after were not executed: {reason}"
    return {"plan_placements": total, "plan_executed": executed, "plan_not_executed": missed}
