"""`pallet deploy`: run a planner with an arm doing every placement (robosuite) or the real cell (CAN).

On the cell every input (calibration, tag registry, camera, CAN bus, log file, rehearsed fault) is
checked before the confirmation prompt, so a bad one is one line and exit 2 with nothing moved.
A run that does not complete exits non-zero after its report: 3 after a safe stop, 4 when a stop
was commanded but a device's read-back did not confirm it (`stop_unconfirmed`), 1 when refused or
when the built pile does not hold (`unstable`), 1 when `--record` was asked for and robosuite saved no demo, 1 when a `--plan` placement was not
executed, 1 when `--save-plans` could not write the built pallets' plans (after the report). `--plan FILE` replays a plan file on either target instead of a planner; the plan is
checked as `pallet simulate` checks it before the robot starts, and its scenario is the run's; on
the cell the plan's pile must also hold under physics, or nothing moves.
"""
from __future__ import annotations

import json
from typing import TYPE_CHECKING

import click

from pallet_suite.commands.options import (Bundled, checked_plan_folder, execution_noise_option, planner_options,
                                           resolve_planner, save_plans_option, saved_plans_line, scenario_options,
                                           verify_option)
from pallet_suite.commands.paths import output_file, output_folder
from pallet_suite.commands.streams import stdout_to_stderr
from pallet_suite.commands.transport import transport_option

if TYPE_CHECKING:
    from pathlib import Path

    from pallet_suite.plan import PlanStep
    from pallet_suite.scenario import Scenario

EXIT_CODES = {"safe_stop": 3, "refused": 1, "unstable": 1, "stop_unconfirmed": 4}
NO_DEMO_EXIT = 1
PLAN_INCOMPLETE_EXIT = 1
PLANS_NOT_WRITTEN_EXIT = 1
# Units of the text report's figures: a unit word in the key (`duration_s`, `plan_latency_ms_median`), the keys
# named here, and the keys in the scenario's length unit.
UNIT_WORDS = ("mm", "ms", "deg", "s")
KEY_UNITS = {"transport_k": "g"}
SCENARIO_UNIT_KEYS = ("pose_error_xy_median", "pose_error_xy_max", "drift", "sink", "xy", "z")
# Options whose choice a plan file makes itself (parameter name, flag).
PLAN_FIXES = (("preset", "--preset"), ("scenario_file", "--scenario"), ("planner_name", "--planner"),
              ("checkpoint", "--checkpoint"))


def check_robot(robot: str, verbose: bool) -> None:
    """PalletError unless robosuite knows a robot named `robot` (robosuite itself fails with a KeyError)."""
    from pallet_suite.arm.quiet import import_robosuite
    from pallet_suite.errors import PalletError

    known = import_robosuite(verbose).ALL_ROBOTS
    if robot not in known:
        raise PalletError(f"unknown robosuite robot {robot!r} (known: {', '.join(sorted(known))})")


def plan_inputs(ctx: click.Context, plan_file: str) -> tuple[Scenario, list[PlanStep]]:
    """(scenario, steps) of `--plan`, the scenario with --execution-noise/--exact-execution applied;
    PalletError when an option also chooses the scenario or the planner, or the plan is bad."""
    from pallet_suite.errors import PalletError
    from pallet_suite.planners.plan_replay import load_checked_plan

    clashes = [flag for name, flag in PLAN_FIXES if ctx.params.get(name) is not None]
    if clashes:
        raise PalletError(f"--plan names its own scenario and placements: drop {' and '.join(clashes)}")
    scenario, steps = load_checked_plan(plan_file)
    return scenario.with_execution_noise(ctx.params["execution_noise"]).with_transport(ctx.params["transport_k"]), steps


def save_built_plans(folder: Path, scenario: Scenario, episodes: list[dict]) -> list[str]:
    """Write the pile each reported pallet ended with (its `pile`) as a plan file in `folder`; the paths written."""
    from pallet_suite.plan import parse_step, write_episode_plans

    piles = [(e["seed"], [parse_step(entry, i, scenario) for i, entry in enumerate(e["pile"])]) for e in episodes]
    return [str(path) for path in write_episode_plans(folder, scenario, piles)]


def figure(key: str, value, unit: str) -> str:
    """A report value as the text report prints it: numbers to 4 significant digits with the unit their key
    names (`UNIT_WORDS`, `KEY_UNITS`, `SCENARIO_UNIT_KEYS` in `unit`), mappings and lists item by item."""
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k}: {figure(k, v, unit)}" for k, v in value.items()) + "}"
    if isinstance(value, list):
        return "[" + ", ".join(figure(key, v, unit) for v in value) + "]"
    if isinstance(value, bool) or not isinstance(value, float):
        return str(value)
    symbol = unit if key in SCENARIO_UNIT_KEYS else KEY_UNITS.get(key) or next(
        (word for word in key.split("_") if word in UNIT_WORDS), "")
    return f"{value:.4g}" + (f" {symbol}" if symbol else "")


@click.command()
@click.option("--target", type=click.Choice(["robosuite", "hardware"]), required=True)
@click.option("--plan", "plan_file", type=Bundled("plans"), default=None,
              help="Run this plan (a file, or a bundled one by name: `pallet assets`), as `pallet simulate` checks it, "
                   "instead of a planner; its scenario is used.")
@scenario_options(default="real")
@execution_noise_option
@transport_option
@planner_options
@verify_option(default=6)
@click.option("--episodes", default=1, show_default=True, type=click.IntRange(1),
              help="Pallets to build, on the seeds --seed, --seed + 1, ... (a seed is the same box order on every "
                   "target, `pallet eval` included; on the cell each pallet is a session of its own).")
@click.option("--seed", default=0, show_default=True, type=click.IntRange(0))
@click.option("--robot", default="UR5e", show_default=True, help="robosuite robot (UR5e or Panda).")
@click.option("--video", type=click.Path(dir_okay=False), default=None, help="robosuite: write an mp4.")
@click.option("--record", type=click.Path(file_okay=False), default=None,
              help="robosuite: write a demo in robosuite's hdf5 layout to this folder.")
@click.option("--controller", default=None,
              help="robosuite: controller name or JSON config file. Default (or JOINT): the joint-space executor, which "
                   "follows the joint path the reach check cleared; BASIC: the OSC_POSE delta executor (5-6x slower).")
@click.option("--video-camera", default="cellview", show_default=True, help="robosuite: camera of the video.")
@click.option("--video-size", nargs=2, type=click.IntRange(16, 4096), default=(640, 480), show_default=True,
              help="robosuite: video width and height in pixels.")
@click.option("--fps", type=click.FloatRange(0.1, 120), default=10.0, show_default=True, help="robosuite: video frame rate.")
@click.option("--verbose", is_flag=True, help="robosuite: show robosuite's own log messages.")
@click.option("--camera", default="synthetic", show_default=True,
              help="hardware: synthetic, realsense, or a video/image-pattern file.")
@click.option("--calibration", "calibration_file", type=Bundled("calibrations"), default=None,
              help="hardware: cell calibration YAML (pallet, buffer, camera, drives with their EDS/DCF) or a "
                   "bundled one by name (`pallet assets` lists them); default: cell.")
@click.option("--tags", "tags_file", type=click.Path(dir_okay=False), default=None,
              help="hardware: tag registry YAML (tag id -> box); default: the bundled one.")
@click.option("--can-interface", default=None,
              help="hardware: python-can interface (overrides python-can's configuration; dry run: virtual).")
@click.option("--can-channel", default=None, help="hardware: python-can channel (overrides python-can's configuration).")
@click.option("--bitrate", type=click.IntRange(1), default=None,
              help="hardware: CAN bitrate (default: python-can's configuration, else the calibration).")
@click.option("--can-log", type=click.Path(dir_okay=False), default=None,
              help="hardware: log every frame (.log candump, .asc, .blf).")
@click.option("--dry-run", is_flag=True, help="hardware: drive the simulated arm on the bus instead of real drives.")
@click.option("--inject-fault", "inject_fault", metavar="KIND[@BOX]", default=None,
              help="hardware dry run: rehearse a fault at box BOX (from 0, within the run's boxes): "
                   "drive_fault, heartbeat_loss, stalled_feedback, position_limit, quick_stop_ignored, "
                   "shutdown_abort, encoder_glitch, duplicate_node, vacuum_loss, bus_off, controller_death, "
                   "interrupt, valve_stuck, gripper_emcy, gripper_silent, camera_error, camera_dropout, "
                   "camera_blocks.")
@click.option("--no-pile-check", is_flag=True, help="hardware: do not judge the built pile with the stability oracle.")
@click.option("--picture", type=click.Path(dir_okay=False), default=None,
              help="hardware: write a PNG of the run (pallet from above, tool error per box).")
@click.option("--yes", is_flag=True, help="hardware: skip the confirmation before moving a real arm.")
@save_plans_option
@click.option("--json", "as_json", is_flag=True, help="Print the report as JSON.")
@click.pass_context
def deploy(ctx: click.Context, target: str, plan_file, scenario, planner_name, checkpoint, verify, episodes, seed, robot, video,
           record, controller, video_camera, video_size, fps, verbose, camera, calibration_file, tags_file, can_interface, can_channel, bitrate, can_log, dry_run, inject_fault,
           no_pile_check, picture, yes, save_plans, as_json) -> None:
    """Check plans with a robot: in robosuite (arm physics) or on the cell over CAN."""
    if not checkpoint:  # --verify concerns trained planners; greedy checks by design, a plan is replayed
        if verify and ctx.get_parameter_source("verify") is click.core.ParameterSource.COMMANDLINE:
            from pallet_suite.errors import PalletError

            raise PalletError("--verify applies to a trained planner (--checkpoint); greedy verifies by design "
                              "and --plan replays its placements")
        verify = 0
    plan = None
    if plan_file is not None:
        from pallet_suite.planners.plan_replay import PlanPlanner

        scenario, plan = plan_inputs(ctx, plan_file)
    with stdout_to_stderr(as_json):  # robosuite and MuJoCo print: --json keeps stdout for the report
        if target == "robosuite":
            from pallet_suite.arm.deploy import VideoSettings, run_robosuite_deploy, torque_warning

            output_file(video, "--video", (".mp4",))
            output_folder(record, "--record")
            settings = VideoSettings(video_camera, video_size[0], video_size[1], fps)
            if video:
                click.echo(settings.cost_note(), err=True)
            check_robot(robot, verbose)
            order = None
            if plan is not None:  # the arm's cell holds the plan's boxes, delivered in the plan's order
                from pallet_suite.planners.plan_replay import arrival_order, plan_boxes

                scenario = plan_boxes(scenario, plan)
                order, planner = arrival_order(scenario.boxes, plan), PlanPlanner(plan)
            else:
                planner = resolve_planner(scenario, planner_name, checkpoint, seed=seed, verify=verify)
            plans_folder = checked_plan_folder(save_plans, scenario, seed, episodes)
            report = run_robosuite_deploy(scenario, planner, episodes=episodes, seed=seed, robot=robot,
                                          video=video, record=record, progress=not as_json, controller=controller,
                                          video_settings=settings, verbose=verbose, arrival_order=order)
            if warning := torque_warning(report["summary"]):
                click.echo(warning, err=True)
        else:
            from pallet_suite.hardware.can.bus import resolve_bus
            from pallet_suite.hardware.deploy import check_inputs, run_hardware_deploy
            from pallet_suite.hardware.errors import CalibrationError
            from pallet_suite.hardware.motion.calibration import load_calibration
            from pallet_suite.hardware.sim.faults import FaultPlan
            from pallet_suite.hardware.tags.registry import load_registry
            from pallet_suite.motion.geometry import check_cell_scale

            output_file(picture, "--picture", (".png",))
            calibration = load_calibration(calibration_file)
            check_cell_scale(calibration, scenario, CalibrationError)
            registry = load_registry(tags_file)
            total = len(plan) if plan is not None else len(scenario.boxes)
            fault = FaultPlan.parse(inject_fault).within(total) if inject_fault else None
            check_inputs(scenario, camera, dry_run, can_log, calibration, registry, fault, plan)
            plans_folder = checked_plan_folder(save_plans, scenario, seed, episodes)
            if plan is not None:
                from pallet_suite.planners.plan_replay import require_stable_plan

                require_stable_plan(scenario, plan)
            bus = resolve_bus(can_interface, can_channel, bitrate, calibration.can.bitrate, dry_run)
            planner = (PlanPlanner(plan) if plan is not None
                       else resolve_planner(scenario, planner_name, checkpoint, seed=seed, verify=verify))
            if not dry_run and not yes:
                click.confirm(f"Move the real arm on {bus} ({bus.bitrate} bit/s, from the {bus.source})?", abort=True)
            report = run_hardware_deploy(scenario, planner, camera=camera, dry_run=dry_run, can_log=can_log,
                                         seed=seed, progress=not as_json, calibration=calibration, registry=registry,
                                         can_interface=bus.interface, can_channel=bus.channel, bitrate=bus.bitrate,
                                         fault=fault, picture=picture, judge=not no_pile_check, episodes=episodes)
    if plans_folder is not None:
        try:
            report["plans"] = save_built_plans(plans_folder, scenario, report["episodes"])
        except OSError as exc:  # the report still comes out, then the error
            report["plans_error"] = f"--save-plans {plans_folder}: {exc}"
    if as_json:
        click.echo(json.dumps(report, indent=2))
    else:
        from pallet_suite.commands.simulate import unit_symbol

        unit = unit_symbol(scenario.unit)
        for key, value in report["summary"].items():
            click.echo(f"{key:32s} {figure(key, value, unit)}")
        if report.get("plans"):
            click.echo(saved_plans_line(report["plans"], plans_folder))
    status = report["summary"].get("status")
    if status in EXIT_CODES:
        click.echo(f"error: {status}: {report['summary'].get('stop_reason')}", err=True)
        ctx.exit(EXIT_CODES[status])
    if report["summary"].get("demo_error"):
        click.echo(f"error: --record {record}: {report['summary']['demo_error']}", err=True)
        ctx.exit(NO_DEMO_EXIT)
    if report["summary"].get("plan_not_executed"):
        click.echo(f"error: --plan {plan_file}: {report['summary']['plan_not_executed']}", err=True)
        ctx.exit(PLAN_INCOMPLETE_EXIT)
    if report.get("plans_error"):
        click.echo(f"error: {report['plans_error']}", err=True)
        ctx.exit(PLANS_NOT_WRITTEN_EXIT)
