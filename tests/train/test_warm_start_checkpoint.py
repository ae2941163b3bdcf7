"""`pallet train --warm-start CHECKPOINT`: a new run starts from a trained planner's policy, normaliser and mask;
a checkpoint that cannot serve the scenario, or holds the factorised policy, is refused before the run folder."""
import json
import shutil
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner

torch = pytest.importorskip("torch")

from pallet_suite.bundled import bundled_path  # noqa: E402
from pallet_suite.cli import main  # noqa: E402
from pallet_suite.scenario import load_scenario  # noqa: E402
from pallet_suite.train.run import RunConfig  # noqa: E402

TINY = ["--steps", "64", "--n-steps", "16", "--envs", "1", "--label-workers", "1", "--mask-samples", "16", "--json"]
PAPER = bundled_path("checkpoints", "paper")
REAL = bundled_path("checkpoints", "real")


def _tensors(path: Path) -> dict:
    return torch.load(path, weights_only=True)


def _same_tensors(a: dict, b: dict) -> bool:
    return set(a) == set(b) and all(torch.equal(a[k], b[k]) for k in a)


def _train_keeping_step_zero(monkeypatch, tmp_path: Path, args: list[str]) -> tuple:
    """Run `pallet train ARGS` in-process; copies of the checkpoints written at step 0 (the one a warm start
    writes before PPO) are kept in tmp_path/step0 (they are replaced by later ones in the run folder)."""
    from pallet_suite.train import run as run_module

    kept = tmp_path / "step0"
    original = run_module.TrainingRun.checkpoint

    def checkpoint(self):
        folder = original(self)
        if self.model.num_timesteps == 0:
            shutil.copytree(folder, kept, dirs_exist_ok=True)
            if (self.out / "mask.pt").is_file():  # the run folder's own mask (what `--mask learned` reads)
                shutil.copy(self.out / "mask.pt", kept / "run_mask.pt")
        return folder

    monkeypatch.setattr(run_module.TrainingRun, "checkpoint", checkpoint)
    result = CliRunner().invoke(main, ["train", *args])
    return result, kept


@pytest.fixture(scope="module")
def quick_from_paper(tmp_path_factory):
    tmp_path = tmp_path_factory.mktemp("warm")
    with pytest.MonkeyPatch.context() as monkeypatch:
        out = tmp_path / "run"
        result, kept = _train_keeping_step_zero(monkeypatch, tmp_path,
                                                ["--preset", "quick", "--warm-start", "paper", *TINY, "--out", str(out)])
    assert result.exit_code == 0, result.output
    return out, kept, result


def test_warm_start_json_names_the_paper_checkpoint(quick_from_paper):
    out, _, _ = quick_from_paper
    record = json.loads((out / "warm_start.json").read_text())
    assert Path(record["from"]).resolve() == PAPER.resolve()
    assert record["trained_on"] == "paper" and record["mask"] is True
    assert record["timesteps"] == json.loads((PAPER / "state.json").read_text())["timesteps"]
    config = json.loads((out / "config.json").read_text())
    assert config["warm_start"] == "checkpoint" and config["warm_from"] == "paper"  # a bundled one by its name
    assert config["scenario"]["name"] == "quick" and config["policy"] == "cells"
    paper_agent = RunConfig.from_dict(json.loads((PAPER / "config.json").read_text())).to_dict()["agent"]
    rollout = ("n_steps", "batch_size")  # the run's own rollout: --n-steps, and a batch that fits it
    assert {k: v for k, v in config["agent"].items() if k not in rollout} == \
        {k: v for k, v in paper_agent.items() if k not in rollout}  # the planner's network and PPO settings
    assert config["agent"]["n_steps"] == 16 and config["agent"]["batch_size"] == min(paper_agent["batch_size"], 16)


def test_the_step_zero_policy_is_the_paper_policy(quick_from_paper):
    out, kept, _ = quick_from_paper
    assert (kept / "policy.pt").is_file(), "no checkpoint at step 0"
    paper = _tensors(PAPER / "policy.pt")
    assert _same_tensors(_tensors(kept / "policy.pt"), paper)
    state = json.loads((kept / "state.json").read_text())
    assert state == {"timesteps": 0, "episodes": 0, "updates": 0}  # the run's own counters start afresh
    latest = json.loads((out / "latest.json").read_text())
    assert latest["timesteps"] == 64
    trained = _tensors(out / latest["checkpoint"] / "policy.pt")
    assert set(trained) == set(paper) and not _same_tensors(trained, paper)  # PPO went on from it


def test_the_run_mask_starts_from_the_paper_mask(quick_from_paper):
    _, kept, _ = quick_from_paper
    paper = _tensors(PAPER / "mask.pt")
    assert _same_tensors(_tensors(kept / "mask.pt"), paper)
    assert _same_tensors(_tensors(kept / "run_mask.pt"), paper)
    meta = json.loads((kept / "mask.json").read_text())
    network = json.loads((PAPER / "mask.json").read_text())["network"]
    assert {k: meta["network"].get(k) for k in network} == network  # the paper mask's network (newer keys: defaults)
    assert meta.get("updates", 0) == 0  # its schedule is this run's own
    # ... and so is its encoding: boxes read on this run's scales, as its policy reads them
    assert meta["encoding"]["scenario"]["name"] == "quick" and meta["encoding"]["grid"] == [12, 12, 10]
    assert not (kept / "dataset.npz").exists()  # and so is its dataset


def test_without_a_normaliser_the_run_starts_its_own(quick_from_paper):
    _, kept, _ = quick_from_paper
    assert not (PAPER / "normalizer.json").exists()
    stats = json.loads((kept / "normalizer.json").read_text())
    assert stats["mean"] == 0.0 and stats["var"] == 1.0 and stats["count"] < 1e-3


def test_warm_start_from_real_takes_its_normaliser(monkeypatch, tmp_path):
    out = tmp_path / "run"
    result, kept = _train_keeping_step_zero(monkeypatch, tmp_path, ["--preset", "real", "--warm-start", "real",
                                                                    *TINY, "--steps", "16", "--out", str(out)])
    assert result.exit_code == 0, result.output
    expected = json.loads((REAL / "normalizer.json").read_text())
    stats = json.loads((kept / "normalizer.json").read_text())
    assert stats == pytest.approx(expected)
    assert _same_tensors(_tensors(kept / "policy.pt"), _tensors(REAL / "policy.pt"))
    assert _same_tensors(_tensors(kept / "mask.pt"), _tensors(REAL / "mask.pt"))


def test_the_batch_fits_the_rollout(quick_from_paper):
    out, _, _ = quick_from_paper
    agent = json.loads((out / "config.json").read_text())["agent"]
    assert agent["batch_size"] <= agent["n_steps"] * 1  # --envs 1


# ---- refusals: before the run folder is made -----------------------------------------------------------------
def _refused(args: list[str], out: Path):
    result = CliRunner().invoke(main, ["train", *args, *TINY, "--out", str(out)])
    assert result.exit_code == 2, result.output
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert len(lines) == 1, result.output
    return lines[0]


def test_a_checkpoint_for_a_smaller_buffer_is_refused_before_the_folder(tmp_path):
    out = tmp_path / "run"
    line = _refused(["--preset", "paper", "--warm-start", "real"], out)
    assert "buffer 5" in line and "'real'" in line and "'paper'" in line
    assert not out.exists()
    out.mkdir()  # an empty folder given beforehand stays empty
    _refused(["--preset", "paper", "--warm-start", "real"], out)
    assert list(out.iterdir()) == []


def test_an_unknown_checkpoint_names_the_bundled_ones(tmp_path):
    out = tmp_path / "run"
    line = _refused(["--preset", "quick", "--warm-start", "nosuch"], out)
    assert "nosuch" in line and "paper" in line and "real" in line
    assert not out.exists()


def _scenario_file(tmp_path: Path, preset: str, **changes) -> Path:
    data = load_scenario(preset=preset).to_dict()
    data.update(changes)
    path = tmp_path / "scenario.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_a_bigger_grid_is_refused(tmp_path):
    pallet = {"length": 30, "width": 25, "max_height": 20, "resolution": 1}
    path = _scenario_file(tmp_path, "paper", name="wide", pallet=pallet)
    out = tmp_path / "run"
    line = _refused(["--scenario", str(path), "--warm-start", "paper"], out)
    assert "grid" in line and "30x25x20" in line and "buffer" not in line.split("has", 1)[1]
    assert not out.exists()


def test_other_orientations_are_refused(tmp_path):
    pallet = {"length": 12, "width": 12, "max_height": 10, "resolution": 1}
    path = _scenario_file(tmp_path, "quick", name="turned", pallet=pallet, buffer_size=1)
    out = tmp_path / "run"
    line = _refused(["--scenario", str(path), "--warm-start", "real"], out)
    assert "orientations" in line.split("has", 1)[1] and "buffer" not in line.split("has", 1)[1]
    assert not out.exists()


def test_a_factorised_policy_is_refused(tmp_path):
    source = tmp_path / "factorised"
    shutil.copytree(PAPER, source)
    config = json.loads((source / "config.json").read_text())
    config.update(policy="paper", warm_start="none")
    (source / "config.json").write_text(json.dumps(config))
    out = tmp_path / "run"
    line = _refused(["--preset", "quick", "--warm-start", str(source)], out)
    assert "factorised" in line and "per-cell" in line
    assert not out.exists()


def test_a_warm_start_needs_the_per_cell_policy(tmp_path):
    out = tmp_path / "run"
    line = _refused(["--preset", "quick", "--warm-start", "paper", "--policy", "paper"], out)
    assert "per-cell" in line and "CHECKPOINT" in line
    assert not out.exists()


def test_settings_the_checkpoint_fixes_are_refused(tmp_path):
    out = tmp_path / "run"
    for flag in (["--critic", "own"], ["--mask-net", "unet3d"], ["--warm-episodes", "5"]):
        line = _refused(["--preset", "quick", "--warm-start", "paper", *flag], out)
        assert flag[0] in line and "cannot apply" in line
        assert not out.exists()


def test_a_warm_started_run_resumes_with_or_without_naming_its_checkpoint_again(quick_from_paper):
    out, _, _ = quick_from_paper
    more = [arg if arg != "64" else "80" for arg in TINY]
    for again in ([], ["--warm-start", "paper"], ["--warm-start", str(PAPER)]):
        result = CliRunner().invoke(main, ["train", "--resume", "--out", str(out), *again, *more])
        assert result.exit_code == 0, (again, result.output)
    result = CliRunner().invoke(main, ["train", "--resume", "--out", str(out), "--warm-start", "real", *more])
    assert result.exit_code == 2 and "--warm-start real" in result.output and "'paper'" in result.output
