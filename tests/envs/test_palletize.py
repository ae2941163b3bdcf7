import gymnasium as gym
import numpy as np
import pytest

import pallet_suite  # noqa: F401  (registers the env)
from pallet_suite.envs.palletize import PalletEnv
from pallet_suite.errors import PalletError


@pytest.fixture(scope="module")
def quick_env():
    return PalletEnv(preset="quick", mask="heuristic")


def test_spaces_follow_the_contract():
    env = gym.make("pallet_suite/Palletize-v0", preset="paper")
    obs, info = env.reset(seed=0)
    assert env.observation_space["pallet"].shape == (2, 25, 25, 20)
    assert env.observation_space["buffer"].shape == (5, 5)
    assert list(env.action_space.nvec) == [5, 6, 25, 25]
    assert env.observation_space.contains(obs)
    assert info == {"end_reason": None, "utilization": 0.0, "placed": 0}
    assert (obs["buffer"] > 0).all()  # full buffer: every row has positive sizes


def test_gymnasium_and_sb3_checkers_pass(quick_env):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    check_env(quick_env)
    sb3_check_env(quick_env)


def test_floor_placement_is_rewarded_by_volume(quick_env):
    quick_env.reset(seed=3)
    box = quick_env.sequence.buffer[0]
    obs, reward, terminated, truncated, info = quick_env.step((0, 0, 0, 0))
    assert reward == pytest.approx(box.volume / quick_env.scenario.pallet_volume)
    assert info["placed"] == 1 and info["used_cell"] == (0, 0) and info["verdict"]["stable"]
    assert obs["pallet"][:, 0, 0, 0].max() > 0 and not terminated and not truncated


def test_chosen_cell_is_projected_to_a_feasible_one(quick_env):
    quick_env.reset(seed=4)
    _, _, _, _, info = quick_env.step((0, 0, 11, 11))  # a 6-wide box cannot start at 11 on a 12 pallet
    assert info["chosen_cell"] == (11, 11)
    assert quick_env.placement_mask(0, 0).shape == (12, 12)
    x, y = info["used_cell"]
    assert (x, y) != (11, 11) and x <= 6 and y <= 6


def test_hard_box_on_soft_box_is_unstable_and_ends():
    env = PalletEnv(preset="paper", mask="none", execution_noise=False)
    env.reset(seed=0)
    soft, hard = env.scenario.box_types[1], env.scenario.box_types[2]  # 6x6x6 soft, 6x6x6 hard
    env.sequence._buffer[0], env.sequence._buffer[1] = soft, hard
    assert env.step((0, 0, 0, 0))[4]["verdict"]["stable"]
    _, reward, terminated, _, info = env.step((1, 0, 0, 0))
    assert terminated and reward == 0.0 and info["end_reason"] == "unstable"
    assert info["verdict"]["reason"] == "sink"


def test_empty_slot_penalty_and_optional_end():
    env = PalletEnv(preset="quick", empty_slot_penalty=-0.1, max_steps=3)
    env.reset(seed=0)
    env.sequence._buffer[1] = None  # an emptied slot, as at the end of an episode
    _, reward, terminated, truncated, info = env.step((1, 0, 0, 0))
    assert reward == -0.1 and not terminated and not truncated and info["end_reason"] is None
    ending = PalletEnv(preset="quick", end_on_empty_slot=True)
    ending.reset(seed=0)
    ending.sequence._buffer[0] = None
    _, reward, terminated, _, info = ending.step((0, 0, 0, 0))
    assert reward == -1.0 and terminated and info["end_reason"] == "empty_slot"


def test_truncation_at_max_steps():
    env = PalletEnv(preset="quick", max_steps=1)
    env.reset(seed=0)
    _, _, terminated, truncated, _ = env.step((0, 0, 0, 0))
    assert truncated and not terminated


def test_infeasible_when_no_cell_is_left():
    env = PalletEnv(preset="quick", mask="heuristic")
    env.reset(seed=0)
    env.state.heightmap[:] = env.state.shape[2]  # a full pallet: nothing fits anywhere
    _, reward, terminated, _, info = env.step((0, 0, 0, 0))
    assert terminated and reward == 0.0 and info["end_reason"] == "infeasible" and info["used_cell"] is None


def test_seeded_runs_reproduce_exactly():
    def play(seed):
        env = PalletEnv(preset="quick", mask="heuristic")
        obs, _ = env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        trace = [obs["buffer"].tobytes()]
        for _ in range(8):
            obs, reward, terminated, truncated, info = env.step(rng.integers(env.action_space.nvec))
            trace.append((obs["pallet"].tobytes(), reward, info["used_cell"], str(info["verdict"])))
            if terminated or truncated:
                obs, _ = env.reset()
        return trace

    assert play(5) == play(5)
    assert play(5) != play(6)


def test_random_selection_and_placement_ablations_override_the_action():
    env = PalletEnv(preset="quick", mask="heuristic", placement="random", execution_noise=False)
    env.reset(seed=1)
    cells = set()
    for seed in range(6):
        env.reset(seed=seed)
        cells.add(env.step((0, 0, 0, 0))[4]["used_cell"])
    assert len(cells) > 1
    selecting = PalletEnv(preset="quick", selection="random")
    selecting.reset(seed=2)
    selecting.sequence._buffer[0] = None
    _, reward, _, _, _ = selecting.step((0, 0, 0, 0))
    assert reward > 0  # the empty slot was never used: a filled one was drawn


def test_bad_arguments_raise_pallet_errors():
    with pytest.raises(PalletError):
        PalletEnv(preset="quick", selection="sometimes")
    with pytest.raises(PalletError):
        PalletEnv(preset="no-such-preset")
    with pytest.raises(PalletError):
        PalletEnv(preset="quick", mask="nope")


def test_scenario_choice_follows_the_one_resolver(quick):
    from pallet_suite.errors import ScenarioError

    with pytest.raises(ScenarioError, match="not both"):
        PalletEnv(preset="paper", scenario=quick)  # it used to let the scenario win silently
    with pytest.raises(ScenarioError, match="an empty scenario name"):
        PalletEnv(preset="")  # it used to fall back to paper
    assert PalletEnv().scenario.name == "paper"
    assert PalletEnv(scenario=quick.to_dict()).scenario.catalog == quick.catalog


def test_runs_under_subproc_vec_env():
    from stable_baselines3.common.vec_env import SubprocVecEnv

    vec = SubprocVecEnv([lambda: PalletEnv(preset="quick", mask="heuristic") for _ in range(2)])
    try:
        vec.seed(0)
        obs = vec.reset()
        assert obs["pallet"].shape == (2, 2, 12, 12, 10)
        for _ in range(5):
            obs, rewards, dones, infos = vec.step(np.array([vec.action_space.sample() for _ in range(2)]))
        assert rewards.shape == (2,) and all("utilization" in i for i in infos)
    finally:
        vec.close()
