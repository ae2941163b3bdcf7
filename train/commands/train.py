"""`pallet train`: PPO with online mask learning (or a baseline) on a scenario, into a run folder."""
from __future__ import annotations

import json

import click

from pallet_suite.commands.options import FiniteRange, execution_noise_option, scenario_options
from pallet_suite.errors import PalletError


# What a warm start from a checkpoint takes from that planner (its critic, its mask network) or does not use.
WARM_CHECKPOINT_FIXED = ("critic", "mask_net", "demonstrations", "warm_episodes", "dagger_rounds")


@click.command()
@scenario_options(default="paper")
@execution_noise_option
@click.option("--steps", required=True, type=click.IntRange(1), help="Total env steps (the target when resuming).")
@click.option("--out", required=True, type=click.Path(file_okay=False), help="Run folder (config, logs, checkpoints).")
@click.option("--resume", is_flag=True, help="Continue the run in --out from its last checkpoint.")
@click.option("--seed", default=0, show_default=True, type=click.IntRange(0))
@click.option("--mask", "mask_name", default="online", show_default=True,
              type=click.Choice(["online", "heuristic", "none", "physics"]),
              help="online: learned inside the loop (the paper); physics: the oracle, an upper bound.")
@click.option("--selection", default="policy", show_default=True, type=click.Choice(["policy", "random"]))
@click.option("--placement", default="policy", show_default=True, type=click.Choice(["policy", "random"]))
@click.option("--masking", default="project", show_default=True, type=click.Choice(["project", "logits"]),
              help="paper policy: project moves the cell to the nearest feasible one (paper); logits: MaskablePPO.")
@click.option("--policy", default="cells", show_default=True, type=click.Choice(["cells", "paper"]),
              help="cells: a logit per (slot, orientation, x, y), masked; paper: the factorised MultiDiscrete head.")
@click.option("--critic", default="shared", show_default=True, type=click.Choice(["shared", "own"]),
              help="cells policy: the critic reads the actor's features (detached), or has a trunk of its own.")
@click.option("--warm-start", default="none", show_default=True, metavar="none|greedy|CHECKPOINT",
              help="greedy: clone the physics-aware greedy planner (then DAgger) before PPO; the mask still "
                   "starts from scratch. CHECKPOINT (a bundled name such as general, or a run or checkpoint "
                   "folder): fine-tune that planner's policy and mask for this scenario.")
@click.option("--demonstrations", type=click.Path(exists=True, dir_okay=False), default=None,
              help="Reuse a demonstrations.npz written by an earlier warm start.")
@click.option("--warm-episodes", default=60, show_default=True, type=click.IntRange(1),
              help="Greedy episodes for the warm start.")
@click.option("--dagger-rounds", default=2, show_default=True, type=click.IntRange(0))
@click.option("--mask-net", default="cells", show_default=True, type=click.Choice(["cells", "unet3d"]),
              help="Online mask network: per-cell 2D CNN, or the paper's 3D U-Net.")
@click.option("--envs", default=2, show_default=True, type=click.IntRange(1), help="Env processes.")
@click.option("--n-steps", default=128, show_default=True, type=click.IntRange(8), help="Rollout steps per env.")
@click.option("--record-prob", default=0.1, show_default=True, type=FiniteRange(0, 1),
              help="Probability of recording a non-unstable step for mask labelling.")
@click.option("--mask-samples", default=384, show_default=True, type=click.IntRange(1),
              help="Samples the mask trains on at each policy update.")
@click.option("--label-workers", default=2, show_default=True, type=click.IntRange(1))
@click.option("--labels", default="sparse", show_default=True, type=click.Choice(["sparse", "full"]),
              help="sparse: label the chosen cell's 5x5 window and 6 random cells of a training record "
                   "(validation records stay full maps); full: every cell.")
@click.option("--label-backend", type=click.Choice(["pool", "ray"]), default="pool", show_default=True,
              help="Label in a process pool on this machine, or on Ray (extra [ray]).")
@click.option("--ray-address", default=None, envvar="RAY_ADDRESS", show_envvar=True,
              help="With --label-backend ray: join this Ray cluster instead of starting a private instance.")
@click.option("--json", "as_json", is_flag=True, help="Print the last update's metrics as JSON.")
def train(scenario, steps, out, resume, seed, mask_name, selection, placement, masking, policy, critic, warm_start,
          demonstrations, warm_episodes, dagger_rounds, mask_net, envs, n_steps, record_prob, mask_samples,
          label_workers, labels, label_backend, ray_address, as_json) -> None:
    """Train a planner; on --resume the settings come from the run folder and only --steps applies."""
    from dataclasses import replace

    import torch

    from pallet_suite.commands.paths import output_folder
    from pallet_suite.train.agent import AgentConfig
    from pallet_suite.train.online_mask import OnlineMaskConfig
    from pallet_suite.train.run import RunConfig, TrainingRun
    from pallet_suite.train.warm_start import WarmStartConfig

    output_folder(out, "--out")
    ctx = click.get_current_context()
    warm_from = None
    if warm_start not in ("none", "greedy") and not resume:  # on --resume the run's own source stands
        from pallet_suite.train.run import checkpoint_reference

        given = [f"--{name.replace('_', '-')}" for name in WARM_CHECKPOINT_FIXED
                 if ctx.get_parameter_source(name) is click.core.ParameterSource.COMMANDLINE]
        if given:
            raise PalletError(f"--warm-start {warm_start} takes the network and PPO settings of that planner; "
                              f"{', '.join(given)} cannot apply (drop {'them' if len(given) > 1 else 'it'})")
        warm_from, warm_start = checkpoint_reference(warm_start), "checkpoint"
    if demonstrations is not None:  # read before the run folder is made: a damaged file leaves nothing behind
        from pallet_suite.train.warm_start import Demonstrations

        Demonstrations.load(demonstrations, scenario)
    if policy != "cells" and ctx.get_parameter_source("critic") is click.core.ParameterSource.COMMANDLINE:
        raise PalletError("--critic applies to the per-cell policy only (--policy cells)")
    torch.set_num_threads(1)
    agent = (replace(AgentConfig.fine_tuning(n_steps, envs), critic=critic) if policy == "cells" else
             AgentConfig(n_steps=n_steps, batch_size=min(128, n_steps * envs)))
    if warm_from is not None:  # a fine-tune keeps the networks (and PPO settings) of the planner it starts from
        from pallet_suite.train.run import warm_source

        trained = warm_source(warm_from, scenario)[1]
        agent = replace(trained.agent, n_steps=n_steps, batch_size=min(trained.agent.batch_size, n_steps * envs))
        mask_net = trained.online.net
    config = None if resume else RunConfig(
        scenario=scenario.to_dict(), steps=steps, seed=seed, mask=mask_name, selection=selection,
        placement=placement, masking=masking, envs=envs, record_probability=record_prob, agent=agent,
        online=OnlineMaskConfig(samples_per_update=mask_samples, label_workers=label_workers, net=mask_net,
                                labels=labels, label_backend=label_backend, ray_address=ray_address),
        policy=policy, warm_start=warm_start, demonstrations=demonstrations, warm_from=warm_from,
        warm=WarmStartConfig(episodes=warm_episodes, dagger_rounds=dagger_rounds))
    if resume:
        from pallet_suite.train.commands.resume import refuse_changed_settings

        refuse_changed_settings(ctx, out, scenario.to_dict())
    run = TrainingRun.open(out, config, resume, steps)
    if run.claim.note():
        click.echo(run.claim.note(), err=True)
    last = run.train(progress=not as_json)
    if as_json:
        click.echo(json.dumps(last, indent=2, default=float))
    else:
        click.echo(f"trained to {run.model.num_timesteps} steps (target {run.config.steps}) in {out}: " + ", ".join(
            f"{k} {v:.3f}" for k, v in last.items() if k in ("utilization", "success_rate", "mask_iou")
            and isinstance(v, float)))
