"""`pallet states OUT`: unlabelled random-play pallet states in one shard file, the input of `pallet label`."""
from __future__ import annotations

import click

from pallet_suite.commands.options import scenario_options


@click.command()
@click.argument("out", type=click.Path(dir_okay=False))
@scenario_options(default="paper")
@click.option("--states", "count", default=100, show_default=True, type=click.IntRange(1),
              help="How many states to write.")
@click.option("--seed", default=0, show_default=True, type=click.IntRange(0),
              help="Seed of the random play and of each state's noise seed.")
def states(out: str, scenario, count: int, seed: int) -> None:
    """Write unlabelled random-play pallet states, each with a box to place, to the shard file OUT (.npz).

    Random play stops each episode between a quarter and three quarters of the boxes; the box to
    place is one still in the buffer. Label the file with `pallet label OUT LABELS`.
    """
    from tqdm import tqdm

    from pallet_suite.commands.paths import output_file
    from pallet_suite.labelling.dataset import Record, write_shard
    from pallet_suite.labelling.states import iter_mid_episode_queries

    path = output_file(out, "OUT", (".npz",))
    queries = tqdm(iter_mid_episode_queries(scenario, count, seed), total=count, desc="random play", unit="state")
    write_shard(path, scenario, [Record(i, q) for i, q in enumerate(queries)])
    click.echo(f"wrote {count} states to {path}; label them with `pallet label {path} LABELS`")
