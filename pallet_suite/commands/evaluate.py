"""`pallet eval`: the paper's Table II metrics for a planner or a trained checkpoint."""
from __future__ import annotations

import json

import click

from pallet_suite.commands.options import (AUTO, checked_plan_folder, execution_noise_option, planner_options,
                                           resolve_planner, save_plans_option, saved_plans_line, scenario_options,
                                           verify_option)
from pallet_suite.commands.transport import transport_line, transport_option


@click.command()
@planner_options
@scenario_options(default="paper")
@execution_noise_option
@transport_option
@verify_option(default=0)
@click.option("--episodes", default=100, show_default=True, type=click.IntRange(1))
@click.option("--seed", default=0, show_default=True, type=click.IntRange(0), help="Episode i uses seed + i.")
@click.option("--mask", "mask_name", default=None,
              help="Env mask provider: none, heuristic, physics, learned (default: the checkpoint's own "
                   "mask, else heuristic).")
@click.option("--workers", default=2, show_default=True, type=click.IntRange(1), help="Parallel processes.")
@click.option("--render", type=click.Path(dir_okay=False), default=None,
              help="Write the first episode as an animated .gif or a .png contact sheet.")
@save_plans_option
@click.option("--json", "as_json", is_flag=True, help="Print the metrics as JSON.")
def evaluate(planner_name, checkpoint, scenario, verify, episodes, seed, mask_name, workers, render, save_plans,
             as_json) -> None:
    """Run K seeded episodes and report Table II: utilisation, end reasons, length, reward (95 % intervals)."""
    from pallet_suite.commands.paths import output_file
    from pallet_suite.errors import PalletError
    from pallet_suite.evaluation import common_keys, evaluate as run_evaluation
    from pallet_suite.masks.registry import make_mask

    if not planner_name and not checkpoint:  # neither named: the bundled learned planner for the scenario
        checkpoint = AUTO
    output_file(render, "--render", (".gif", ".png"))
    plans_folder = checked_plan_folder(save_plans, scenario, seed, episodes)
    if verify and not checkpoint:
        raise PalletError("--verify applies to a trained planner (--checkpoint); greedy verifies by design")
    planner = resolve_planner(scenario, planner_name, checkpoint, seed=seed, verify=verify)
    # A trained planner is judged with the mask it was trained with; its run folder holds the weights.
    mask_name = mask_name or getattr(planner, "mask_name", "heuristic")
    mask_checkpoint = getattr(planner, "folder", None) if mask_name == "learned" else None
    make_mask(mask_name, scenario, mask_checkpoint, seed)  # fail fast on a bad --mask, before workers start
    env_kwargs = {"mask_checkpoint": mask_checkpoint} if mask_checkpoint else None
    summary, stats = run_evaluation(scenario, planner, episodes, seed=seed, mask=mask_name, workers=workers,
                                    progress=not as_json, env_kwargs=env_kwargs)
    common = common_keys(stats)
    plans, plans_error = None, None
    if plans_folder is not None:
        from pallet_suite.plan import write_episode_plans

        try:
            plans = [str(p) for p in write_episode_plans(plans_folder, scenario, [(s.seed, s.pile) for s in stats])]
        except OSError as exc:  # the report still comes out, then the error
            plans_error = f"--save-plans {plans_folder}: {exc}"
    if render:
        from pallet_suite.envs.animation import write_episode
        from pallet_suite.planners.rollout import run_episode

        episode = run_episode(scenario, planner, seed, mask=mask_name, record=True, **(env_kwargs or {}))
        write_episode(episode, render)
    if as_json:
        pallets = [{"seed": s.seed, "end_reason": s.end_reason, "utilization": s.utilization,
                    "transport": s.transport} for s in stats] if common["transport_k"] is not None else None
        click.echo(json.dumps({**summary, **common, **({"transport_pallets": pallets} if pallets else {}),
                               **({"plans": plans} if plans is not None else {}),
                               **({"plans_error": plans_error} if plans_error else {})}, indent=2))
        plans_failed(plans_error)
        return
    click.echo(f"planner {planner.name} on {scenario.name} (mask {mask_name}), {episodes} episodes")
    for key, value in summary.items():
        if key.endswith("_ci95") or key == "episodes":
            continue
        low, high = summary[f"{key}_ci95"]
        click.echo(f"  {key:22s} {value:8.3f}   95% [{low:.3f}, {high:.3f}]")
    reasons = ", ".join(f"{reason} {count}" for reason, count in common["end_reasons"].items())
    click.echo(f"  complete pallets       {common['complete']} of {episodes} (ends: {reasons})")
    if transport_line(common):
        click.echo(f"  {transport_line(common)}")
    if render:
        click.echo(f"  wrote {render}")
    if plans is not None:
        click.echo(f"  {saved_plans_line(plans, plans_folder)}")
    plans_failed(plans_error)


def plans_failed(error: str | None) -> None:
    """After the report: the --save-plans plans that could not be written, as an error line and exit 1."""
    if error:
        click.echo(f"error: {error}", err=True)
        raise click.exceptions.Exit(1)
