"""The trained policy as a `Planner`: what `pallet eval --checkpoint`, `pallet demo`, the arm and the real cell call.

`PolicyPlanner.load(path)` takes a run folder (it follows `latest.json`) or a checkpoint folder
(such as `assets/checkpoints/paper/`), and returns the planner of the run's policy: a
`pallet_suite.train.cell_planner.CellPolicyPlanner` for the per-cell policy, or this class for the paper's
factorised policy. For the paper's policy the planner carries out the whole trained method, so a
caller that executes its placement directly (the robosuite task, the hardware cell) gets a cell the
method would have used: the policy picks slot, orientation and cell (deterministically); random
selection / placement runs replace the slot / cell as in training; the cell is then projected onto
the run's mask (the learned network for `online`, else the named provider), nearest feasible cell
first. When the mask allows no cell the policy's own cell is returned, and an env with the same
mask ends the episode as infeasible, as in training. An empty slot chosen by the policy is
replaced with the nearest filled one, since a real cell cannot pick nothing.

What a planner serves (`check_serves`): the per-cell policy and its mask network are fully
convolutional and read every box from its size, density and rigidity against the scales of the
catalog they were trained on, so they serve any catalog on any grid up to the trained one (each of L,
W and H), any buffer up to the trained one and any subset of the trained orientations; the
paper's factorised policy has layers sized by its grid and buffer, so it serves exactly those it was
trained with. Anything else is refused in one line naming what differs.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from pallet_suite.envs.palletize import PalletEnv, marginal_action_mask
from pallet_suite.envs.projection import nearest_feasible
from pallet_suite.errors import CheckpointError, PalletError
from pallet_suite.masks.base import MaskProvider
from pallet_suite.masks.registry import make_mask
from pallet_suite.planners.base import Placement, Planner, PlanningState
from pallet_suite.scenario import Scenario
from pallet_suite.train.cell_obs import CellObserver
from pallet_suite.train.cell_planner import CellPolicyPlanner
from pallet_suite.train.checkpoint import CONFIG_FILE, latest_checkpoint, read_json
from pallet_suite.train.observation import ObservationCodec

CELL_FIELDS = ("grid_shape", "buffer_size", "orientations", "arm")  # what a cell is, beside its boxes


def served_range(trained: Scenario, convolutional: bool = True) -> str:
    """What a planner trained on `trained` serves, in words (`check_serves`'s rule)."""
    grid = "x".join(map(str, trained.grid_shape))
    if not convolutional:
        return (f"exactly a {grid} grid, buffer {trained.buffer_size} and orientations "
                f"{list(trained.orientations)}")
    return (f"grids up to {grid} cells, buffers up to {trained.buffer_size} and orientations within "
            f"{list(trained.orientations)}, with any boxes")


def check_serves(path: str | Path, trained: Scenario, scenario: Scenario, convolutional: bool = True) -> None:
    """CheckpointError in one line unless the planner trained on `trained` serves `scenario`: what it serves,
    what differs and how to get a planner that serves it."""
    grid, orientations = scenario.grid_shape, set(scenario.orientations)
    if convolutional:
        outside = (any(s > t for s, t in zip(grid, trained.grid_shape)), scenario.buffer_size > trained.buffer_size,
                   bool(orientations - set(trained.orientations)))
    else:
        outside = (grid != trained.grid_shape, scenario.buffer_size != trained.buffer_size,
                   scenario.orientations != trained.orientations)
    names = (f"a {'x'.join(map(str, grid))} grid", f"buffer {scenario.buffer_size}", f"orientations {sorted(orientations)}")
    differs = [name for name, out in zip(names, outside) if out]
    if differs:
        raise CheckpointError(f"{path}: the planner trained on '{trained.name}' serves "
                              f"{served_range(trained, convolutional)}; the scenario '{scenario.name}' has "
                              f"{' and '.join(differs)} (train one for it: pallet train --scenario FILE)")


def bundled_planner_for(scenario: Scenario) -> tuple[str, str]:
    """(name, why) of the bundled checkpoint that plans `scenario` when the user names none (`choose_planner`
    among the bundled ones); CheckpointError in one line when none serves it."""
    from pallet_suite.bundled import bundled_names, bundled_path
    from pallet_suite.train.run import RunConfig

    trained = {name: RunConfig.from_dict(read_json(bundled_path("checkpoints", name) / CONFIG_FILE)).load_scenario()
               for name in bundled_names("checkpoints")}
    return choose_planner(trained, scenario)


def cell_likeness(a: Scenario, b: Scenario) -> int:
    """How many of a cell's fields (grid, buffer, orientations, arm) two scenarios share: 4 on the same cell."""
    return sum(getattr(a, field) == getattr(b, field) for field in CELL_FIELDS)


def choose_planner(trained: dict[str, Scenario], scenario: Scenario) -> tuple[str, str]:
    """(name, why) of the planner among `trained` (name -> the scenario it was trained on) that plans `scenario`:
    the dedicated one, trained on its very catalog with its grid, buffer and orientations, where there is one;
    else a general one (trained across catalog draws) that serves it: the one trained on these very draws on
    this very cell, else the one trained on the cell nearest this scenario's (`cell_likeness`: grid, buffer,
    orientations, arm; ties: the first by name); CheckpointError in one line when none serves it."""
    for name, on in trained.items():
        same_layout = (on.grid_shape, on.buffer_size, on.orientations) == (
            scenario.grid_shape, scenario.buffer_size, scenario.orientations)
        if same_layout and on.catalog_draw is None and scenario.catalog_draw is None and on.catalog == scenario.catalog:
            return name, f"trained on this scenario's catalog ('{on.name}')"
    general = {name: on for name, on in sorted(trained.items()) if on.catalog_draw is not None}
    if not general:
        raise CheckpointError(f"no bundled planner was trained on the catalog of '{scenario.name}' (bundled: "
                              f"{', '.join(trained)}); name one with --checkpoint or --planner")
    refusals = {}
    for name, on in general.items():
        try:
            check_serves(name, on, scenario)
        except CheckpointError as exc:
            refusals[name] = str(exc)
    serving = {name: on for name, on in general.items() if name not in refusals}
    if not serving:
        raise CheckpointError(f"no bundled planner serves the scenario '{scenario.name}': "
                              f"{'; '.join(refusals.values())}")
    for name, on in serving.items():
        if (scenario.catalog_draw is not None and scenario.catalog_draw == on.catalog_draw
                and cell_likeness(on, scenario) == len(CELL_FIELDS)):
            return name, "trained on this scenario's catalog draws"
    name = max(serving, key=lambda n: cell_likeness(serving[n], scenario))  # max keeps the first of equals
    where = ("on this scenario's cell" if cell_likeness(serving[name], scenario) == len(CELL_FIELDS)
             else "on the nearest cell that serves it")
    return name, (f"no bundled planner was trained on the catalog of '{scenario.name}'; {name} was trained "
                  f"across random catalogs {where}")


def eval_mask_name(mask: str) -> str:
    """The env mask (`pallet eval --mask`) that matches a run's training mask."""
    return "learned" if mask == "online" else mask


class PolicyPlanner(Planner):
    """A trained PPO / MaskablePPO policy plus its run's mask, selection and placement rules."""

    name = "learned"  # what the CLI, pictures and docs call it: the learned planner

    def __init__(self, model, scenario: Scenario, mask: MaskProvider, selection: str = "policy",
                 placement: str = "policy", masking: str = "project", seed: int = 0,
                 trained: Scenario | None = None) -> None:
        """`trained`: the scenario the policy was trained on, whose catalog sets the box scales it reads
        (default `scenario`)."""
        self.model, self.scenario, self.mask = model, scenario, mask
        self.selection, self.placement, self.masking = selection, placement, masking
        self.codec = ObservationCodec(scenario, trained)
        self.reset(seed)

    @classmethod
    def load(cls, path: str | Path, scenario: Scenario | None = None, seed: int = 0, verify: int = 0) -> Planner:
        """The planner in a run or checkpoint folder (a `CellPolicyPlanner` for a per-cell run, with
        decision-time verification of its best `verify` actions); CheckpointError if missing,
        corrupt, pickled by an older version or for a scenario it does not serve (`check_serves`). Nothing in
        the folder is unpickled."""
        from pallet_suite.train.agent import build_policy, load_policy_weights
        from pallet_suite.train.run import RunConfig

        folder = latest_checkpoint(path)
        try:
            config = RunConfig.from_dict(read_json(folder / CONFIG_FILE))
        except (TypeError, KeyError, AttributeError, PalletError) as exc:
            raise CheckpointError(f"{folder / CONFIG_FILE}: not a training config ({exc})") from None
        trained = config.load_scenario()
        if scenario is not None:
            check_serves(path, trained, scenario, config.policy == "cells")
        scenario = scenario or trained
        mask = make_mask(eval_mask_name(config.mask), scenario, folder if config.mask == "online" else None,
                         seed=seed)
        env = PalletEnv(scenario=scenario, mask="none")
        if config.policy == "cells":
            space = CellObserver(scenario).space
            policy = build_policy(space, env.action_space, config.agent, config.masking, "cells")
            load_policy_weights(policy, folder)
            planner: Planner = CellPolicyPlanner(policy, scenario, mask, verify=verify, seed=seed, trained=trained)
        else:
            if verify:
                raise PalletError("--verify needs a per-cell policy checkpoint (this one has the paper's policy)")
            policy = build_policy(env.observation_space, env.action_space, config.agent, config.masking, "paper")
            load_policy_weights(policy, folder)
            planner = cls(policy, scenario, mask, config.selection, config.placement, config.masking, seed, trained)
        planner.mask_name, planner.folder = eval_mask_name(config.mask), folder
        return planner

    def reset(self, seed: int | None = None) -> None:
        self.rng = np.random.default_rng(seed)

    def feasible(self, state: PlanningState, slot: int, orientation: int) -> np.ndarray:
        """bool[L, W]: the run's mask for the box in `slot`, within the pallet's geometry."""
        box = state.buffer[slot]
        space = state.pallet.feasible_space(state.pallet.extent(box, orientation))
        return np.asarray(self.mask.feasible(state.pallet, box, orientation), dtype=bool) & space

    def plan(self, state: PlanningState) -> Placement:
        filled = [i for i, b in enumerate(state.buffer) if b is not None]
        if not filled:
            raise PalletError("the buffer is empty: nothing to place")
        obs = self.codec.encode(state.pallet, state.buffer)
        kwargs = {}
        if self.masking == "logits":
            kwargs["action_masks"] = self._action_masks(state, filled)
        action, _ = self.model.predict(obs, deterministic=True, **kwargs)
        slot, index, x, y = (int(a) for a in np.asarray(action).ravel())
        if self.selection == "random":
            slot = filled[int(self.rng.integers(len(filled)))]
        elif slot not in filled:
            slot = min(filled, key=lambda s: (abs(s - slot), s))
        orientation = self.scenario.orientations[index]
        feasible = self.feasible(state, slot, orientation)
        if self.placement == "random":
            cells = np.argwhere(feasible)
            cell = tuple(int(c) for c in cells[self.rng.integers(len(cells))]) if len(cells) else None
        else:
            cell = nearest_feasible(feasible, (x, y), self.rng)
        return Placement(slot, orientation, cell if cell is not None else (x, y))

    def _action_masks(self, state: PlanningState, filled: list[int]) -> np.ndarray:
        orientations = self.scenario.orientations
        maps = np.zeros((len(state.buffer), len(orientations), *self.scenario.grid_shape[:2]), dtype=bool)
        for slot in filled:
            for index, orientation in enumerate(orientations):
                maps[slot, index] = self.feasible(state, slot, orientation)
        return marginal_action_mask(maps)
