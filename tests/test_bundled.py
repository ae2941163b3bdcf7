"""Bundled assets by name: one resolver for --preset, --plan, --checkpoint, --calibration, and `pallet assets`."""
from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

from pallet_suite.bundled import KINDS, bundled_names, catalog, descriptions, resolve_asset
from pallet_suite.cli import main
from pallet_suite.commands.options import Bundled
from pallet_suite.errors import PalletError
from pallet_suite.resources import asset


def test_the_catalog_describes_every_bundled_asset_and_nothing_else():
    described = descriptions()
    for kind in KINDS:
        assert set(described[kind]) == set(bundled_names(kind)), kind
        assert all(text.strip() for text in described[kind].values()), kind


def test_names_are_the_files_and_folders_the_options_need():
    assert {"paper", "quick", "real"} <= set(bundled_names("scenarios"))
    assert {"example", "real_three"} <= set(bundled_names("plans"))
    assert {"general", "paper", "real"} <= set(bundled_names("checkpoints"))
    assert {"cell", "cell_nd402"} <= set(bundled_names("calibrations"))
    assert resolve_asset("plans", "example") == asset("plans", "example.json")
    assert resolve_asset("checkpoints", "real") == asset("checkpoints", "real")
    assert resolve_asset("calibrations", "cell_nd402") == asset("calibration", "cell_nd402.yaml")


def test_a_path_that_exists_wins_over_a_bundled_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "paper").write_text("name: mine\n")
    assert resolve_asset("scenarios", "paper").resolve() == (tmp_path / "paper").resolve()
    assert resolve_asset("scenarios", str(asset("scenarios", "quick.yaml"))) == asset("scenarios", "quick.yaml")


@pytest.mark.parametrize("value", ["mars", "../plans/example", "paper.yaml"])
def test_anything_else_names_the_bundled_ones(value, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(PalletError, match=r"neither a path nor a bundled scenario \(bundled: general, general_cell, "
                                          r"holdout_cartons, .*paper, quick, real"):
        resolve_asset("scenarios", value)


def test_the_option_type_gives_commands_a_path_string():
    assert Bundled("calibrations").convert("cell", None, None) == str(asset("calibration", "cell.yaml"))


def test_pallet_assets_lists_every_kind_with_descriptions():
    runner = CliRunner()
    listed = json.loads(runner.invoke(main, ["assets", "--json"]).output)
    assert listed == catalog() and set(listed) == set(KINDS)
    text = runner.invoke(main, ["assets"]).output
    for kind, entries in listed.items():
        assert f"{kind} ({KINDS[kind].used_by})" in text
        for entry in entries:
            assert f"  {entry['name']} " in text and entry["description"] in text


def test_commands_take_bundled_names(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # no assets/ folder here, as after a wheel install
    runner = CliRunner()
    simulated = runner.invoke(main, ["simulate", "hard_on_soft", "--json"])
    assert simulated.exit_code == 1 and json.loads(simulated.output)["first_unstable"] == 1
    evaluated = runner.invoke(main, ["eval", "--planner", "greedy", "--preset", "quick", "--episodes", "1",
                                     "--workers", "1", "--json"])
    assert evaluated.exit_code == 0 and json.loads(evaluated.output)["episodes"] == 1
