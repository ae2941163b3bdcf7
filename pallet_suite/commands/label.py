"""`pallet label IN OUT`: label recorded states with physics into a resumable shard folder."""
from __future__ import annotations

import click


@click.command()
@click.argument("source", metavar="IN", type=click.Path())
@click.argument("out", metavar="OUT", type=click.Path(file_okay=False))
@click.option("--workers", default=1, show_default=True, type=click.IntRange(1), help="Parallel labelling workers.")
@click.option("--label-backend", type=click.Choice(["pool", "ray"]), default="pool", show_default=True,
              help="Process pool on this machine, or Ray (extra [ray]).")
@click.option("--ray-address", default=None, envvar="RAY_ADDRESS", show_envvar=True,
              help="Join this Ray cluster (e.g. 10.0.0.5:6379) instead of starting a private instance; an address "
                   "that does not answer within 5 s is refused (exit 2).")
@click.option("--seed", default=None, type=click.IntRange(0),
              help="Relabel with noise seeds drawn from this seed (default: the seeds recorded with the states).")
@click.option("--draws", default=1, show_default=True, type=click.IntRange(1), help="Noise draws per simulated cell.")
@click.option("--rule", type=click.Choice(["all", "majority"]), default="all", show_default=True,
              help="Stable if all draws, or a majority, are stable.")
@click.option("--all-physics", is_flag=True,
              help="Simulate every cell past the floor and support shortcuts: no crush or stand statics (the "
                   "labels' reference; `pallet label-audit` measures those shortcuts).")
@click.option("--shard-size", default=64, show_default=True, type=click.IntRange(1), help="Records per output shard.")
def label(source: str, out: str, workers: int, label_backend: str, ray_address: str | None, seed: int | None,
          draws: int, rule: str, all_physics: bool, shard_size: int) -> None:
    """Label every state of IN (a shard file or folder) with full maps and append them to OUT.

    Shards land atomically; rerun the same command after an interruption and it labels only the
    records OUT does not hold yet (and removes the temporary files the interrupted run left). OUT
    has one writer at a time: a second `pallet label` into it is refused naming the first one's pid. With --label-backend ray and a cluster address, the --workers
    labelling actors run wherever the cluster has free CPUs.
    """
    import dataclasses

    import numpy as np
    from tqdm import tqdm

    from pallet_suite.commands.inputs import reading
    from pallet_suite.labelling.dataset import ShardWriter, read_records
    from pallet_suite.labelling.farm import LabelFarm
    from pallet_suite.labelling.labeller import LabelConfig

    with reading(source, "label shard"):
        scenario, records = read_records(source)
    records = [dataclasses.replace(r, labelled=None) for r in records]  # full maps, whatever was requested
    if seed is not None:
        seeds = np.random.default_rng(seed).integers(2 ** 31, size=len(records))
        records = [dataclasses.replace(r, query=dataclasses.replace(r.query, seed=int(s)))
                   for r, s in zip(records, seeds)]
    by_index = {r.index: r for r in records}
    config = LabelConfig(draws, rule, crush_statics=not all_physics, stand_statics=not all_physics)
    farm = LabelFarm(scenario, workers, label_backend, config, address=ray_address)  # checks it
    with reading(out, "label shard folder"):
        writer = ShardWriter(out, scenario, shard_size)  # claims OUT: one labeller at a time, no links followed
    if writer.claim.note():
        click.echo(writer.claim.note(), err=True)
    with writer:
        todo = [r for r in records if r.index not in writer.done]
        skipped = len(records) - len(todo)
        sims = 0
        with farm, tqdm(total=len(todo), desc="labelling", unit="map") as bar:
            for item in farm.imap(todo) if todo else ():
                writer.append(dataclasses.replace(by_index[item.index], label=item.label))
                sims += item.sims
                bar.update()
                bar.set_postfix(sims=sims)
    click.echo(f"labelled {len(todo)} maps ({sims} simulations), {skipped} already in {out}")
