"""`pallet train` / `pallet plot`: a tiny online-mask run on quick, resume after a kill, the figure."""
import csv
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from click.testing import CliRunner

from pallet_suite.cli import main

TINY = ["--preset", "quick", "--envs", "1", "--n-steps", "32", "--label-workers", "1", "--mask-samples", "16"]


def _rows(path: Path) -> list[dict]:
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


def test_resume_after_kill_loses_nothing_and_plot_draws(tmp_path):
    out = tmp_path / "run"
    command = [sys.executable, "-m", "pallet_suite.cli", "train", *TINY, "--steps", "640", "--out", str(out)]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while not (out / "latest.json").exists() or json.loads((out / "latest.json").read_text())["timesteps"] < 64:
            assert process.poll() is None and time.monotonic() < deadline
            time.sleep(0.2)
    finally:
        os.killpg(process.pid, signal.SIGKILL)
        process.wait()
    killed_at = json.loads((out / "latest.json").read_text())["timesteps"]
    assert killed_at < 640

    result = CliRunner().invoke(main, ["train", "--out", str(out), "--resume", "--steps", str(killed_at + 64),
                                       "--json", *TINY[:2]])
    assert result.exit_code == 0, result.output
    latest = json.loads((out / "latest.json").read_text())
    assert latest["timesteps"] == killed_at + 64
    folder = out / latest["checkpoint"]
    assert {"policy.pt", "policy_optimizer.pt", "normalizer.json", "mask.pt", "mask.json", "dataset.npz",
            "optimizer.pt", "state.json"} <= {p.name for p in folder.iterdir()}
    assert len(list(out.glob("ckpt-*"))) == 1
    updates = _rows(out / "updates.csv")
    steps = [int(r["timesteps"]) for r in updates]
    assert steps == sorted(set(steps)) and steps[-1] == killed_at + 64
    assert [int(r["update"]) for r in updates] == list(range(1, len(updates) + 1))
    ious = [float(r["mask_iou"]) for r in updates if math.isfinite(float(r["mask_iou"]))]
    assert ious and all(0.0 <= iou <= 1.0 for iou in ious)
    dataset = [int(r["dataset"]) for r in updates]
    assert dataset == sorted(dataset) and dataset[-1] > 0
    logged = _rows(out / "episodes.csv")
    episodes = [int(r["episode"]) for r in logged]
    assert episodes == list(range(1, len(episodes) + 1))
    assert json.loads((out / "config.json").read_text())["mask"] == "online"
    first = next(r for r in updates if int(r["timesteps"]) > killed_at)  # rolling figures carry on over the resume
    before = [r for r in logged if int(r["timesteps"]) <= int(first["timesteps"])][-100:]
    assert int(first["episodes"]) == len(before)
    assert math.isclose(float(first["utilization"]), sum(float(r["utilization"]) for r in before) / len(before),
                        rel_tol=1e-9)

    figure = tmp_path / "fig.png"
    result = CliRunner().invoke(main, ["plot", str(out), "--out", str(figure)])
    assert result.exit_code == 0 and figure.stat().st_size > 10_000


def test_refuses_to_overwrite_and_bad_inputs(tmp_path):
    out = tmp_path / "run"
    (out).mkdir()
    (out / "config.json").write_text("{}")
    runner = CliRunner()
    result = runner.invoke(main, ["train", *TINY, "--steps", "32", "--out", str(out)])
    assert result.exit_code == 2 and "--resume" in result.output
    result = runner.invoke(main, ["train", *TINY, "--steps", "32", "--out", str(tmp_path / "new"), "--resume"])
    assert result.exit_code == 2 and "nothing to resume" in result.output
    result = runner.invoke(main, ["plot", str(tmp_path / "new"), "--out", str(tmp_path / "f.png")])
    assert result.exit_code == 2


def test_resume_refuses_settings_it_does_not_know(tmp_path):
    out = tmp_path / "old"
    result = CliRunner().invoke(main, ["train", *TINY, "--steps", "1", "--out", str(out)])
    assert result.exit_code == 0, result.output
    config = json.loads((out / "config.json").read_text())
    config["online"]["warp_factor"] = 9
    (out / "config.json").write_text(json.dumps(config))
    result = CliRunner().invoke(main, ["train", "--out", str(out), "--resume", "--steps", "64"])
    assert result.exit_code == 2 and "warp_factor" in result.output


def test_warm_start_clones_greedy_then_ppo_continues(tmp_path):
    """A tiny warm start on quick: demonstrations written, the clone checkpointed at step 0, PPO after it."""
    out = tmp_path / "warm"
    result = CliRunner().invoke(main, ["train", *TINY, "--steps", "32", "--out", str(out), "--warm-start", "greedy",
                                       "--warm-episodes", "2", "--dagger-rounds", "1", "--json"])
    assert result.exit_code == 0, result.output
    figures = json.loads((out / "warm_start.json").read_text())
    assert figures["demonstrations"] > 10 and 0.0 <= figures["clone_match"] <= 1.0
    assert "dagger_utilization" in figures
    assert (out / "demonstrations.npz").stat().st_size > 1000
    assert json.loads((out / "latest.json").read_text())["timesteps"] == 32
    config = json.loads((out / "config.json").read_text())
    assert config["policy"] == "cells" and config["warm_start"] == "greedy"
    again = CliRunner().invoke(main, ["train", *TINY, "--steps", "32", "--out", str(tmp_path / "reuse"),
                                      "--warm-start", "greedy", "--dagger-rounds", "0", "--demonstrations",
                                      str(out / "demonstrations.npz")])
    assert again.exit_code == 0, again.output
    bad = CliRunner().invoke(main, ["train", *TINY, "--steps", "32", "--out", str(tmp_path / "bad"),
                                    "--warm-start", "greedy", "--policy", "paper"])
    assert bad.exit_code == 2 and "per-cell" in bad.output
