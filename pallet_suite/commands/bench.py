"""`pallet bench NAME`: the project's benchmarks, medians over repeated runs, as JSON or a table."""
from __future__ import annotations

import importlib
import json

import click

# name -> "module:function"; each function takes (repeats, seed) and returns (metrics, config).
BENCHES: dict[str, str] = {
    "physics": "pallet_suite.benchmarks.physics:run",
    "env": "pallet_suite.benchmarks.env:run",
    "labels": "pallet_suite.benchmarks.labels:run",
    "mask": "pallet_suite.benchmarks.mask:run",
    "train": "pallet_suite.train.bench:run",
    "robosuite": "pallet_suite.benchmarks.robosuite:run",
    "hardware": "pallet_suite.hardware.bench:run",
}


@click.command()
@click.argument("name", type=click.Choice(sorted(BENCHES)))
@click.option("--repeats", default=None, type=click.IntRange(1), help="Repetitions per figure (bench default if unset).")
@click.option("--seed", default=0, show_default=True, type=click.IntRange(0))
@click.option("--json", "as_json", is_flag=True, help="Print {bench, metrics, config} as JSON.")
def bench(name: str, repeats: int | None, seed: int, as_json: bool) -> None:
    """Run benchmark NAME and report its metrics (medians; one core unless the config says otherwise)."""
    from pallet_suite.commands.streams import stdout_to_stderr

    module, function = BENCHES[name].split(":")
    with stdout_to_stderr(as_json):  # robosuite and MuJoCo print: --json keeps stdout for the report
        metrics, config = getattr(importlib.import_module(module), function)(repeats=repeats, seed=seed)
    if as_json:
        click.echo(json.dumps({"bench": name, "metrics": metrics, "config": config}, indent=2))
        return
    click.echo(f"bench {name}")
    for key, value in metrics.items():
        click.echo(f"  {key:40s} {value:.4g}" if isinstance(value, float) else f"  {key:40s} {value}")
    click.echo(f"  config: {json.dumps(config)}")
