"""`pallet demo`: runs a trained planner with physics verification, prints metrics, writes the picture."""
import json

import pytest
from click.testing import CliRunner

from pallet_suite.cli import main
from pallet_suite.resources import asset
from pallet_suite.train.agent import AgentConfig
from pallet_suite.train.run import RunConfig, TrainingRun


def test_demo_with_a_run_folder_prints_metrics_and_draws(tmp_path, quick):
    out = tmp_path / "run"
    config = RunConfig(scenario=quick.to_dict(), steps=32, mask="online", envs=1,
                       agent=AgentConfig(n_steps=32, batch_size=32, n_epochs=1))
    TrainingRun.open(out, config, resume=False).train(progress=False)
    picture = tmp_path / "pallet.png"
    result = CliRunner().invoke(main, ["demo", "--preset", "quick", "--checkpoint", str(out), "--episodes", "2",
                                       "--out", str(picture), "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.output)
    assert report["episodes"] == 2 and len(report["episodes_detail"]) == 2
    assert 0.0 <= report["space_utilization"] <= quick.max_reachable_utilization + 1e-9
    assert report["greedy"]["episodes"] == 2  # greedy on the same seeds, side by side
    assert [d["seed"] for d in report["greedy_detail"]] == [d["seed"] for d in report["episodes_detail"]]
    assert picture.stat().st_size > 5_000


def test_a_scenario_no_bundled_planner_serves_is_one_clear_line(tmp_path):
    import yaml

    from pallet_suite.scenario import load_scenario

    tall = {**load_scenario("paper").to_dict(), "name": "tall",
            "pallet": {"length": 25, "width": 25, "max_height": 30, "resolution": 1}}
    (tmp_path / "tall.yaml").write_text(yaml.safe_dump(tall))
    result = CliRunner().invoke(main, ["demo", "--scenario", str(tmp_path / "tall.yaml")])
    assert result.exit_code == 2 and result.output.strip().count("\n") == 0
    assert "no bundled planner" in result.output and "'tall'" in result.output


@pytest.mark.parametrize("preset", ["general", "paper", "real"])
def test_bundled_checkpoints_exist_and_are_small(preset):
    folder = asset("checkpoints", preset)
    assert (folder / "policy.pt").is_file() and (folder / "config.json").is_file()
    assert not list(folder.glob("*.zip")) and not list(folder.glob("*.pkl"))  # nothing pickled ships
    assert sum(p.stat().st_size for p in folder.rglob("*") if p.is_file()) < 5_000_000


def test_bundled_real_planner_demo_runs(tmp_path):
    picture = tmp_path / "real.png"
    result = CliRunner().invoke(main, ["demo", "--preset", "real", "--episodes", "1", "--out", str(picture)])
    assert result.exit_code == 0, result.output
    assert "space_utilization" in result.output and "greedy" in result.output and picture.is_file()
    assert "\nlearned planner from " in "\n" + result.stdout  # the README's name, not the class's "policy"
