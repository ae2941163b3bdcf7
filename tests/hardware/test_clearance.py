"""The arm's links against the pile: a placement beside a tall stack that would bring the forearm onto it is refused."""
from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

from pallet_suite.boxes import Box
from pallet_suite.cli import main
from pallet_suite.hardware.motion.clearance import PileClearance
from pallet_suite.hardware.motion.plan import MotionPlanner, ToolPose
from pallet_suite.pallet import PalletState
from pallet_suite.physics.world import release_pose

CARTON = Box((12, 12, 8), 400, 3)


def _first_contact(calibration, real, pillar_height: int, pillar_cell=(0, 0), target_cell=(0, 12)):
    """The clearance verdict for lowering CARTON onto the floor at `target_cell` with one rigid
    12 x 12 x `pillar_height` pillar standing at `pillar_cell` (None: no pillar)."""
    motion = MotionPlanner(calibration)
    pallet = PalletState(real)
    if pillar_height:
        pillar = pallet.candidate(Box((12, 12, pillar_height), 300, 3), 0, *pillar_cell)
        pallet.add(pillar, release_pose(pallet, pillar))
    target = pallet.candidate(CARTON, 0, *target_cell)
    stack_top = float(pallet.heightmap.max()) * calibration.metres_per_cell
    waypoints = motion.pick_and_place(ToolPose(motion.home_pose.position, 0.0), target, stack_top, motion.home)
    return PileClearance(calibration).first_contact(pallet.placed, motion.home, waypoints)


@pytest.mark.parametrize("height,expected", [
    (0, None),
    (8, None),
    (14, "forearm_link would touch the box at cell (0, 0, 0) moving to 'place'"),
    (20, "forearm_link would touch the box at cell (0, 0, 0) moving to 'place'"),
])
def test_the_forearm_meets_a_stack_beside_a_near_floor_cell_from_14_inches(calibration, real, height, expected):
    assert _first_contact(calibration, real, height) == expected


def test_a_tall_stack_on_the_far_side_is_clear(calibration, real):
    """The same 20 in pillar, moved to the cell beyond the target (away from the robot), is never passed over."""
    assert _first_contact(calibration, real, 20, pillar_cell=(12, 0), target_cell=(0, 0)) is None


def test_the_dry_run_refuses_the_placement_before_moving_it(tmp_path):
    """A plan that builds a 14 in tower at (0, 0), then a carton on the floor beside it: the first two
    boxes are placed, the third is refused with the link and the box it would hit, exit code 1."""
    tower = {"preset": "real", "placements": [
        {"box": {"size": [12, 12, 8], "density": 400, "rigidity": 3}, "cell": [0, 0], "orientation": 0},
        {"box": {"size": [12, 12, 6], "density": 1200, "rigidity": 3}, "cell": [0, 0], "orientation": 0},
        {"box": {"size": [12, 12, 8], "density": 400, "rigidity": 3}, "cell": [0, 12], "orientation": 0}]}
    plan = tmp_path / "tower.json"
    plan.write_text(json.dumps(tower))
    result = CliRunner().invoke(main, ["deploy", "--target", "hardware", "--plan", str(plan), "--camera", "synthetic",
                                       "--dry-run", "--json"])
    assert result.exit_code == 1, result.output
    summary = json.loads(result.stdout)["summary"]
    assert (summary["status"], summary["boxes_placed"], summary["plan_executed"]) == ("refused", 2, 2)
    assert summary["stop_reason"] == ("box 2 at cell (0, 12, 0): the arm's forearm_link would touch the box at "
                                      "cell (0, 0, 8) moving to 'place'")
