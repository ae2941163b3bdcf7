"""`pallet train --resume` applies a new --ray-address (where labels are computed, not what the run is) and says so."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from pallet_suite.errors import PalletError
from pallet_suite.scenario import load_scenario
from pallet_suite.train.agent import AgentConfig
from pallet_suite.train.commands.resume import refuse_changed_settings
from pallet_suite.train.commands.train import train
from pallet_suite.folder_lock import FolderLock, FolderLocked
from pallet_suite.train.online_mask import OnlineMaskConfig
from pallet_suite.train.run import RunConfig

OLD, NEW = "10.0.0.5:6379", "10.0.0.9:6379"


def run_folder(folder: Path, backend: str = "ray", address: str | None = OLD, mask: str = "online") -> Path:
    """A run folder whose config.json labels with `backend` at `address`."""
    config = RunConfig(scenario=load_scenario(preset="quick").to_dict(), steps=8, envs=1, mask=mask,
                       agent=AgentConfig.fine_tuning(128, 1),
                       online=OnlineMaskConfig(label_backend=backend, ray_address=address))
    (folder / "config.json").write_text(json.dumps(config.to_dict()))
    return folder


def resume(folder: Path, *flags: str) -> None:
    """What `pallet train --resume` checks before it opens the run, with `flags` on the command line."""
    ctx = train.make_context("train", ["--out", str(folder), "--resume", "--steps", "16", *flags])
    with ctx:
        refuse_changed_settings(ctx, folder, load_scenario(preset="quick").to_dict())


def saved_address(folder: Path) -> str | None:
    return json.loads((folder / "config.json").read_text())["online"]["ray_address"]


@pytest.fixture(autouse=True)
def no_ambient_ray(monkeypatch):
    monkeypatch.delenv("RAY_ADDRESS", raising=False)


def test_a_new_ray_address_is_applied_and_said(tmp_path, capsys):
    resume(run_folder(tmp_path), "--ray-address", NEW)
    assert saved_address(tmp_path) == NEW
    assert f"using Ray at {NEW} for the labels (the run had {OLD})" in capsys.readouterr().err
    resume(tmp_path, "--ray-address", NEW)
    assert capsys.readouterr().err.strip() == f"using Ray at {NEW} for the labels"


def test_ray_address_from_the_environment_applies_too(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("RAY_ADDRESS", NEW)
    resume(run_folder(tmp_path, address=None))
    assert saved_address(tmp_path) == NEW and "a private Ray instance" in capsys.readouterr().err


def test_without_the_flag_the_run_keeps_its_address(tmp_path, capsys):
    resume(run_folder(tmp_path))
    assert saved_address(tmp_path) == OLD and capsys.readouterr().err == ""


@pytest.mark.parametrize("backend, mask", [("pool", "online"), ("ray", "heuristic")])
def test_a_run_that_does_not_label_on_ray_refuses_the_flag_and_ignores_the_environment(tmp_path, monkeypatch,
                                                                                        backend, mask):
    run_folder(tmp_path, backend, None, mask)
    with pytest.raises(PalletError, match=f"--ray-address {NEW}: the run in .* does not label on Ray"):
        resume(tmp_path, "--ray-address", NEW)
    monkeypatch.setenv("RAY_ADDRESS", NEW)
    resume(tmp_path)
    assert saved_address(tmp_path) is None


def test_another_changed_flag_is_still_refused_and_nothing_is_applied(tmp_path):
    with pytest.raises(PalletError, match=r"refusing --seed 3 \(the run has 0\)"):
        resume(run_folder(tmp_path), "--ray-address", NEW, "--seed", "3")
    assert saved_address(tmp_path) == OLD


def test_a_run_still_training_is_not_touched(tmp_path):
    lock = FolderLock(run_folder(tmp_path), "trained").acquire()
    try:
        with pytest.raises(FolderLocked):
            resume(tmp_path, "--ray-address", NEW)
    finally:
        lock.release()
    assert saved_address(tmp_path) == OLD
