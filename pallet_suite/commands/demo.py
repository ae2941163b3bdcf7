"""`pallet demo`: the main job. The bundled learned planner stacks a few episodes, next to greedy on the same seeds.

Loads the bundled planner trained on the scenario's catalog, else a general one (or `--checkpoint DIR`),
and plays seeded episodes in the teleport env with the planner's own learned mask; every placement is
judged by the MuJoCo stability oracle. The physics-aware greedy planner plays the same seeds, so the gap (or the lead) is plain.
Prints the Table II metrics of both and writes a picture of the learned planner's best final pallet,
with the box that ended it, if one did, outlined and named with its verdict.
"""
from __future__ import annotations

import json
from pathlib import Path

import click

from pallet_suite.commands.options import (Bundled, auto_checkpoint, execution_noise_option, scenario_options,
                                           verify_option)

TABLE = ("space_utilization", "success_rate", "infeasible_rate", "unstable_rate", "mean_episode_length",
         "mean_episode_reward")


@click.command()
@scenario_options(default="paper")
@execution_noise_option
@verify_option(default=0)
@click.option("--checkpoint", type=Bundled("checkpoints"), default=None,
              help="Planner folder or a bundled planner's name (default: the bundled one trained on the scenario's "
                   "catalog, else the general one trained on the nearest cell).")
@click.option("--episodes", default=3, show_default=True, type=click.IntRange(1))
@click.option("--seed", default=0, show_default=True, type=click.IntRange(0), help="Episode i uses seed + i.")
@click.option("--out", default="demo_pallet.png", show_default=True, type=click.Path(dir_okay=False),
              help="Picture of the learned planner's best final pallet (.png).")
@click.option("--json", "as_json", is_flag=True, help="Print the metrics as JSON.")
def demo(scenario, verify, checkpoint, episodes, seed, out, as_json) -> None:
    """Run the bundled learned planner and greedy on the same seeds, print both, draw the learned pallet."""
    from tqdm import tqdm

    from pallet_suite.commands.inputs import reading
    from pallet_suite.commands.paths import output_file
    from pallet_suite.envs.palletize import PalletEnv
    from pallet_suite.evaluation import summarize
    from pallet_suite.planners.greedy import GreedyPlanner
    from pallet_suite.planners.rollout import run_episode
    from pallet_suite.render import render_pallet
    from pallet_suite.train.planner import PolicyPlanner

    output_file(out, "--out", (".png",))
    folder = Path(checkpoint) if checkpoint else Path(auto_checkpoint(scenario))
    with reading(folder, "planner checkpoint"):
        planner = PolicyPlanner.load(folder, scenario=scenario, seed=seed, verify=verify)
    learned_env = PalletEnv(scenario=scenario, mask=planner.mask)
    greedy, greedy_env = GreedyPlanner(scenario, seed=seed), PalletEnv(scenario=scenario, mask="heuristic")
    learned, baseline, best = [], [], None
    for i in tqdm(range(episodes), desc="demo", disable=as_json, leave=False):
        episode = run_episode(learned_env, planner, seed + i)
        learned.append(episode)
        if best is None or episode.utilization > best[0].utilization:
            best = (episode, learned_env.state.copy())
        baseline.append(run_episode(greedy_env, greedy, seed + i))
    ours, theirs = summarize(learned), summarize(baseline)
    episode, state = best
    ended = None
    if episode.ending is not None and episode.end_reason == "unstable":
        e = episode.ending
        ended = (state.candidate(e.box, e.orientation, *e.cell), e.verdict)
    title = (f"{scenario.name}, learned planner: {episode.placed} boxes, utilisation {episode.utilization:.2f}, "
             f"end {episode.end_reason or 'truncated'}")
    picture = render_pallet(state, out, title=title, ended=ended)
    if as_json:
        click.echo(json.dumps({**ours, "greedy": theirs, "picture": str(picture), "checkpoint": str(folder),
                               "planner": planner.name, "verify": verify,
                               "episodes_detail": [s.as_dict() for s in learned],
                               "greedy_detail": [s.as_dict() for s in baseline]}, indent=2))
        return
    noise = "with execution noise" if not scenario.execution_noise.exact else "exact execution"
    click.echo(f"learned planner from {folder} on {scenario.name} (mask {planner.mask_name}, {noise}), "
               f"{episodes} episodes; every placement judged by MuJoCo")
    for ours_ep, greedy_ep in zip(learned, baseline):
        click.echo(f"  seed {ours_ep.seed}: learned {ours_ep.placed} boxes, utilisation {ours_ep.utilization:.3f}, "
                   f"end {ours_ep.end_reason or 'truncated'} | greedy {greedy_ep.placed} boxes, "
                   f"{greedy_ep.utilization:.3f}, end {greedy_ep.end_reason or 'truncated'}")
    click.echo(f"  {'':22s} {'learned':>8s} {'greedy':>8s}")
    for key in TABLE:
        click.echo(f"  {key:22s} {ours[key]:8.3f} {theirs[key]:8.3f}")
    click.echo(f"  wrote {picture}")
