"""Replaying a plan file as a planner (`pallet deploy --plan`): checks before the run, the order, what is reported."""
from __future__ import annotations

import json

import pytest

from pallet_suite.boxes import Box
from pallet_suite.errors import PlanError
from pallet_suite.pallet import PalletState
from pallet_suite.plan import PlanStep
from pallet_suite.planners.base import PlanningState
from pallet_suite.planners.plan_replay import (PlanPlanner, arrival_order, load_checked_plan, plan_boxes,
                                               plan_outcome)
from pallet_suite.resources import asset

HARD8 = Box((12, 12, 8), 400, 3)
HARD6 = Box((12, 12, 6), 1200, 3)
SHIPPED = asset("plans") / "real_three.json"


def test_the_shipped_plan_loads_with_its_scenario():
    scenario, steps = load_checked_plan(SHIPPED)
    assert scenario.name == "real"
    assert [(s.box, s.cell) for s in steps] == [(HARD8, (0, 0)), (HARD8, (12, 0)), (HARD6, (0, 0))]


@pytest.mark.parametrize("placements,message", [
    ([], "the plan has no placements"),
    ([{"box": HARD8.to_dict(), "cell": [20, 0], "orientation": 0}], r"placements\[0\]: cell \(20, 0\) .* off the"),
    ([{"box": HARD8.to_dict(), "cell": [0, 0], "orientation": 0}] * 3, r"placements\[2\]: .* over the height limit"),
])
def test_a_plan_pallet_simulate_refuses_is_refused_before_the_run(placements, message, tmp_path):
    path = tmp_path / "plan.json"
    path.write_text(json.dumps({"preset": "real", "placements": placements}))
    with pytest.raises(PlanError, match=message):
        load_checked_plan(path)


def test_the_planner_replays_the_steps_in_order_from_the_slot_holding_each_box(real_scenario):
    planner = PlanPlanner([PlanStep(HARD8, (0, 0), 0), PlanStep(HARD6, (12, 0), 1)])
    pallet = PalletState(real_scenario)
    first = planner.plan(PlanningState(pallet, (HARD6, HARD8)))
    assert (first.slot, first.cell, first.orientation) == (1, (0, 0), 0)
    second = planner.plan(PlanningState(pallet, (HARD6, None)))
    assert (second.slot, second.cell, second.orientation) == (0, (12, 0), 1)
    with pytest.raises(PlanError, match="no placement left after its 2"):
        planner.plan(PlanningState(pallet, (HARD6, None)))
    planner.reset(7)
    assert planner.plan(PlanningState(pallet, (HARD8,))).cell == (0, 0)


def test_a_box_missing_from_the_buffer_is_named(real_scenario):
    planner = PlanPlanner([PlanStep(HARD8, (0, 0), 0)])
    with pytest.raises(PlanError, match=r"placements\[0\]: its box .*12.0, 12.0, 8.0.* is not on the buffer "
                                        r"\(buffer: \[\[12.0, 12.0, 6.0\], None\]\)"):
        planner.plan(PlanningState(PalletState(real_scenario), (HARD6, None)))


def test_the_run_scenario_holds_the_plan_boxes_and_they_arrive_in_plan_order(real_scenario):
    steps = [PlanStep(HARD8, (0, 0), 0), PlanStep(HARD6, (12, 0), 0), PlanStep(HARD8, (0, 0), 0)]
    scenario = plan_boxes(real_scenario, steps)
    assert scenario.catalog == ((HARD8, 2), (HARD6, 1))
    order = arrival_order(scenario.boxes, steps)
    assert [scenario.boxes[i] for i in order] == [s.box for s in steps] and sorted(order) == [0, 1, 2]
    with pytest.raises(PlanError, match=r"placements\[1\]: no box .* is left for it \(0 available\)"):
        arrival_order([HARD8, HARD8], steps)


def test_the_outcome_names_the_first_placement_not_executed():
    assert plan_outcome(3, 3, None) == {"plan_placements": 3, "plan_executed": 3, "plan_not_executed": None}
    missed = plan_outcome(3, 1, "refused: no IK solution")["plan_not_executed"]
    assert missed == "placements[1] of 3 and after were not executed: refused: no IK solution"


@pytest.fixture(scope="module")
def real_scenario():
    from pallet_suite.scenario import load_scenario

    return load_scenario(preset="real")
