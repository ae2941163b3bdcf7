"""`pallet deploy --target robosuite --plan FILE`: the arm replays a plan file, and says what it did not execute."""
from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

from pallet_suite.boxes import Box
from pallet_suite.cli import main
from pallet_suite.errors import PalletError
from pallet_suite.plan import load_plan

robosuite = pytest.importorskip("robosuite")

SHIPPED_PLAN = "assets/plans/real_three.json"  # two 12x12x8 cartons on the floor, a 12x12x6 on the first
HARD8, HARD6 = Box((12, 12, 8), 400, 3), Box((12, 12, 6), 1200, 3)


def test_the_arm_replays_the_shipped_plan_in_order(tmp_path):
    folder = tmp_path / "built"
    result = CliRunner().invoke(main, ["deploy", "--target", "robosuite", "--plan", SHIPPED_PLAN, "--json",
                                       "--save-plans", str(folder)])
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    summary, rows = report["summary"], report["placements"]
    assert (summary["plan_placements"], summary["plan_executed"], summary["plan_not_executed"]) == (3, 3, None)
    assert [(r["cell"], Box.from_dict(r["box"])) for r in rows] == [([0, 0], HARD8), ([12, 0], HARD8),
                                                                    ([0, 0], HARD6)]
    assert all(r["arm"]["ok"] and r["arm_verdict"]["stable"] for r in rows)
    assert all(r["arm"]["steps"] < 200 for r in rows)  # the default joint executor's timed path (OSC: ~400)
    assert report["episodes"][0]["end_reason"] == "success"
    # the pile the arm built, written as a plan: the shipped plan's placements, in its scenario of three boxes
    assert report["plans"] == [str(folder / "seed-0.json")]
    built_scenario, built = load_plan(report["plans"][0])
    shipped_scenario, shipped = load_plan(SHIPPED_PLAN)
    assert built == shipped and list(built_scenario.boxes) == [HARD8, HARD8, HARD6]


def test_an_unexecuted_placement_is_reported_and_exits_1(monkeypatch):
    seen = {}

    def fake(scenario, planner, **kwargs):
        seen.update(boxes=scenario.boxes, order=kwargs["arrival_order"], steps=planner.steps)
        summary = {"plan_placements": 3, "plan_executed": 1,
                   "plan_not_executed": "placements[1] of 3 and after were not executed: episode 0: unstable"}
        return {"summary": summary, "episodes": [], "placements": []}

    monkeypatch.setattr("pallet_suite.arm.deploy.run_robosuite_deploy", fake)
    result = CliRunner().invoke(main, ["deploy", "--target", "robosuite", "--plan", SHIPPED_PLAN])
    assert result.exit_code == 1
    assert result.stderr.strip().splitlines()[-1] == (
        f"error: --plan {SHIPPED_PLAN}: placements[1] of 3 and after were not executed: episode 0: unstable")
    # The arm's cell holds the plan's boxes only, and they arrive in the plan's order.
    assert sorted(seen["boxes"], key=str) == sorted([HARD8, HARD8, HARD6], key=str)
    assert [seen["boxes"][i] for i in seen["order"]] == [s.box for s in seen["steps"]]


def test_an_arrival_order_that_is_not_a_permutation_is_refused():
    with pytest.raises(PalletError, match="arrival_order must name each of the 9 boxes once"):
        robosuite.make("Palletize", robots="UR5e", preset="real", arrival_order=[0, 0, 1])


def _deploy_plan(folder, preset: str, placements: list[tuple[Box, list[int]]]) -> tuple[dict, str]:
    """(report, stderr) of `pallet deploy --target robosuite --plan` on a plan of `placements` (box, cell; no turn)
    on `preset`, written to `folder`; the command must exit 0."""
    plan = folder / "plan.json"
    plan.write_text(json.dumps({"preset": preset, "placements": [
        {"box": box.to_dict(), "cell": cell, "orientation": 0} for box, cell in placements]}))
    result = CliRunner().invoke(main, ["deploy", "--target", "robosuite", "--plan", str(plan), "--json"])
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout), result.stderr


def test_a_low_carton_at_the_pallet_edge_beside_the_infeed_lands_flat(tmp_path):
    """With a 16-in carton in the plan, the infeed table was once sized for any yaw and reached over the
    pallet's far edge 10 cm above its top: a 5-in carton put down at (0, 12) came to rest on it, tilted."""
    wide, low = Box((16, 12, 6), 500, 3), Box((12, 12, 5), 180, 0.5)
    rows = _deploy_plan(tmp_path, "holdout_cartons", [(wide, [8, 0]), (low, [0, 12])])[0]["placements"]
    assert [r["cell"] for r in rows] == [[8, 0], [0, 12]]
    assert all(r["arm"]["ok"] and r["arm_verdict"]["stable"] for r in rows)
    assert rows[1]["arm_verdict"]["tilt_deg"] < 1.0 and abs(rows[1]["pose_error"]["z"]) < 0.1


def test_a_box_too_heavy_for_the_arm_s_motors_is_reported_beside_one_it_carries(tmp_path):
    """A 28 kg carton at the pallet's far corner needs far more than the UR5e's 150 N m at the shoulder just to
    be held there (the real catalog's 17 kg one there: 1.04x); a 1.4 kg one about a third of it. robosuite
    carries both (the box's share is applied beside the motors), so the report and a warning line say which
    one a real arm could not."""
    heavy, light = Box((12, 12, 8), 1500, 3), Box((12, 12, 4), 150, 0.6)
    report, stderr = _deploy_plan(tmp_path, "real", [(heavy, [12, 12]), (light, [0, 0])])
    heavy_arm, light_arm = (row["arm"] for row in report["placements"])
    assert heavy_arm["peak_torque_ratio"] > 1.2 and 0.5 > light_arm["peak_torque_ratio"] > 0.1
    assert heavy_arm["peak_torque_joint"] == "robot0_shoulder_lift_joint"
    summary = report["summary"]
    assert (summary["torque_over_limit"], summary["peak_torque_ratio"]) == (1, heavy_arm["peak_torque_ratio"])
    assert "warning: 1 of 2 placements needed more torque than the UR5e's motors give" in stderr


def test_torque_summary_counts_placements_over_the_limit_and_names_the_worst():
    from pallet_suite.arm.deploy import torque_summary, torque_warning

    rows = [{"arm": {"peak_torque_ratio": r, "peak_torque_joint": j}} for r, j in ((0.4, "a"), (1.2, "b"), (0.9, "c"))]
    summary = torque_summary(rows)
    assert summary == {"torque_over_limit": 1, "peak_torque_ratio": 1.2, "peak_torque_joint": "b"}
    assert torque_warning({**summary, "placements": 3, "robot": "UR5e"}).startswith("warning: 1 of 3 placements")
    assert torque_warning({**torque_summary(rows[:1]), "placements": 1, "robot": "UR5e"}) is None
    assert torque_summary([]) == {"torque_over_limit": 0, "peak_torque_ratio": None, "peak_torque_joint": None}
