"""Shared options: --preset and --scenario follow `resolve_scenario`'s rule on every command."""
from __future__ import annotations

import click
import pytest
from click.testing import CliRunner

from pallet_suite.cli import main
from pallet_suite.commands.options import scenario_options
from pallet_suite.resources import asset

QUICK_FILE = str(asset("scenarios", "quick.yaml"))


@click.command()
@scenario_options(default="real")
def probe(scenario) -> None:
    click.echo(f"{scenario.name} {scenario.grid_shape}")


@pytest.mark.parametrize("argv, printed", [
    ([], "real (24, 24, 20)"),
    (["--preset", "quick"], "quick"),
    (["--preset", QUICK_FILE], "quick"),
    (["--scenario", QUICK_FILE], "quick"),
])
def test_one_of_preset_and_scenario_or_the_commands_default(argv, printed):
    result = CliRunner().invoke(probe, argv)
    assert result.exit_code == 0, result.output
    assert result.output.startswith(printed)


def test_preset_and_scenario_together_is_a_usage_error():
    result = CliRunner().invoke(main, ["eval", "--planner", "greedy", "--episodes", "1", "--preset", "quick",
                                       "--scenario", QUICK_FILE])
    assert result.exit_code == 2
    assert "give --preset or --scenario, not both" in result.output
