"""`pallet replay DEMO.hdf5`: replay a recorded robosuite demo headless (states or actions)."""
from __future__ import annotations

import json

import click


@click.command()
@click.argument("demo", type=click.Path(dir_okay=False))
@click.option("--mode", type=click.Choice(["states", "actions"]), default="actions", show_default=True,
              help="Set the recorded states, or step the recorded actions and compare states.")
@click.option("--video", type=click.Path(dir_okay=False), default=None, help="Write an mp4 of the replay.")
@click.option("--json", "as_json", is_flag=True, help="Print the report as JSON.")
def replay(demo: str, mode: str, video: str | None, as_json: bool) -> None:
    """Replay DEMO.hdf5 (robosuite's demo layout, e.g. from `pallet deploy --record`) without a window."""
    from pallet_suite.arm.replay import replay_demo

    report = replay_demo(demo, mode=mode, video=video)
    if as_json:
        click.echo(json.dumps(report, indent=2))
        return
    for entry in report["demos"]:
        click.echo(f"{entry['demo']:12s} steps {entry['steps']:6d}  max state error {entry['max_state_error']:.3g}")
