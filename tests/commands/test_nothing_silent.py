"""Cases that used to exit 0 with a wrong or empty answer: each is now an error, or does what it says."""
from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from pallet_suite.cli import main


def raw_episode(raw: Path, successful: bool) -> None:
    """One episode folder as robosuite's DataCollectionWrapper writes it."""
    folder = raw / f"ep_{int(successful)}"
    folder.mkdir(parents=True)
    (folder / "model.xml").write_text("<mujoco/>")
    np.savez(folder / "state_1.npz", env="Palletize", states=np.zeros((3, 4)), successful=successful,
             action_infos=np.array([{"actions": np.zeros(7)}, {"actions": np.zeros(7)}], dtype=object))


@pytest.mark.parametrize("successful", [False, True])
def test_a_recording_robosuite_does_not_keep_is_reported_and_cleaned_up(tmp_path, successful):
    from pallet_suite.arm.deploy import _gather_demo

    raw, record = tmp_path / "raw", tmp_path / "record"
    raw_episode(raw, successful)
    path, error = _gather_demo(str(raw), record, json.dumps({"robots": "UR5e"}))
    assert not raw.exists()  # the temporary raw recording is gone either way
    if successful:
        assert error is None and Path(path).is_file()
    else:
        assert path is None and "saved no demo" in error and not (record / "demo.hdf5").exists()


def fake_robosuite_deploy(summary: dict):
    def run(*args, **kwargs):
        print("Demonstration is unsuccessful and has NOT been saved")  # as robosuite's gatherer does
        return {"summary": summary, "episodes": [], "placements": []}

    return run


@pytest.mark.parametrize("as_json", [False, True])
def test_record_without_a_saved_demo_exits_1_and_json_stays_json(monkeypatch, tmp_path, as_json):
    monkeypatch.setattr("pallet_suite.commands.deploy.check_robot", lambda robot, verbose: None)
    monkeypatch.setattr("pallet_suite.arm.deploy.run_robosuite_deploy",
                        fake_robosuite_deploy({"demo": None, "demo_error": "robosuite saved no demo"}))
    args = ["deploy", "--target", "robosuite", "--preset", "quick", "--record", str(tmp_path / "rec")]
    result = CliRunner().invoke(main, args + (["--json"] if as_json else []))
    assert result.exit_code == 1
    assert result.stderr.strip().splitlines()[-1] == f"error: --record {tmp_path / 'rec'}: robosuite saved no demo"
    if as_json:
        assert json.loads(result.stdout)["summary"]["demo"] is None
        assert "Demonstration" in result.stderr


def test_resume_names_the_flag_it_refuses(tmp_path):
    from pallet_suite.train.agent import AgentConfig
    from pallet_suite.train.run import RunConfig
    from pallet_suite.scenario import load_scenario

    config = RunConfig(scenario=load_scenario(preset="quick").to_dict(), steps=8, envs=1, seed=0,
                       agent=AgentConfig.fine_tuning(32, 1))
    (tmp_path / "config.json").write_text(json.dumps(config.to_dict()))
    common = ["train", "--out", str(tmp_path), "--resume", "--steps", "16", "--preset", "quick"]
    result = CliRunner().invoke(main, common + ["--seed", "5", "--envs", "2", "--n-steps", "32"])
    assert result.exit_code == 2
    message = result.stderr.strip()
    assert "--seed 5 (the run has 0)" in message and "--envs 2 (the run has 1)" in message
    assert "--n-steps" not in message  # given, but equal to the run's value


def test_stdout_to_stderr_moves_what_c_code_and_python_print(capfd):
    import sys

    from pallet_suite.commands.streams import stdout_to_stderr

    with stdout_to_stderr():
        os.write(1, b"from C\n")
        print("from Python")
    sys.stdout.write("the report\n")
    sys.stdout.flush()
    out, err = capfd.readouterr()
    assert out == "the report\n" and "from C" in err and "from Python" in err


def test_every_train_flag_is_compared_on_resume():
    """A flag added to `pallet train` must say how --resume treats it (compared with the run's config, or applied)."""
    from pallet_suite.train.commands.resume import APPLIED, SCENARIO_PARAMS, SETTINGS
    from pallet_suite.train.commands.train import train

    assert {p.name for p in train.params} == set(SETTINGS) | set(SCENARIO_PARAMS) | set(APPLIED)


@pytest.mark.parametrize("chooser", [["--planner", "greedy"], ["--plan", "real_three"]])
def test_deploy_refuses_a_verify_it_cannot_honour(chooser):
    """`--verify K` given with a planner that does not take it is an error, as in `pallet eval` (it used to be
    dropped); deploy's own default of 6 still applies only to trained planners."""
    result = CliRunner().invoke(main, ["deploy", "--target", "robosuite", *chooser, "--verify", "3", "--episodes", "1"])
    assert result.exit_code == 2
    assert result.stderr.strip().splitlines()[-1].endswith(
        "--verify applies to a trained planner (--checkpoint); greedy verifies by design and --plan replays its placements")
