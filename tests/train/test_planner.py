"""PolicyPlanner: loads run and checkpoint folders, plans feasible placements, rejects bad checkpoints."""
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
from pallet_suite.scenario import load_scenario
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
    assert planner.name == "policy+verify3"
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
