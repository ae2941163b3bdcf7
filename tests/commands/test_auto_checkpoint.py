"""Which bundled planner plans a scenario when the user names none (`pallet eval` with no planner, or
`--checkpoint auto`): the one trained on the scenario's catalog, else the general one where it serves."""
from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

from pallet_suite.cli import main
from pallet_suite.errors import CheckpointError
from pallet_suite.scenario import load_scenario, parse_scenario
from pallet_suite.train.planner import bundled_planner_for


@pytest.mark.parametrize("preset, expected", [("paper", "paper"), ("real", "real"), ("holdout_flat", "general"),
                                              ("holdout_cartons", "general_cell"), ("general", "general"),
                                              ("general_cell", "general_cell")])
def test_the_dedicated_planner_where_one_was_trained_on_the_catalog_else_general(preset, expected):
    assert bundled_planner_for(load_scenario(preset))[0] == expected


def test_a_copy_of_a_bundled_catalog_under_another_name_gets_its_dedicated_planner():
    data = {**load_scenario("paper").to_dict(), "name": "my_paper_copy"}
    assert bundled_planner_for(parse_scenario(data))[0] == "paper"
    data["buffer_size"] = 3  # same boxes, another cell: not the scenario the paper planner was trained on
    assert bundled_planner_for(parse_scenario(data))[0] == "general"


def test_a_scenario_no_bundled_planner_serves_is_refused_naming_what_differs():
    data = {**load_scenario("paper").to_dict(), "name": "tall",
            "pallet": {"length": 25, "width": 25, "max_height": 30, "resolution": 1}}
    with pytest.raises(CheckpointError, match="no bundled planner serves the scenario 'tall'.*25x25x30"):
        bundled_planner_for(parse_scenario(data))


def test_eval_without_a_planner_runs_the_bundled_one_and_says_which():
    result = CliRunner().invoke(main, ["eval", "--preset", "holdout_flat", "--episodes", "1", "--workers", "1",
                                       "--json"])
    assert result.exit_code == 0, result.output
    assert "planner: the bundled checkpoint 'general'" in result.stderr
    assert json.loads(result.stdout)["episodes"] == 1


def test_checkpoint_auto_with_a_planner_is_refused():
    result = CliRunner().invoke(main, ["eval", "--preset", "paper", "--checkpoint", "auto", "--planner", "greedy",
                                       "--episodes", "1"])
    assert result.exit_code == 2 and "not both" in result.output


def test_a_general_planner_trained_on_the_scenario_s_cell_is_chosen_over_one_that_only_serves_it():
    """Two general planners serve the real cell's catalogs (the paper cell's one as a larger grid, buffer and set of
    orientations); the one trained on that cell (grid, buffer, orientations and arm), or nearest to it, plans them."""
    from pallet_suite.train.planner import choose_planner

    paper_cell = load_scenario("general")
    real_cell = parse_scenario({**load_scenario("general").to_dict(), "name": "real_cell",
                                **{k: v for k, v in load_scenario("real").to_dict().items()
                                   if k in ("pallet", "buffer_size", "orientations", "arm")}})
    trained = {"general": paper_cell, "general_real": real_cell, "real": load_scenario("real")}
    assert choose_planner(trained, load_scenario("holdout_cartons"))[0] == "general_real"
    assert choose_planner(trained, load_scenario("real"))[0] == "real"
    assert choose_planner(trained, load_scenario("holdout_flat"))[0] == "general"
    no_arm = parse_scenario({k: v for k, v in load_scenario("holdout_cartons").to_dict().items() if k != "arm"})
    name, why = choose_planner(trained, no_arm)
    assert name == "general_real" and "on the nearest cell that serves it" in why  # all but the arm in common
    assert "on this scenario's cell" in choose_planner(trained, load_scenario("holdout_cartons"))[1]
    with pytest.raises(CheckpointError, match="no bundled planner was trained on the catalog"):
        choose_planner({"real": load_scenario("real")}, load_scenario("holdout_cartons"))
