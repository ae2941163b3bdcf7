"""`pallet demo`: the main job. The bundled trained planner stacks a few episodes with physics verification.

Loads `assets/checkpoints/<preset>/` (or `--checkpoint DIR`), plays seeded episodes in the teleport
env with the planner's own mask (every placement is judged by the MuJoCo stability oracle with the
scenario's placement noise), prints the Table II metrics and writes a picture of the best final
pallet.
"""
from __future__ import annotations

import json
from pathlib import Path

import click

from pallet_suite.commands.options import execution_noise_option, scenario_options
from pallet_suite.scenario import ASSETS_DIR

CHECKPOINTS_DIR = ASSETS_DIR / "checkpoints"


def bundled_checkpoint(preset: str) -> Path:
    """The bundled planner folder of a preset; CheckpointError naming the ones that exist."""
    from pallet_suite.errors import CheckpointError

    folder = CHECKPOINTS_DIR / preset
    if not (folder / "policy.zip").is_file():
        have = sorted(p.name for p in CHECKPOINTS_DIR.glob("*") if (p / "policy.zip").is_file())
        raise CheckpointError(f"no bundled checkpoint for preset '{preset}' (bundled: {', '.join(have) or 'none'}); "
                              f"train one with `pallet train --preset {preset} --steps N --out DIR` and pass "
                              f"--checkpoint DIR")
    return folder


@click.command()
@scenario_options(default="paper")
@execution_noise_option
@click.option("--checkpoint", type=click.Path(), default=None, help="Planner folder (default: the bundled one).")
@click.option("--episodes", default=3, show_default=True, type=click.IntRange(1))
@click.option("--seed", default=0, show_default=True, type=int, help="Episode i uses seed + i.")
@click.option("--out", default="demo_pallet.png", show_default=True, type=click.Path(dir_okay=False),
              help="Picture of the best final pallet.")
@click.option("--json", "as_json", is_flag=True, help="Print the metrics as JSON.")
def demo(scenario, checkpoint, episodes, seed, out, as_json) -> None:
    """Run the bundled trained planner for a few episodes, print the metrics, draw the final pallet."""
    from tqdm import tqdm

    from pallet_suite.envs.palletize import PalletEnv
    from pallet_suite.evaluation import summarize
    from pallet_suite.planners.rollout import run_episode
    from pallet_suite.render import render_pallet
    from train.planner import PolicyPlanner

    folder = Path(checkpoint) if checkpoint else bundled_checkpoint(scenario.name)
    planner = PolicyPlanner.load(folder, scenario=scenario, seed=seed)
    env = PalletEnv(scenario=scenario, mask=planner.mask)
    stats, best = [], None
    for i in tqdm(range(episodes), desc="demo", disable=as_json, leave=False):
        episode = run_episode(env, planner, seed + i)
        stats.append(episode)
        if best is None or episode.utilization > best[0].utilization:
            best = (episode, env.state.copy())
    summary = summarize(stats)
    episode, state = best
    title = (f"{scenario.name}: {episode.placed} boxes, utilisation {episode.utilization:.2f}, "
             f"end {episode.end_reason or 'truncated'}")
    picture = render_pallet(state, out, title=title)
    if as_json:
        click.echo(json.dumps({**summary, "picture": str(picture), "checkpoint": str(folder),
                               "episodes_detail": [s.as_dict() for s in stats]}, indent=2))
        return
    click.echo(f"planner {folder} on {scenario.name} (mask {planner.mask_name}), {episodes} episodes, "
               f"every placement checked by MuJoCo")
    for s in stats:
        click.echo(f"  seed {s.seed}: {s.placed} boxes, utilisation {s.utilization:.3f}, reward {s.reward:.3f}, "
                   f"end {s.end_reason or 'truncated'}")
    for key in ("space_utilization", "success_rate", "infeasible_rate", "unstable_rate", "mean_episode_length",
                "mean_episode_reward"):
        click.echo(f"  {key:22s} {summary[key]:.3f}")
    click.echo(f"  wrote {picture}")
