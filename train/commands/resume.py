"""`pallet train --resume`: a run continues with its own settings, so a flag that would change them is refused.

The run folder's config.json is what the run was trained with; applying a new seed, mask or
scenario halfway through would make a run whose checkpoints, logs and figures mix two settings.
Two flags say how far and where the run goes on, not what it is, and apply: --steps (the new
target) and --ray-address (the Ray cluster that computes the labels; the labels do not depend on
it). Any other flag given on the command line must match the run's value, or the command stops
with one line naming the flags that differ.
"""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import click

from pallet_suite.errors import PalletError

if TYPE_CHECKING:
    from pallet_suite.train.run import RunConfig

# train's parameter name -> dotted key of RunConfig.to_dict()
SETTINGS: dict[str, str] = {
    "seed": "seed", "mask_name": "mask", "selection": "selection", "placement": "placement",
    "masking": "masking", "policy": "policy", "warm_start": "warm_start", "demonstrations": "demonstrations",
    "envs": "envs", "record_prob": "record_probability", "n_steps": "agent.n_steps",
    "mask_samples": "online.samples_per_update", "label_workers": "online.label_workers", "mask_net": "online.net",
    "critic": "agent.critic",
    "labels": "online.labels", "label_backend": "online.label_backend",
    "warm_episodes": "warm.episodes", "dagger_rounds": "warm.dagger_rounds",
}
SCENARIO_PARAMS = ("preset", "scenario_file", "execution_noise")
APPLIED = ("steps", "out", "resume", "as_json", "ray_address")
GIVEN = (click.core.ParameterSource.COMMANDLINE, click.core.ParameterSource.ENVIRONMENT)


def _lookup(config: dict, dotted: str) -> Any:
    for key in dotted.split("."):
        config = config.get(key) if isinstance(config, dict) else None
    return config


def _flag(ctx: click.Context, name: str, value: Any) -> str:
    option = next(p for p in ctx.command.params if p.name == name)
    return f"{option.opts[0]} {value}" if not getattr(option, "is_flag", False) else option.opts[0]


def _same_checkpoint(given: str, saved: str) -> bool:
    """Whether --warm-start `given` names the checkpoint a run's config saved as `saved`."""
    from pallet_suite.bundled import resolve_asset

    try:
        return resolve_asset("checkpoints", given).resolve() == resolve_asset("checkpoints", saved).resolve()
    except PalletError:
        return False


def refuse_changed_settings(ctx: click.Context, out: str | Path, scenario_dict: dict) -> None:
    """PalletError naming every flag given on the command line whose value differs from the run in `out`.

    `scenario_dict` is the scenario the command line chose (compared only when --preset, --scenario
    or an execution-noise flag was given). Once nothing is refused, a new --ray-address is applied
    (see `apply_ray_address`).
    """
    from pallet_suite.train.checkpoint import CONFIG_FILE, read_json
    from pallet_suite.train.run import RunConfig

    file = Path(out) / CONFIG_FILE
    if not file.is_file():
        return  # TrainingRun.open says there is nothing to resume
    config = RunConfig.from_dict(read_json(file))
    saved = config.to_dict()
    given = {name for name in ctx.params
             if ctx.get_parameter_source(name) is click.core.ParameterSource.COMMANDLINE}
    differ = []
    for name in sorted(given - set(APPLIED) - set(SCENARIO_PARAMS)):
        run_value = _lookup(saved, SETTINGS[name]) if name in SETTINGS else None
        if name == "warm_start" and saved["warm_start"] == "checkpoint":  # a checkpoint: the one the run started from
            run_value = saved["warm_from"]
            if _same_checkpoint(ctx.params[name], run_value):
                continue
        if name not in SETTINGS or ctx.params[name] != run_value:
            differ.append(f"{_flag(ctx, name, ctx.params[name])} (the run has {run_value!r})")
    if given & set(SCENARIO_PARAMS) and scenario_dict != saved["scenario"]:
        differ.append(f"the scenario (the run has '{saved['scenario'].get('name')}')")
    if differ:
        raise PalletError(f"--resume continues {out} with the settings in its {CONFIG_FILE} and applies only --steps "
                          f"and --ray-address; refusing {', '.join(differ)}: drop them, or train a new run into another --out")
    apply_ray_address(ctx, out, config)


def apply_ray_address(ctx: click.Context, out: str | Path, config: RunConfig) -> None:
    """Resume a Ray-labelled run on the cluster that --ray-address (or RAY_ADDRESS) names, and say so.

    The new address is written to the run's config.json, which the resumed run reads, under the
    run's lock, so a run still training is neither touched nor joined (FolderLocked). A run that does
    not label on Ray refuses the option (it would change nothing) and ignores an ambient RAY_ADDRESS.
    """
    from dataclasses import replace

    from pallet_suite.train.checkpoint import CONFIG_FILE, write_json
    from pallet_suite.folder_lock import FolderLock

    address, source = ctx.params.get("ray_address"), ctx.get_parameter_source("ray_address")
    if address is None or source not in GIVEN:
        return
    if config.mask != "online" or config.online.label_backend != "ray":
        if source is click.core.ParameterSource.COMMANDLINE:
            raise PalletError(f"--ray-address {address}: the run in {out} does not label on Ray (mask "
                              f"{config.mask!r}, label backend {config.online.label_backend!r}); drop the option")
        return
    before = config.online.ray_address
    if address == before:
        click.echo(f"using Ray at {address} for the labels", err=True)
        return
    lock = FolderLock(out, "trained").acquire()
    try:
        write_json(Path(out) / CONFIG_FILE, replace(config, online=replace(config.online, ray_address=address)).to_dict())
    finally:
        lock.release()
    click.echo(f"using Ray at {address} for the labels (the run had {before or 'a private Ray instance'})", err=True)
