"""PolicyPlanner: loads run and checkpoint folders, plans feasible placements, rejects bad checkpoints."""
import re
import shutil

import gymnasium as gym
import numpy as np
import pytest

from pallet_suite.errors import CheckpointError
from pallet_suite.masks.base import MaskProvider
from pallet_suite.masks.geometric import HeuristicMask
from pallet_suite.pallet import PalletState
from pallet_suite.planners.base import PlanningState
from pallet_suite.planners.rollout import run_episode
from pallet_suite.scenario import Scenario, load_scenario
from pallet_suite.train.agent import AgentConfig
from pallet_suite.train.checkpoint import latest_checkpoint
from pallet_suite.train.planner import PolicyPlanner
from pallet_suite.train.run import RunConfig, TrainingRun


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    quick = load_scenario(preset="quick")
    out = tmp_path_factory.mktemp("run") / "heuristic"
    config = RunConfig(scenario=quick.to_dict(), steps=32, mask="heuristic", envs=1,
                       agent=AgentConfig(n_steps=32, batch_size=32, n_epochs=1))
    TrainingRun.open(out, config, resume=False).train(progress=False)
    return out


def test_plans_cells_the_heuristic_mask_allows(run_dir, quick):
    planner = PolicyPlanner.load(run_dir, scenario=quick)
    episode = run_episode(quick, planner, seed=4, mask="heuristic", record=True)
    assert episode.length >= 1
    heuristic = HeuristicMask()
    for state in episode.frames[:-1]:
        buffer = tuple(planner.scenario.box_types[:quick.buffer_size])
        placement = planner.plan(PlanningState(state, buffer))
        allowed = heuristic.feasible(state, buffer[placement.slot], placement.orientation)
        allowed &= state.feasible_space(state.extent(buffer[placement.slot], placement.orientation))
        assert not allowed.any() or allowed[placement.cell]


def test_checkpoint_folder_alone_is_a_planner(run_dir, tmp_path, quick):
    copy = tmp_path / "bundled"
    shutil.copytree(latest_checkpoint(run_dir), copy)
    a, b = PolicyPlanner.load(run_dir), PolicyPlanner.load(copy)
    assert run_episode(quick, a, seed=1, mask="heuristic").reward == run_episode(quick, b, seed=1,
                                                                                 mask="heuristic").reward
    planning = PlanningState(PalletState(quick), tuple(quick.box_types[:2]))
    assert a.plan(planning) == b.plan(planning)


def test_bad_checkpoints_raise_checkpoint_error(run_dir, tmp_path, paper):
    with pytest.raises(CheckpointError):
        PolicyPlanner.load(tmp_path / "missing")
    with pytest.raises(CheckpointError, match="grid"):
        PolicyPlanner.load(run_dir, scenario=paper)
    broken = tmp_path / "broken"
    shutil.copytree(latest_checkpoint(run_dir), broken)
    (broken / "policy.pt").write_bytes(b"not a weights file")
    with pytest.raises(CheckpointError, match="not a weights file"):
        PolicyPlanner.load(broken)
    legacy = tmp_path / "legacy"
    shutil.copytree(latest_checkpoint(run_dir), legacy)
    (legacy / "policy.pt").rename(legacy / "policy.zip")
    with pytest.raises(CheckpointError, match="pickled"):
        PolicyPlanner.load(legacy)


def test_exported_planner_is_small_and_plans_the_same(run_dir, tmp_path, quick):
    from pallet_suite.train.checkpoint import export_planner

    dest = export_planner(run_dir, tmp_path / "export")
    assert not (dest / "normalizer.json").exists() and not (dest / "policy_optimizer.pt").exists()
    planning = PlanningState(PalletState(quick), tuple(quick.box_types[:2]))
    assert PolicyPlanner.load(dest).plan(planning) == PolicyPlanner.load(run_dir).plan(planning)


def test_paper_policy_runs_load_and_verify_needs_a_cell_policy(tmp_path, quick):
    out = tmp_path / "paper"
    config = RunConfig(scenario=quick.to_dict(), steps=32, mask="heuristic", envs=1, policy="paper",
                       agent=AgentConfig(n_steps=32, batch_size=32, n_epochs=1))
    TrainingRun.open(out, config, resume=False).train(progress=False)
    planner = PolicyPlanner.load(out, scenario=quick)
    assert type(planner) is PolicyPlanner and run_episode(quick, planner, seed=0, mask="heuristic").length >= 1
    with pytest.raises(Exception, match="per-cell"):
        PolicyPlanner.load(out, scenario=quick, verify=3)


def test_verification_plays_a_checked_candidate(run_dir, quick):
    planner = PolicyPlanner.load(run_dir, scenario=quick, verify=3)
    assert planner.name == "learned+verify3"
    episode = run_episode(quick, planner, seed=2, mask="heuristic")
    assert episode.length >= 1


class NothingAllowed(MaskProvider):
    """A mask that forbids every cell: the learned mask's worst false negative."""

    def feasible(self, state, box, orientation):
        return np.zeros(state.shape[:2], dtype=bool)


def test_verification_rescues_a_decision_the_mask_forbids_entirely(quick):
    from pallet_suite.physics.oracle import StabilityOracle
    from pallet_suite.planners.options import give_up
    from pallet_suite.train.agent import build_policy
    from pallet_suite.train.cell_obs import CellObserver
    from pallet_suite.train.cell_planner import CellPolicyPlanner

    nvec = [quick.buffer_size, len(quick.orientations), *quick.grid_shape[:2]]
    policy = build_policy(CellObserver(quick).space, gym.spaces.MultiDiscrete(nvec), AgentConfig())
    state = PlanningState(PalletState(quick), tuple(quick.box_types[:quick.buffer_size]))
    assert CellPolicyPlanner(policy, quick, NothingAllowed()).plan(state) == give_up(state)
    planner = CellPolicyPlanner(policy, quick, NothingAllowed(), verify=3)
    judged = []
    judge = planner.oracle.judge
    planner.oracle.judge = lambda *args: judged.append(args) or judge(*args)
    placement = planner.plan(state)
    assert judged  # the rescue simulated its candidates
    candidate = state.pallet.candidate(state.buffer[placement.slot], placement.orientation, *placement.cell)
    assert StabilityOracle(quick).judge(state.pallet, candidate).stable


@pytest.mark.parametrize("verify", [0, 2])
def test_the_planner_plays_its_best_placement_the_robot_can_reach(run_dir, quick, verify):
    """A state that says what the robot can reach: the policy's favourite is skipped when it is out of
    reach, the next best reachable one is played, in the policy's order, and reach is asked lazily."""
    from pallet_suite.planners.options import give_up

    planner = PolicyPlanner.load(run_dir, scenario=quick, verify=verify)
    free = PlanningState(PalletState(quick), tuple(quick.box_types[:quick.buffer_size]))
    ranked = planner.ranked(free, 4)
    asked = []

    def reachable(placement):
        asked.append(placement)
        return placement != ranked[0]

    played = planner.plan(PlanningState(free.pallet, free.buffer, reachable))
    assert played != ranked[0] and played in ranked[1:]
    assert asked[:2] == ranked[:2] and len(asked) <= 1 + max(1, verify)
    if verify == 0:
        assert played == ranked[1]
    nowhere = PlanningState(free.pallet, free.buffer, lambda placement: False)
    assert planner.plan(nowhere) == give_up(nowhere)


def _variant(name: str, **changes) -> Scenario:
    """A bundled scenario with top-level fields (or pallet fields, under `pallet`) replaced."""
    from pallet_suite.scenario import parse_scenario

    data = load_scenario(name).to_dict()
    data["pallet"] = {**data["pallet"], **changes.pop("pallet", {})}
    return parse_scenario({**data, **changes, "name": f"{name}_variant"})


def test_a_per_cell_planner_serves_a_smaller_grid_buffer_and_orientations(real):
    """The paper planner (25x25x20, buffer 5, all orientations) plays the real cell's 24x24x20 pallet with
    buffer 1 and rotation about z, with its own learned mask on the smaller grid."""
    from pallet_suite.masks.registry import make_mask
    from pallet_suite.resources import asset

    scenario = _variant("real", arm=None)
    planner = PolicyPlanner.load(asset("checkpoints", "paper"), scenario=scenario)
    mask = make_mask("learned", scenario, asset("checkpoints", "paper"))
    state = PlanningState(PalletState(scenario), (scenario.box_types[0],))
    placement = planner.plan(state)
    assert placement.slot == 0 and placement.orientation in scenario.orientations
    allowed = mask.feasible(state.pallet, scenario.box_types[0], placement.orientation)
    assert allowed.shape == (24, 24) and allowed[placement.cell]


@pytest.mark.parametrize("checkpoint, changes, named", [
    ("paper", {"pallet": {"max_height": 24}}, "a 25x25x24 grid"),
    ("paper", {"buffer_size": 6}, "buffer 6"),
    ("real", {"arm": None, "orientations": "all"}, "orientations [0, 1, 2, 3, 4, 5]"),
])
def test_a_scenario_outside_the_range_is_refused_naming_what_differs(checkpoint, changes, named):
    from pallet_suite.resources import asset

    base = "paper" if checkpoint == "paper" else "real"
    with pytest.raises(CheckpointError, match=rf"serves .*; the scenario '{base}_variant' has {re.escape(named)} "
                                              r"\(train one for it: pallet train --scenario FILE\)"):
        PolicyPlanner.load(asset("checkpoints", checkpoint), scenario=_variant(base, **changes))


def test_eval_refuses_a_taller_pallet_in_one_line_with_exit_2(tmp_path):
    import yaml
    from click.testing import CliRunner

    from pallet_suite.cli import main

    tall = tmp_path / "tall.yaml"
    tall.write_text(yaml.safe_dump(_variant("paper", pallet={"max_height": 24}).to_dict()))
    result = CliRunner().invoke(main, ["eval", "--scenario", str(tall), "--checkpoint", "paper", "--episodes", "1"])
    assert result.exit_code == 2, result.output
    assert result.output.strip().count("\n") == 0 and "25x25x24 grid" in result.output


def test_eval_help_and_the_asset_catalog_state_the_range_each_bundled_planner_serves():
    from click.testing import CliRunner

    from pallet_suite.bundled import descriptions
    from pallet_suite.cli import main
    from pallet_suite.resources import asset
    from pallet_suite.train.checkpoint import read_json

    text = " ".join(CliRunner().invoke(main, ["eval", "--help"]).output.split())
    for name in ("general", "paper", "real"):
        trained = RunConfig.from_dict(read_json(asset("checkpoints", name, "config.json"))).load_scenario()
        grid = "x".join(map(str, trained.grid_shape))
        assert f"{name} up to {grid} cells, buffer {trained.buffer_size}," in text
        assert f"up to {grid} cells, buffer {trained.buffer_size}," in descriptions()["checkpoints"][name]


def test_the_factorised_policy_serves_exactly_its_own_grid_buffer_and_orientations(quick):
    from pallet_suite.train.planner import check_serves

    check_serves("ck", quick, quick, convolutional=False)
    smaller = _variant("quick", buffer_size=1)
    check_serves("ck", quick, smaller)  # within the per-cell range
    with pytest.raises(CheckpointError, match=r"serves exactly a 12x12x10 grid, buffer 2 .* has buffer 1 \(train"):
        check_serves("ck", quick, smaller, convolutional=False)
