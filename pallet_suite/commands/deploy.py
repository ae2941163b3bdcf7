"""`pallet deploy`: run a planner with an arm doing every placement (robosuite) or the real cell (CAN)."""
from __future__ import annotations

import json

import click

from pallet_suite.commands.options import planner_options, resolve_planner, scenario_options
from pallet_suite.errors import PalletError


@click.command()
@click.option("--target", type=click.Choice(["robosuite", "hardware"]), required=True)
@scenario_options(default="real")
@planner_options
@click.option("--episodes", default=1, show_default=True, type=click.IntRange(1))
@click.option("--seed", default=0, show_default=True, type=int)
@click.option("--robot", default="UR5e", show_default=True, help="robosuite robot (UR5e or Panda).")
@click.option("--video", type=click.Path(dir_okay=False), default=None, help="robosuite: write an mp4.")
@click.option("--record", type=click.Path(file_okay=False), default=None,
              help="robosuite: write a demo in robosuite's hdf5 layout to this folder.")
@click.option("--camera", default="synthetic", show_default=True,
              help="hardware: synthetic, realsense, or a video/image-pattern file.")
@click.option("--can-interface", default="virtual", show_default=True, help="hardware: python-can interface.")
@click.option("--can-channel", default="pallet0", show_default=True, help="hardware: python-can channel.")
@click.option("--can-log", type=click.Path(dir_okay=False), default=None, help="hardware: log every frame (.asc/.blf).")
@click.option("--dry-run", is_flag=True, help="hardware: drive the simulated arm on the bus instead of real drives.")
@click.option("--picture", type=click.Path(dir_okay=False), default=None,
              help="hardware: write a PNG of the run (pallet from above, tool error per box).")
@click.option("--yes", is_flag=True, help="hardware: skip the confirmation before moving a real arm.")
@click.option("--json", "as_json", is_flag=True, help="Print the report as JSON.")
def deploy(target: str, scenario, planner_name, checkpoint, episodes, seed, robot, video, record, camera,
           can_interface, can_channel, can_log, dry_run, picture, yes, as_json) -> None:
    """Check plans with a robot: in robosuite (arm physics) or on the cell over CAN."""
    planner = resolve_planner(scenario, planner_name, checkpoint, seed=seed)
    if target == "robosuite":
        from pallet_suite.arm.deploy import run_robosuite_deploy

        report = run_robosuite_deploy(scenario, planner, episodes=episodes, seed=seed, robot=robot,
                                      video=video, record=record, progress=not as_json)
    else:
        if not dry_run and can_interface == "virtual":
            raise PalletError("--can-interface virtual has no real drives on it: add --dry-run")
        if not dry_run and not yes:
            click.confirm(f"Move the real arm on {can_interface}:{can_channel}?", abort=True)
        from hardware.deploy import run_hardware_deploy

        report = run_hardware_deploy(scenario, planner, camera=camera, can_interface=can_interface,
                                     can_channel=can_channel, dry_run=dry_run, can_log=can_log, seed=seed,
                                     progress=not as_json, picture=picture)
    if as_json:
        click.echo(json.dumps(report, indent=2))
    else:
        for key, value in report["summary"].items():
            click.echo(f"{key:32s} {value}")
