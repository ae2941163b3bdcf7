"""The `pallet` command: a click group whose subcommands load lazily (robosuite and torch are slow to import).

Every PalletError (bad file, unknown preset, box too large, cell off the pallet, NaN, missing
checkpoint) becomes one line on stderr and exit code 2, never a traceback.
"""
from __future__ import annotations

import importlib
import logging
import sys

import click

from pallet_suite.errors import PalletError

# name -> "module:attribute" of a click command.
COMMANDS: dict[str, str] = {
    "simulate": "pallet_suite.commands.simulate:simulate",
    "mask": "pallet_suite.commands.mask:mask",
    "label": "pallet_suite.commands.label:label",
    "eval": "pallet_suite.commands.evaluate:evaluate",
    "demo": "pallet_suite.commands.demo:demo",
    "deploy": "pallet_suite.commands.deploy:deploy",
    "replay": "pallet_suite.commands.replay:replay",
    "bench": "pallet_suite.commands.bench:bench",
    "train": "train.commands.train:train",
    "plot": "train.commands.plot:plot",
    "mask-train": "train.commands.mask_train:mask_train",
}


class LazyGroup(click.Group):
    """Imports a subcommand's module only when that subcommand runs (or --help lists it)."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(COMMANDS)

    def get_command(self, ctx: click.Context, name: str) -> click.Command | None:
        if name not in COMMANDS:
            return None
        module, attribute = COMMANDS[name].split(":")
        return getattr(importlib.import_module(module), attribute)

    def invoke(self, ctx: click.Context):
        try:
            return super().invoke(ctx)
        except PalletError as exc:
            click.echo(f"error: {exc}", err=True)
            ctx.exit(2)


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="pallet_suite")
def main() -> None:
    """Physics-aware palletization: simulate plans, train and evaluate planners, deploy to arms."""
    logging.getLogger("robosuite_logs").setLevel(logging.ERROR)
    logging.getLogger("robosuite").setLevel(logging.ERROR)


if __name__ == "__main__":
    sys.exit(main())
