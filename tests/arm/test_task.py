"""The Palletize task as a robosuite/RL environment: keywords, robots, reward, success, observables, SB3."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import pallet_suite  # noqa: F401  (registers the task lazily)
from pallet_suite.errors import PalletError
from pallet_suite.planners.base import Placement
from pallet_suite.scenario import load_scenario, parse_scenario

robosuite = pytest.importorskip("robosuite")

HARD = {"size": [12, 12, 6], "density": 1200, "rigidity": 3}


def one_box_scenario() -> dict:
    data = load_scenario(preset="real").to_dict()
    data.update(name="one-box", buffer_size=1, boxes=[{**HARD, "count": 1}, {**HARD, "density": 900, "count": 1}])
    return parse_scenario(data).to_dict()


def test_preset_and_scenario_keywords_agree_and_exclude_each_other():
    by_preset = robosuite.make("Palletize", robots="Panda", preset="quick")
    by_name = robosuite.make("Palletize", robots="Panda", scenario="quick")
    assert by_preset.scenario == by_name.scenario and by_preset.scenario.name == "quick"
    with pytest.raises(PalletError, match="not both"):
        robosuite.make("Palletize", robots="Panda", preset="quick", scenario="real")


def test_two_robots_are_refused():
    with pytest.raises(PalletError, match="one single-arm robot, got 2"):
        robosuite.make("Palletize", robots=["Panda", "Panda"])


@pytest.fixture(scope="module")
def placed_once():
    """One box carried to its target by the executor; rewards recorded at every step."""
    from pallet_suite.arm.executor import ArmExecutor

    env = robosuite.make("Palletize", robots="UR5e", scenario=one_box_scenario(), seed=0)
    env.reset()
    def sparse() -> float:
        env.reward_shaping = False
        value = env.reward()
        env.reward_shaping = True
        return value

    start = {"sparse": sparse(), "dense": env.reward(), "obs": env._get_observations(),
             "planned": env.pallet_to_world(env.target_pose[:3])}
    rewards, stages, sparse_rewards = [], [], []

    def log(action):
        rewards.append(env.reward())
        stages.append(env.staged_rewards())
        sparse_rewards.append(sparse())

    result = ArmExecutor(env, on_step=log).execute(Placement(0, 0, (12, 0)))
    start["sparse_during"] = np.array(sparse_rewards)
    return env, result, start, np.array(rewards), np.array(stages)


def test_reward_stages_rise_through_a_placement(placed_once):
    env, result, start, rewards, stages = placed_once
    assert result.ok
    assert start["sparse"] == 0.0 and 0.0 < start["dense"] < 0.1
    assert stages[:, 1].max() == 0.25                   # grasped
    assert 0.45 < stages[:, 2].max() <= 0.5             # carried right up to the planned pose
    assert rewards.max() == 1.0 and rewards[-1] == 1.0  # placed, at rest, pile holding
    assert env._check_success()
    # Sparse is 0 until success, then 1; the dense reward stays within [0, 1].
    success = np.flatnonzero(start["sparse_during"] == 1.0)
    assert len(success) and set(start["sparse_during"][:success[0]]) == {0.0}
    assert rewards.min() >= 0.0 and rewards.max() <= 1.0


def test_target_observables_point_at_the_planned_pose(placed_once):
    env, _, start, _, _ = placed_once
    target = start["obs"]["target-state"]
    assert target.shape == (14,)
    np.testing.assert_allclose(target[:3], start["planned"], atol=1e-9)  # the default planner's target
    assert np.linalg.norm(target[7:10]) > 0.1           # the box is still on the buffer table


def test_commit_moves_the_target_to_the_next_box(placed_once):
    env, result, _, _, _ = placed_once
    first = env.target_body
    env.commit_placement(result.placed, result.body)
    assert env.target is not None and env.target_body != first
    assert not env._check_success() and env.pile_factor() == 1.0
    env.set_box_pose(result.body, env.box_pose(result.body)[:3] + np.array([0.1, 0.0, 0.0]))  # knock it aside
    assert env.pile_factor() == 0.0


def test_sb3_ppo_trains_on_the_task():
    """A short PPO run through robosuite's GymWrapper: the dense reward reaches the learner."""
    from robosuite.wrappers import GymWrapper
    from stable_baselines3 import PPO

    env = GymWrapper(robosuite.make("Palletize", robots="Panda", preset="real", horizon=64, ignore_done=False,
                                    seed=0), keys=["robot0_proprio-state", "target-state"])
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=32, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=128)
    obs, _ = env.reset(seed=1)
    _, reward, _, _, _ = env.step(model.predict(obs, deterministic=True)[0])
    assert obs.shape == env.observation_space.shape and 0.0 < reward < 0.1


@pytest.mark.parametrize("verbose", [False, True])
def test_robosuite_warnings_only_when_verbose(verbose):
    code = f"from pallet_suite.arm.quiet import import_robosuite; import_robosuite(verbose={verbose})"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert ("robosuite WARNING" in out.stdout + out.stderr) == verbose
