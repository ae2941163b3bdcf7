"""Click options shared by subcommands: scenario selection, planner selection, and bundled assets by name."""
from __future__ import annotations

import functools
import math
from pathlib import Path
from typing import Callable

import click

from pallet_suite.bundled import KINDS, resolve_asset
from pallet_suite.errors import PalletError
from pallet_suite.scenario import DEFAULT_PRESET, Scenario, resolve_scenario


class Bundled(click.ParamType):
    """An option's value that is a path or a bundled asset's name (see `pallet_suite.bundled`): the path, as str.

    A name that is neither is a usage error naming the bundled ones (one line, exit code 2).
    """

    def __init__(self, kind: str, keywords: tuple[str, ...] = ()) -> None:
        self.kind, self.keywords = kind, keywords  # keywords: values that stand for themselves (`auto`)
        self.name = KINDS[kind].noun

    def get_metavar(self, param: click.Parameter, ctx: click.Context | None = None) -> str:
        return "NAME|PATH"

    def convert(self, value: object, param: click.Parameter | None, ctx: click.Context | None) -> str:
        if not str(value).strip():
            self.fail(f"an empty {self.name} name (give a bundled name or a path)", param, ctx)
        if str(value) in self.keywords and not Path(str(value)).exists():  # a path that exists still wins
            return str(value)
        try:
            return str(resolve_asset(self.kind, str(value)))
        except PalletError as exc:
            self.fail(str(exc), param, ctx)


class FiniteRange(click.FloatRange):
    """click's FloatRange that also refuses NaN and infinity (FloatRange lets NaN through: it fails no comparison)."""

    name = "finite float range"

    def convert(self, value: object, param: click.Parameter | None, ctx: click.Context | None) -> float:
        number = super().convert(value, param, ctx)
        if not math.isfinite(number):
            self.fail(f"{value!r} is not a finite number", param, ctx)
        return number


def scenario_options(default: str = DEFAULT_PRESET) -> Callable:
    """Adds --preset NAME|PATH and --scenario FILE (not both: `resolve_scenario`'s rule, a usage error here);
    the command receives `scenario: Scenario`."""

    def decorate(func: Callable) -> Callable:
        @click.option("--preset", type=Bundled("scenarios"), default=None,
                      help=f"Bundled scenario by name (`pallet assets` lists them; default {default}) or a scenario "
                           "YAML file.")
        @click.option("--scenario", "scenario_file", type=click.Path(dir_okay=False), default=None,
                      help="Scenario YAML file (instead of --preset; not both).")
        @functools.wraps(func)
        def wrapper(*args, preset: str | None, scenario_file: str | None, **kwargs):
            if preset is not None and scenario_file is not None:
                raise click.UsageError("give --preset or --scenario, not both")
            return func(*args, scenario=resolve_scenario(preset, scenario_file, default), **kwargs)

        return wrapper

    return decorate


def execution_noise_option(func: Callable) -> Callable:
    """Adds --execution-noise / --exact-execution; goes under `scenario_options` and adjusts its scenario.

    Neither flag: the scenario file decides (exact on `paper` and `quick`, a real cell's error on
    `real`). --execution-noise without a setting in the file uses the file's labelling noise.
    """

    @click.option("--execution-noise/--exact-execution", "execution_noise", default=None,
                  help="Executed placements with placement noise, or exactly (default: as the scenario says).")
    @functools.wraps(func)
    def wrapper(*args, scenario: Scenario, execution_noise: bool | None, **kwargs):
        return func(*args, scenario=scenario.with_execution_noise(execution_noise), **kwargs)

    return wrapper


AUTO = "auto"  # --checkpoint auto: the bundled planner for the scenario


def planner_options(func: Callable) -> Callable:
    """Adds --planner NAME and --checkpoint NAME|DIR (exclusive); see `resolve_planner`."""
    func = click.option("--checkpoint", type=Bundled("checkpoints", (AUTO,)), default=None,
                        help="Trained planner: a checkpoint folder, a bundled one by name (`pallet assets`), or auto: "
                             "the bundled one trained on the scenario's catalog, else the general one trained on "
                             "the cell nearest the scenario's. A per-cell planner takes any boxes on any grid, buffer "
                             "and orientations within those it was trained on: general up to 25x25x20 cells, buffer "
                             "5, all orientations (any catalog); general_cell up to 24x24x20 cells, buffer 1, about "
                             "z only (any catalog; trained on the real cell with its arm); paper up to 25x25x20 "
                             "cells, buffer 5, all orientations; real up to 24x24x20 cells, buffer 1, about z "
                             "only.")(func)
    return click.option("--planner", "planner_name", default=None,
                        help="Planner without learning: random, dbl, heightmap-min, greedy, ...")(func)


def verify_option(default: int) -> Callable:
    """Adds --verify K: physics-check a trained planner's K most likely actions at decision time."""
    return click.option("--verify", default=default, show_default=True, type=click.IntRange(0),
                        help="Trained planners: physics-check the K most likely actions at each decision and "
                             "play the first that holds (0: the learned planner alone, no simulation).")


save_plans_option = click.option(
    "--save-plans", "save_plans", type=click.Path(file_okay=False), default=None, metavar="DIR",
    help="Write each pallet built as a plan file DIR/seed-S.json (the boxes, cells and orientations it ended "
         "with, and DIR/scenario.yaml unless the scenario is a bundled one as it ships), for `pallet transport`, "
         "`pallet simulate` or `pallet deploy --plan`; files already there are never overwritten.")


def checked_plan_folder(folder: str | None, scenario: Scenario, seed: int, episodes: int) -> Path | None:
    """The --save-plans folder once it can take this run's plans on `scenario` (seeds `seed` .. `seed + episodes
    - 1`); PalletError (before any work) if it cannot be written or a plan would overwrite a file."""
    from pallet_suite.commands.paths import output_folder
    from pallet_suite.plan import check_new_plans

    path = output_folder(folder, "--save-plans")
    if path is not None:
        check_new_plans(path, scenario, range(seed, seed + episodes))
    return path


def saved_plans_line(plans: list[str], folder: Path) -> str:
    """The report's line on the plans --save-plans wrote."""
    return f"wrote {len(plans)} plans to {folder} (`pallet transport {plans[0]}` tests the first)"


def auto_checkpoint(scenario: Scenario) -> str:
    """The folder of the bundled learned planner for `scenario` (`bundled_planner_for`'s rule), said on stderr."""
    from pallet_suite.bundled import bundled_path
    from pallet_suite.train.planner import bundled_planner_for

    name, why = bundled_planner_for(scenario)
    click.echo(f"planner: the bundled checkpoint '{name}' ({why})", err=True)
    return str(bundled_path("checkpoints", name))


def resolve_planner(scenario: Scenario, planner_name: str | None, checkpoint: str | None, seed: int = 0,
                    default: str = "greedy", verify: int = 0):
    """A Planner from --planner or --checkpoint (not both; --checkpoint's `Bundled` type found the folder)."""
    from pallet_suite.commands.inputs import reading

    if planner_name and checkpoint:
        raise PalletError("give --planner or --checkpoint, not both")
    if checkpoint == AUTO:
        checkpoint = auto_checkpoint(scenario)
    if checkpoint:
        from pallet_suite.train.planner import PolicyPlanner

        with reading(checkpoint, "planner checkpoint"):
            return PolicyPlanner.load(checkpoint, scenario=scenario, seed=seed, verify=verify)
    from pallet_suite.planners.registry import make_planner

    return make_planner(planner_name or default, scenario, seed=seed)
