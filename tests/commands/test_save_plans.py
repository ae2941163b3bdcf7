"""`--save-plans DIR` on `pallet eval`: every pallet built becomes a plan file that rebuilds it, which
`pallet transport` tests (issue 21: the transport test on the piles an evaluation or deployment ended with)."""
from __future__ import annotations

import json

from click.testing import CliRunner

from pallet_suite.cli import main
from pallet_suite.plan import SCENARIO_FILE, load_plan
from pallet_suite.scenario import load_scenario
from pallet_suite.simulate import build_state

EVAL = ["eval", "--planner", "greedy", "--preset", "real", "--episodes", "2", "--seed", "100", "--workers", "1",
        "--json"]


def test_each_pallet_is_written_as_a_plan_that_rebuilds_it(tmp_path):
    folder = tmp_path / "plans"
    result = CliRunner().invoke(main, EVAL + ["--save-plans", str(folder)])
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    assert report["plans"] == [str(folder / "seed-100.json"), str(folder / "seed-101.json")]
    assert not (folder / SCENARIO_FILE).exists()  # the bundled preset as it ships is named, not copied
    utilisations = []
    for path in report["plans"]:
        scenario, steps = load_plan(path)
        assert scenario == load_scenario("real")
        utilisations.append(build_state(scenario, steps).utilization)
    # greedy on seeds 100 and 101 of real: one complete pallet (0.700) and one that ran out of cells
    assert abs(sum(utilisations) / 2 - report["space_utilization"]) < 1e-9
    assert max(utilisations) == 0.7 and min(utilisations) < 0.7
    tested = CliRunner().invoke(main, ["transport", report["plans"][0], "--k", "0.5", "--json"])
    assert tested.exit_code == 0, tested.output
    assert json.loads(tested.stdout)["boxes"] == len(load_plan(report["plans"][0])[1])


def test_a_changed_scenario_goes_beside_the_plans(tmp_path):
    folder = tmp_path / "plans"
    result = CliRunner().invoke(main, EVAL[:5] + ["--episodes", "1", "--seed", "100", "--workers", "1",
                                                  "--transport-k", "0.4", "--save-plans", str(folder)])
    assert result.exit_code == 0, result.output
    assert "wrote 1 plans to" in result.output
    scenario, _ = load_plan(folder / "seed-100.json")
    assert scenario.transport_k == 0.4 and scenario.boxes == load_scenario("real").boxes
    assert json.loads((folder / "seed-100.json").read_text())["scenario"] == SCENARIO_FILE


def test_an_earlier_runs_plan_is_never_overwritten(tmp_path, monkeypatch):
    folder = tmp_path / "plans"
    folder.mkdir()
    (folder / "seed-101.json").write_text("kept")

    def never(*args, **kwargs):
        raise AssertionError("episodes ran before the output folder was checked")

    monkeypatch.setattr("pallet_suite.evaluation.evaluate", never)
    result = CliRunner().invoke(main, EVAL + ["--save-plans", str(folder)])
    assert result.exit_code == 2
    assert "seed-101.json already exists" in result.output and "nothing is overwritten" in result.output
    assert (folder / "seed-101.json").read_text() == "kept" and not (folder / "seed-100.json").exists()


def test_another_runs_scenario_file_is_never_replaced(tmp_path):
    folder = tmp_path / "plans"
    first = CliRunner().invoke(main, EVAL[:5] + ["--episodes", "1", "--seed", "100", "--workers", "1",
                                                 "--transport-k", "0.4", "--save-plans", str(folder)])
    assert first.exit_code == 0, first.output
    kept = (folder / SCENARIO_FILE).read_bytes()
    other = CliRunner().invoke(main, EVAL[:5] + ["--episodes", "1", "--seed", "101", "--workers", "1",
                                                 "--transport-k", "0.3", "--save-plans", str(folder)])
    assert other.exit_code == 2 and "already exists with another scenario" in other.output
    assert (folder / SCENARIO_FILE).read_bytes() == kept and not (folder / "seed-101.json").exists()
    same = CliRunner().invoke(main, EVAL[:5] + ["--episodes", "1", "--seed", "101", "--workers", "1",
                                                "--transport-k", "0.4", "--save-plans", str(folder)])
    assert same.exit_code == 0 and load_plan(folder / "seed-101.json")[0].transport_k == 0.4


def test_plans_that_cannot_be_written_come_after_the_report_as_an_error(tmp_path, monkeypatch):
    def full_disk(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr("pallet_suite.plan.write_episode_plans", full_disk)
    result = CliRunner().invoke(main, EVAL + ["--save-plans", str(tmp_path / "plans")])
    assert result.exit_code == 1
    report = json.loads(result.stdout)
    assert report["episodes"] == 2 and "No space left on device" in report["plans_error"]
    assert "error: --save-plans" in result.stderr
